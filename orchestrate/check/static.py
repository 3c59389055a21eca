"""The static checks of ``orchestrate check``: the modelDescription of an extracted FMU.

First the XSD of its FMI version and fmpy's ``validate_fmu``, then the rules those miss or
only half check: InitialUnknowns complete, ordered and depending on knowns only, Outputs
listing exactly the outputs, every unit used defined, start values inside [min, max], and
the causality / variability / initial table read from the attributes as written (fmpy fills
in defaults first, so it cannot see an ``initial`` that is not allowed at all). Rules follow
the schema of each variable kind: a Clock has no start attribute, so no start is required of
it; String and Binary starts are ``<Start>`` children; array starts are lists.

Each check returns a list of problems (strings); an empty list is a pass.
"""

from pathlib import Path

from lxml import etree

from ..fmi.variables import REAL_TYPES
from .declare import Check, static_rule

#: FMI 3.0 variable kinds whose XSD type has no start (fmi3Clock extends fmi3TypedVariable
#: without one): the start-value rules of the causality/initial table do not apply to them.
TYPES_WITHOUT_START = ("Clock",)

#: FMI 2.0 section 2.2.7 (FMI 3.0 adds structuralParameter): causality -> legal variabilities.
LEGAL_VARIABILITIES = {
    "parameter": ("fixed", "tunable"),
    "calculatedParameter": ("fixed", "tunable"),
    "structuralParameter": ("fixed", "tunable"),
    "input": ("discrete", "continuous"),
    "output": ("constant", "discrete", "continuous"),
    "local": ("constant", "fixed", "tunable", "discrete", "continuous"),
    "independent": ("continuous",),
}


def legal_initials(causality, variability, fmi3):
    """(allowed values of ``initial``, its default); () / None where it must be absent."""
    if causality == "independent" or (causality == "input" and not fmi3):
        return (), None
    if causality == "input":  # FMI 3.0 states it: exact, the default
        return ("exact",), "exact"
    if variability == "constant" or causality in ("parameter", "structuralParameter"):
        return ("exact",), "exact"
    if causality in ("calculatedParameter", "local") and variability in ("fixed", "tunable"):
        return ("calculated", "approx"), "calculated"
    return ("calculated", "exact", "approx"), "calculated"


# ------------------------------------------------------------------------------ reading
class Description:
    """The modelDescription as written (lxml tree) and as fmpy reads it."""

    def __init__(self, unzip_dir, md=None):
        """``md``: fmpy's reading of it where it is at hand (``fmpy_validation``'s), else read."""
        from fmpy import read_model_description
        self.path = Path(unzip_dir) / "modelDescription.xml"
        self.tree = etree.parse(str(self.path))
        self.root = self.tree.getroot()
        self.version = self.root.get("fmiVersion", "")
        self.fmi3 = self.version.startswith("3")
        # the rules read the XML; fmpy's reading (which the behaviour checks need) may fail
        # on the very things they report, e.g. an illegal causality / variability pair
        self.md, self.md_error = md, None
        if md is None:
            try:
                self.md = read_model_description(str(unzip_dir))
            except Exception as error:
                self.md_error = " ".join(str(error).split())
        self.variables = self._variable_elements()
        self.types = self._type_elements()

    def _variable_elements(self):
        """[(element, type element, attributes)] in ModelVariables order; for FMI 2.0 the type
        element is the child Real/Integer/..., for FMI 3.0 the variable element itself."""
        variables = []
        for element in self.root.find("ModelVariables"):
            if not isinstance(element.tag, str):
                continue  # a comment
            if self.fmi3:
                variables.append((element, element, element.tag))
            else:
                type_element = next(child for child in element if isinstance(child.tag, str)
                                    and child.tag != "Annotations")
                variables.append((element, type_element, type_element.tag))
        return variables

    def _type_elements(self):
        """{declared type name: (SimpleType element, the element with its attributes)}."""
        types = {}
        for simple_type in self.root.findall("TypeDefinitions/*"):
            if isinstance(simple_type.tag, str):
                type_element = simple_type if self.fmi3 else next(
                    (c for c in simple_type if isinstance(c.tag, str)), simple_type)
                types[simple_type.get("name")] = (simple_type, type_element)
        return types

    def resolved(self, element, type_name):
        """(causality, variability, initial as written or None) with the XSD defaults."""
        causality = element.get("causality", "local")
        default_variability = "continuous" if (not self.fmi3 or type_name in REAL_TYPES) else "discrete"
        return causality, element.get("variability", default_variability), element.get("initial")


def xsd_problems(unzip_dir):
    import fmpy
    tree = etree.parse(str(Path(unzip_dir) / "modelDescription.xml"))
    version = tree.getroot().get("fmiVersion", "")
    if version == "2.0":
        schema_file = Path("fmi2") / "fmi2ModelDescription.xsd"
    elif version.startswith("3."):
        schema_file = Path("fmi3") / "fmi3ModelDescription.xsd"
    else:
        return [f"fmiVersion {version!r} is neither 2.0 nor 3.x"]
    schema = etree.XMLSchema(file=str(Path(fmpy.__file__).parent / "schema" / schema_file))
    if schema.validate(tree):
        return []
    return [f"line {error.line}: {error.message}" for error in schema.error_log]


def fmpy_validation(fmu_path, unzip_dir):
    """(the problems fmpy's ``validate_fmu`` finds, the model description fmpy read without
    a problem or None): ``validate_fmu``'s two steps (backslashes in the archive's paths, then
    ``read_model_description`` with every validation on), so that a valid description is
    parsed once, not again by ``Description`` (10^5 variables take a second each time).
    ``tests/test_check.py`` holds it to ``validate_fmu``'s verdicts."""
    import zipfile
    from fmpy import read_model_description
    from fmpy.model_description import ValidationError
    with zipfile.ZipFile(fmu_path) as archive:
        problems = [f'The file path "{entry.orig_filename}" contains a backslash.'
                    for entry in archive.filelist if "\\" in entry.orig_filename]
    md = None
    try:
        md = read_model_description(str(unzip_dir), validate=True, validate_variable_names=True,
                                    validate_model_structure=True)
    except ValidationError as error:
        problems = error.problems
    except Exception as error:
        problems = [str(error)]
    return [" ".join(problem.split()) for problem in problems], (md if not problems else None)


# ------------------------------------------------------------------------------ the rules
def variable_label(element):
    return f"'{element.get('name')}' (line {element.sourceline})"


@static_rule(
    "causality/variability/initial",
    fmi2="FMI 2.0.3 §2.2.7: the table of legal causality, variability and initial, and when a start"
         " value is required or forbidden",
    fmi3="FMI 3.0 'Definition of Model Variables' (causality, variability, initial, start; "
         "fmi3ModelDescription.xsd: Clock, Binary and String have no start attribute)",
    fails="a causality, a variability or an initial that is not legal (alone or together), a "
          "continuous variable that is not Real, a start value missing where it is required or "
          "present where it is forbidden")
def combination_problems(description):
    problems = []
    for element, type_element, type_name in description.variables:
        causality, variability, initial = description.resolved(element, type_name)
        label = variable_label(element)
        if causality not in LEGAL_VARIABILITIES:
            problems.append(f"{label}: causality '{causality}' is not an FMI {description.version} causality")
            continue
        if variability not in LEGAL_VARIABILITIES[causality]:
            problems.append(f"{label}: causality '{causality}' with variability '{variability}' is not "
                            f"allowed (allowed: {', '.join(LEGAL_VARIABILITIES[causality])})")
            continue
        if variability == "continuous" and type_name not in REAL_TYPES:
            problems.append(f"{label}: a {type_name} cannot be continuous")
        allowed, default = legal_initials(causality, variability, description.fmi3)
        if initial is not None and initial not in allowed:
            problems.append(f"{label}: initial '{initial}' is not allowed for causality '{causality}', "
                            f"variability '{variability}'"
                            + (f" (allowed: {', '.join(allowed)})" if allowed else " (it must be absent)"))
            continue
        resolved_initial = initial or default
        if type_name in TYPES_WITHOUT_START:
            continue  # the schema gives it no start: neither required nor forbidden
        has_start = type_element.get("start") is not None or any(
            isinstance(child.tag, str) and child.tag == "Start" for child in type_element)
        if (resolved_initial in ("exact", "approx") or causality == "input") and not has_start:
            problems.append(f"{label}: initial '{resolved_initial}' requires a start value")
        if (resolved_initial == "calculated" or causality == "independent") and has_start:
            problems.append(f"{label}: a start value is not allowed with "
                            + ("causality 'independent'" if causality == "independent"
                               else "initial 'calculated'"))
    return problems


@static_rule(
    "units",
    fmi2="FMI 2.0.3 §2.2.2, §2.2.7: a unit or displayUnit used is defined in UnitDefinitions",
    fmi3="FMI 3.0 'Definition of Units', 'Definition of Model Variables': a unit used is defined",
    fails="a unit or display unit that a variable or type uses is not defined")
def unit_problems(description):
    """Every unit and display unit used by a variable or a type definition is defined."""
    units = {}
    definitions = description.root.find("UnitDefinitions")
    for unit in (definitions if definitions is not None else ()):
        if isinstance(unit.tag, str):
            units[unit.get("name")] = {d.get("name") for d in unit if isinstance(d.tag, str)
                                       and d.tag == "DisplayUnit"}
    problems = []
    users = [(f"type '{name}' (line {simple_type.sourceline})", type_element)
             for name, (simple_type, type_element) in description.types.items()]
    users += [(variable_label(element), type_element)
              for element, type_element, _ in description.variables]
    for label, element in users:
        unit, display_unit = element.get("unit"), element.get("displayUnit")
        if unit is not None and unit not in units:
            problems.append(f"{label}: unit '{unit}' is not in UnitDefinitions")
        elif display_unit is not None and display_unit not in units.get(unit, set()):
            problems.append(f"{label}: display unit '{display_unit}' is not defined for unit '{unit}'")
    return problems


@static_rule(
    "start values in range",
    fmi2="FMI 2.0.3 §2.2.7: min <= start <= max",
    fmi3="FMI 3.0 'Definition of Model Variables': min <= start <= max",
    fails="a numeric start value is outside [min, max] (the variable's own, else its type's) or not"
          " a number")
def start_range_problems(description):
    """Numeric start values inside [min, max] (the variable's own, else its declared type's)."""
    problems = []
    for element, type_element, type_name in description.variables:
        start = type_element.get("start")
        if start is None or type_name in ("Boolean", "String", "Binary", "Clock"):
            continue
        base = description.types.get(type_element.get("declaredType"), (None, None))[1]
        bounds = {}
        for bound in ("min", "max"):
            text = type_element.get(bound)
            if text is None and base is not None:
                text = base.get(bound)
            if text is not None:
                bounds[bound] = float(text)
        try:
            values = [float(token) for token in start.split()]  # FMI 3.0 arrays: a list
        except ValueError:
            problems.append(f"{variable_label(element)}: start '{start}' is not a number")
            continue
        for value in values:
            if "min" in bounds and value < bounds["min"] or "max" in bounds and value > bounds["max"]:
                problems.append(f"{variable_label(element)}: start {value:g} is outside "
                                f"[{bounds.get('min', '-inf')}, {bounds.get('max', 'inf')}]")
    return problems


@static_rule(
    "Outputs",
    fmi2="FMI 2.0.3 §2.2.8 ModelStructure/Outputs: every output once, by index; dependencies on "
         "inputs, states and time only",
    fmi3="FMI 3.0 'Model Structure' Output: every output once; dependencies on inputs, states, "
         "clocks and time only",
    fails="an output is missing, extra or listed twice, out of index order (FMI 2.0), or depends on"
          " a variable other than an input, a state or time")
def outputs_problems(description):
    """ModelStructure's Outputs list each output exactly once (FMI 2.0: by ascending index),
    with dependencies on knowns at communication points only (inputs, states, time)."""
    outputs = [i for i, (element, _, type_name) in enumerate(description.variables, start=1)
               if description.resolved(element, type_name)[0] == "output"]
    listed = unknown_indices(description, "Outputs", "Output")
    problems = list_problems(description, "Outputs", listed, outputs)
    states = state_indices(description)
    for index, unknown in listed:
        for dependency in dependency_indices(description, unknown):
            element, _, type_name = description.variables[dependency - 1]
            causality = description.resolved(element, type_name)[0]
            if causality not in ("input", "independent") and dependency not in states:
                problems.append(f"output {name_of(description, index)} (line {unknown.sourceline}) declares a "
                                f"dependency on {name_of(description, dependency)}, causality '{causality}': "
                                f"at a communication point an output depends only on inputs, states and time")
    return problems


@static_rule(
    "InitialUnknowns",
    fmi2="FMI 2.0.3 §2.2.8 ModelStructure/InitialUnknowns: exactly the listed kinds of unknowns, "
         "ordered by index, depending on knowns only",
    fmi3="FMI 3.0 'Model Structure' InitialUnknown: exactly the listed kinds of unknowns, depending"
         " on knowns only",
    fails="an initial unknown is missing, extra or listed twice, out of index order (FMI 2.0), or "
          "depends on a variable not known in initialization mode")
def initial_unknowns_problems(description):
    """InitialUnknowns: exactly the outputs with initial approx or calculated, the calculated
    parameters and the states and derivatives with initial approx or calculated (FMI 2.0:
    ordered by index), each depending on knowns in initialization mode only: inputs, the
    independent variable and variables with initial exact."""
    resolved = []
    for element, _, type_name in description.variables:
        causality, variability, initial = description.resolved(element, type_name)
        initial = initial or legal_initials(causality, variability, description.fmi3)[1]
        resolved.append((causality, initial, element.get("clocks") is not None))
    continuous = {i for i, _ in unknown_indices(description, "Derivatives", "ContinuousStateDerivative")}
    continuous |= state_indices(description)
    expected = [i for i, (causality, initial, clocked) in enumerate(resolved, start=1)
                if (causality == "output" and initial in ("approx", "calculated") and not clocked)
                or causality == "calculatedParameter"
                or (i in continuous and initial in ("approx", "calculated"))]
    listed = unknown_indices(description, "InitialUnknowns", "InitialUnknown")
    problems = list_problems(description, "InitialUnknowns", listed, expected)
    for index, unknown in listed:
        for dependency in dependency_indices(description, unknown):
            causality, initial, _ = resolved[dependency - 1]
            if causality not in ("input", "independent") and initial != "exact":
                problems.append(f"initial unknown {name_of(description, index)} (line {unknown.sourceline}) "
                                f"depends on {name_of(description, dependency)}, which is not known in "
                                f"initialization mode (causality '{causality}', initial '{initial}')")
    return problems


# ------------------------------------------------------------------------------ ModelStructure
def unknown_indices(description, fmi2_list, fmi3_element):
    """[(1-based ModelVariables position, Unknown element)] of one ModelStructure list."""
    structure = description.root.find("ModelStructure")
    if structure is None:
        return []
    if description.fmi3:
        return [(position_of_reference(description, int(e.get("valueReference"))), e)
                for e in structure.findall(fmi3_element)]
    container = structure.find(fmi2_list)
    return [] if container is None else [(int(e.get("index")), e) for e in container.findall("Unknown")]


def state_indices(description):
    """The 1-based ModelVariables positions of the continuous states: the variables the
    Derivatives' derivative attributes name."""
    states = set()
    for index, _ in unknown_indices(description, "Derivatives", "ContinuousStateDerivative"):
        derivative_of = description.variables[index - 1][1].get("derivative")
        if derivative_of is not None:
            states.add(int(derivative_of) if not description.fmi3 else
                       position_of_reference(description, int(derivative_of)))
    return states


def dependency_indices(description, unknown):
    text = unknown.get("dependencies")
    if not text:
        return []
    numbers = [int(token) for token in text.split()]
    if description.fmi3:
        return [position_of_reference(description, number) for number in numbers]
    return numbers


def position_of_reference(description, reference):
    """1-based position in ModelVariables of the variable with ``reference`` (FMI 3.0)."""
    for position, (element, _, _) in enumerate(description.variables, start=1):
        if int(element.get("valueReference")) == reference:
            return position
    raise ValueError(f"no variable has value reference {reference}")


def name_of(description, index):
    if not 1 <= index <= len(description.variables):
        return f"#{index} (no such variable)"
    return f"'{description.variables[index - 1][0].get('name')}'"


def list_problems(description, list_name, listed, expected):
    problems = []
    indices = [index for index, _ in listed]
    missing = [i for i in expected if i not in indices]
    extra = [i for i in dict.fromkeys(indices) if i not in expected]
    duplicated = [i for i in dict.fromkeys(indices) if indices.count(i) > 1]
    if missing:
        problems.append(f"{list_name} lacks {', '.join(name_of(description, i) for i in missing)}")
    if extra:
        problems.append(f"{list_name} must not list {', '.join(name_of(description, i) for i in extra)}")
    if duplicated:
        problems.append(f"{list_name} lists {', '.join(name_of(description, i) for i in duplicated)} more than once")
    if not description.fmi3 and indices != sorted(indices):
        problems.append(f"{list_name} is not ordered by index: {' '.join(map(str, indices))}")
    return problems


#: name -> rule, in the report's order (the XSD and fmpy come first).
RULES = {rule.name: rule for rule in (initial_unknowns_problems, outputs_problems, unit_problems,
                                      start_range_problems, combination_problems)}


# ------------------------------------------------------------------------------ the runner's own
#: The checks the runner makes itself, before and between the rules (see orchestrate.check).
READABLE_FMU = Check(
    "readable FMU",
    fmi2="FMI 2.0.3 §2.3: an FMU is a zip file",
    fmi3="FMI 3.0 'FMU Distribution': an FMU is a zip file",
    fails="the file cannot be extracted (no such file, not a zip archive, past the archive limits) "
          "or holds no modelDescription.xml",
    kind="static")
XSD = Check(
    "XSD",
    fmi2="FMI 2.0.3 §2.2: modelDescription.xml is valid against fmi2ModelDescription.xsd",
    fmi3="FMI 3.0 'FMI Description Schema': valid against fmi3ModelDescription.xsd",
    fails="modelDescription.xml cannot be parsed, or is not valid against the XSD of its FMI "
          "version",
    kind="static")
FMPY_VALIDATION = Check(
    "fmpy validate_fmu",
    fmi2="FMI 2.0.3 §2.2.7, §2.2.8 as fmpy.validation reads them (ModelVariables and ModelStructure"
         " consistency, e.g. dependencies and dependenciesKind of equal length)",
    fmi3="FMI 3.0 'Definition of Model Variables', 'Model Structure' as fmpy.validation reads them",
    fails="fmpy.validation reports a problem",
    kind="static")
READABLE_DESCRIPTION = Check(
    "modelDescription readable",
    fmi2="FMI 2.0.3 §2.2",
    fmi3="FMI 3.0 'FMI Description Schema'",
    fails="the modelDescription cannot be read (not well-formed, no ModelVariables), or fmpy cannot"
          " read it, so no behaviour check can run",
    kind="static")
FMI_VERSION = Check(
    "FMI version",
    fmi2="FMI 2.0.3 §2.2.1 fmiVersion",
    fmi3="FMI 3.0 'Definition of an FMU' fmiVersion",
    fails="fmiVersion is neither 2.0 nor 3.x: no other version is checked",
    kind="static")
CO_SIMULATION = Check(
    "co-simulation",
    fmi2="FMI 2.0.3 §4.3.1: the CoSimulation element",
    fmi3="FMI 3.0 'FMI for Co-Simulation': the CoSimulation element",
    skips="the FMU has no co-simulation interface, so no behaviour check applies",
    kind="static")
