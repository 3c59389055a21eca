"""The FMI variables of a TableSlave, declared as data: name, causality, start, unit, range and,
for an output, the inputs it feeds through. ``Variable.problem`` is the one check of a value a
master sets (and of a value in an FMU state to restore)."""

import math
from dataclasses import dataclass
from functools import cached_property


@dataclass(frozen=True)
class Variable:
    """One FMI variable. ``depends_on`` lists, for an output, the inputs it feeds through."""

    name: str
    causality: str
    start: object = None
    unit: str = ""
    description: str = ""
    min: float = None
    max: float = None
    exclusive_min: bool = False  # the value must be strictly above ``min``
    variability: str = None
    depends_on: tuple = ()

    # cached: problem() asks for both on every value a master sets
    @cached_property
    def type_name(self):
        if isinstance(self.start, bool):
            return "Boolean"
        if isinstance(self.start, int):
            return "Integer"
        return "Real"

    @cached_property
    def resolved_variability(self):
        if self.variability:
            return self.variability
        if self.causality in ("parameter", "calculatedParameter"):
            return "fixed"
        return "continuous" if self.type_name == "Real" else "discrete"

    def problem(self, value):
        """Why ``value`` is not acceptable for this variable, or None."""
        if self.type_name == "Real" and not math.isfinite(value):
            return "is not finite"
        if self.min is not None:
            if self.exclusive_min and not value > self.min:
                return f"must be > {self.min:g}"
            if not self.exclusive_min and value < self.min:
                return f"must be >= {self.min:g}"
        if self.max is not None and value > self.max:
            return f"must be <= {self.max:g}"
        return None


def parameter_variables(*tables, causality="parameter"):
    """FMI parameters from tables of objects with name, default, unit, description, min, max."""
    return tuple(
        Variable(p.name, causality, p.default, unit=p.unit, description=p.description,
                 min=p.min, max=p.max, exclusive_min=p.exclusive_min)
        for table in tables for p in table)
