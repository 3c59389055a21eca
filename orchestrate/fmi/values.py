"""Values checked against their FMI type before they cross into an FMU.

fmpy hands an Integer to the FMU as a C int: a Python int above 2^31 - 1 arrives modulo 2^32,
silently, while the results record the value asked for. So every value a run sets (a
parameter set's, a study's) is checked here first, against the range of the variable's FMI
type (FMI 2 Integer and Enumeration: int32; FMI 3: each IntN / UIntN, Enumeration int64),
and a Real must be a finite number (a Float32 one within float32's range).
"""

import math

from ..errors import OrchestrateError
from .variables import INTEGER_RANGES, integer_range as type_range, variable_type

REAL_LIMITS = {"Real": math.inf, "Float64": math.inf, "Float32": 3.4028234663852886e38}


def integer_range(variable, fmi3=False):
    """(lowest, highest) value of an integer-valued FMU variable (fmpy ModelVariable), or None."""
    fmi_type = variable_type(variable, "3.0" if fmi3 else "2.0")  # Integer, Enumeration: IntN
    return type_range(fmi_type) if fmi_type in INTEGER_RANGES else None


def checked_value(variable, value, where, fmi3=False):
    """``value`` if the FMU variable ``variable`` (of an FMI 3 FMU if ``fmi3``) can hold it
    unchanged; else an OrchestrateError naming ``where``, the value, the type and its range."""
    kind = variable.type
    bounds = integer_range(variable, fmi3)
    if bounds is not None:
        if isinstance(value, bool) or not isinstance(value, int):
            raise OrchestrateError(f"{where}: {value!r} is not a whole number for the {kind} variable "
                                   f"'{variable.name}'")
        low, high = bounds
        if not low <= value <= high:
            raise OrchestrateError(f"{where}: {value} is outside the range of the {kind} variable "
                                   f"'{variable.name}' ({low} .. {high}): the FMU would receive "
                                   f"another number")
        return value
    if kind in REAL_LIMITS:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise OrchestrateError(f"{where}: {value!r} is not a number for the {kind} variable '{variable.name}'")
        number = float(value)
        if not math.isfinite(number) or abs(number) > REAL_LIMITS[kind]:
            raise OrchestrateError(f"{where}: {value!r} is not a finite {kind} value for '{variable.name}'")
        return number
    if kind == "Boolean" and not isinstance(value, bool):
        raise OrchestrateError(f"{where}: {value!r} is not a Boolean for '{variable.name}'")
    if kind == "String" and not isinstance(value, str):
        raise OrchestrateError(f"{where}: {value!r} is not a String for '{variable.name}'")
    return value


def declared_bounds(variable):
    """(min, max) the FMU declares for ``variable`` (its own, else its declared type's), each
    a float or None."""
    declared = getattr(variable, "declaredType", None)

    def bound(key):
        text = getattr(variable, key, None) or getattr(declared, key, None)
        return None if text is None else float(text)
    return bound("min"), bound("max")


def within_declared_range(variable, value, where):
    """``value`` if it lies within the variable's declared min and max (FMI: a value set
    outside them is an error the FMU may or may not report); else an OrchestrateError."""
    low, high = declared_bounds(variable)
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        if (low is not None and value < low) or (high is not None and value > high):
            allowed = f"{'-inf' if low is None else f'{low:g}'} .. {'inf' if high is None else f'{high:g}'}"
            raise OrchestrateError(f"{where}: {value!r} is outside the range the FMU declares for "
                                   f"'{variable.name}' ({allowed})")
    return value


def parsed_value(variable, text, where):
    """The value of the text ``text`` (as a command line gives it) for ``variable``: a number
    for Real and integer variables, true/false/1/0 for a Boolean, an item's name or number for
    an Enumeration (its number returned), the text itself for a String."""
    kind = variable.type
    if kind == "String":
        return text
    if kind == "Boolean":
        if text.lower() not in ("true", "false", "1", "0"):
            raise OrchestrateError(f"{where}: {text!r} is not a Boolean for '{variable.name}' (true, false, 1 or 0)")
        return text.lower() in ("true", "1")
    if kind == "Enumeration":
        return enumeration_number(variable, text, where)
    try:
        return float(text) if kind in REAL_LIMITS else int(text)
    except ValueError:
        what = "number" if kind in REAL_LIMITS else "whole number"
        raise OrchestrateError(f"{where}: {text!r} is not a {what} for the {kind} variable "
                               f"'{variable.name}'") from None


def enumeration_number(variable, item, where):
    """The number of the Enumeration item ``item`` (its name, or its number as text or int)."""
    items = {entry.name: int(entry.value) for entry in variable.declaredType.items}
    if item in items:
        return items[item]
    try:
        number = int(item)
    except (TypeError, ValueError):
        number = None
    if number not in items.values():
        raise OrchestrateError(f"{where}: {item!r} is no item of enumeration '{variable.declaredType.name}' "
                               f"({', '.join(items)})")
    return number
