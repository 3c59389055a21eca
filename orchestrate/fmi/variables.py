"""What an FMU variable (an fmpy ``ModelVariable``) allows: its SSP type, its unit, whether
it can take a start value, and whether a connection may run between two of them. The SSP
writer checks an archive with these rules before writing it, the planner checks a system
with them before running it: one rule, one place.
"""

from ..errors import OrchestrateError, did_you_mean

#: The Real variables of FMI 2 (Real) and FMI 3 (Float64, Float32).
REAL_TYPES = ("Real", "Float64", "Float32")
#: FMI 3 integer types -> (bits, signed)
INTEGER_RANGES = {f"{sign}Int{bits}": (bits, sign == "") for sign in ("", "U") for bits in (8, 16, 32, 64)}
#: Variables the master moves along connections and records: Real, every integer type,
#: Enumeration, Boolean and String, of FMI 2 and FMI 3 (FMI 3 Binary it does not move: no
#: results column holds bytes).
MOVABLE_TYPES = (*REAL_TYPES, "Integer", *INTEGER_RANGES, "Enumeration", "Boolean", "String")
#: The SSP type (ssc:Real, ssc:Integer, ...) of each FMI 2 and FMI 3 type.
SSP_TYPES = {"Real": "Real", "Float64": "Real", "Float32": "Real", "Integer": "Integer",
             **{f"{sign}Int{bits}": "Integer" for sign in ("", "U") for bits in (8, 16, 32, 64)},
             "Boolean": "Boolean", "String": "String", "Enumeration": "Enumeration",
             "Binary": "Binary"}


def variable_unit(variable):
    """The variable's unit name: its own, else its declared type's; None if it has none."""
    if variable.unit:
        return variable.unit
    declared = getattr(variable, "declaredType", None)
    return getattr(declared, "unit", None) or None


def can_take_start_value(variable):
    """FMI: what has variability other than constant and initial exact or approx (inputs
    and parameters are exact when initial is not given)."""
    if variable.variability == "constant":
        return False
    if variable.initial is None:
        return variable.causality in ("parameter", "input")
    return variable.initial in ("exact", "approx")


def named_variable(variables, component_name, variable_name, where):
    """The FMU variable ``variable_name`` of ``variables`` ({name: fmpy ModelVariable});
    a name it does not have is an error that suggests the closest ones."""
    variable = variables.get(variable_name)
    if variable is None:
        raise OrchestrateError(f"{where}: component '{component_name}' has no variable '{variable_name}'"
                               + did_you_mean(variable_name, variables))
    return variable


def start_value_variable(variables, component_name, variable_name, where):
    """The FMU variable a parameter value is for ({name: fmpy ModelVariable}), after checking
    that it exists and can take a start value."""
    variable = named_variable(variables, component_name, variable_name, where)
    if not can_take_start_value(variable):
        raise OrchestrateError(f"{where}: '{component_name}.{variable_name}' ({variable.causality}, "
                               f"{variable.variability}) cannot be given a start value")
    return variable


def integer_range(fmi_type):
    """(lowest, highest) value of an FMI 3 integer type name (see ``variable_type``)."""
    bits, signed = INTEGER_RANGES[fmi_type]
    return (-(2 ** (bits - 1)), 2 ** (bits - 1) - 1) if signed else (0, 2 ** bits - 1)


def connection_problem(start, source, end, target, movable_types=None, fmi_versions=None):
    """Why a connection from variable ``source`` (named ``start``, "element.connector") to
    ``target`` (``end``) may not be made, or None: it runs from an output to an input, both
    of one SSP type, and with ``movable_types`` (the FMI types a master moves) of those; an
    integer connection must widen or keep the range (``fmi_versions``: of the two FMUs, for
    the Enumeration's width: 32 bits in FMI 2, 64 in FMI 3)."""
    if source.causality != "output":
        return f"the start must be an output, '{start}' is {source.causality}"
    if target.causality != "input":
        return f"the end must be an input, '{end}' is {target.causality}"
    source_type, target_type = SSP_TYPES.get(source.type), SSP_TYPES.get(target.type)
    if source_type is None or target_type is None:
        return f"{source.type} -> {target.type}: SSP 1.0 connectors cannot carry that type"
    if source_type != target_type:
        return f"types differ ({source.type} -> {target.type}); SSP connects only connectors of one type"
    if movable_types is not None and not {source.type, target.type} <= set(movable_types):
        return (f"{source.type} -> {target.type}: the master moves only "
                f"{', '.join(sorted({SSP_TYPES[t] for t in movable_types}))} values")
    if source_type in ("Integer", "Enumeration") and fmi_versions is not None:
        low, high = (integer_range(variable_type(v, version))
                     for v, version in zip((source, target), fmi_versions))
        if not (high[0] <= low[0] and low[1] <= high[1]):
            return (f"{source.type} -> {target.type}: the target's range [{high[0]}, {high[1]}] does not "
                    f"hold every value of the source's [{low[0]}, {low[1]}]")
    return None


def variable_type(variable, fmi_version):
    """The FMI type whose range a variable has: an Enumeration is an Int32 in FMI 2, an Int64
    in FMI 3; FMI 2 Integer is an Int32."""
    if variable.type == "Enumeration":
        return "Int64" if str(fmi_version).startswith("3") else "Int32"
    if variable.type == "Integer":
        return "Int32"
    return variable.type


def check_single_writer(connections):
    """Refuse two connections into one input: ``connections`` are (source name, target
    name) pairs; a run could not say which of the two values the input takes."""
    seen = {}
    for source, target in connections:
        if target in seen:
            raise OrchestrateError(f"input '{target}' is the end of two connections "
                                   f"(from '{seen[target]}' and '{source}')")
        seen[target] = source
