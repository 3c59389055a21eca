"""Unit conversion between connectors, from SSD ``ssc:Unit`` or FMU ``UnitDefinitions``.

A unit is a factor and offset to the SI base units with given exponents: value_SI =
factor * value + offset. Two units convert into each other when their exponents agree.
"""

import math
from dataclasses import dataclass

from .errors import OrchestrateError

BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


@dataclass(frozen=True)
class Unit:
    name: str
    exponents: tuple = (0,) * len(BASE_UNITS)
    factor: float = 1.0
    offset: float = 0.0

    def dimension(self):
        parts = [f"{base}^{exp}" for base, exp in zip(BASE_UNITS, self.exponents) if exp]
        return " ".join(parts) or "dimensionless"


def unit_from_fmpy(unit):
    """A Unit from an fmpy ``model_description.Unit`` (FMI 2 or 3)."""
    base = unit.baseUnit
    if base is None:
        return Unit(unit.name)
    return Unit(unit.name, tuple(int(getattr(base, key) or 0) for key in BASE_UNITS),
                float(base.factor), float(base.offset))


def checked_unit(unit, where):
    """``unit`` if its factor is a finite number other than 0 and its offset finite (a
    conversion divides by the factor); else an OrchestrateError naming ``where``."""
    if not (math.isfinite(unit.factor) and unit.factor != 0.0 and math.isfinite(unit.offset)):
        raise OrchestrateError(f"{where}: unit '{unit.name}' has factor {unit.factor!r} and offset "
                               f"{unit.offset!r}; the factor must be a finite number other than 0, "
                               "the offset finite")
    return unit


def conversion(source, target):
    """(a, b) with value_in_target = a * value_in_source + b, or None if not convertible."""
    if source.exponents != target.exponents:
        return None
    # source -> SI -> target
    a = source.factor / target.factor
    b = (source.offset - target.offset) / target.factor
    return a, b
