"""Unit definitions for the modelDescription (FMI 2.0 UnitDefinitions / BaseUnit).

Each unit a variable may carry is listed once, with its SI base-unit exponents and the
factor to SI, so a master (or an SSP engine) can convert between connectors.
"""

from dataclasses import dataclass


@dataclass(frozen=True)
class UnitDefinition:
    name: str
    kg: int = 0
    m: int = 0
    s: int = 0
    rad: int = 0
    factor: float = 1.0
    offset: float = 0.0

    def base_unit_attributes(self):
        """The BaseUnit attributes, only those that differ from the FMI defaults."""
        attributes = {}
        for key in ("kg", "m", "s", "rad"):
            exponent = getattr(self, key)
            if exponent:
                attributes[key] = str(exponent)
        if self.factor != 1.0:
            attributes["factor"] = repr(self.factor)
        if self.offset != 0.0:
            attributes["offset"] = repr(self.offset)
        return attributes


UNITS = {unit.name: unit for unit in (
    UnitDefinition("1"),
    UnitDefinition("m", m=1),
    UnitDefinition("s", s=1),
    UnitDefinition("rad", rad=1),
    UnitDefinition("deg", rad=1, factor=0.017453292519943295),
    UnitDefinition("m/s", m=1, s=-1),
    UnitDefinition("m/s2", m=1, s=-2),
    UnitDefinition("rad/s", rad=1, s=-1),
    UnitDefinition("rad/s2", rad=1, s=-2),
    UnitDefinition("rad/m", rad=1, m=-1),
    UnitDefinition("1/s", s=-1),
    UnitDefinition("kg", kg=1),
    UnitDefinition("kg.m2", kg=1, m=2),
    UnitDefinition("kg/s", kg=1, s=-1),
    UnitDefinition("kg/m", kg=1, m=-1),
    UnitDefinition("kg.m2/s", kg=1, m=2, s=-1),
    UnitDefinition("N.m", kg=1, m=2, s=-2),
    UnitDefinition("N.m/s", kg=1, m=2, s=-3),
    UnitDefinition("N.s", kg=1, m=1, s=-1),
    UnitDefinition("N.m.s/rad", kg=1, m=2, s=-1, rad=-1),
    # the ESO's lambda: (rad/s) of velocity mismatch per N.m of estimated torque
    UnitDefinition("rad/(N.m.s)", kg=-1, m=-2, s=1, rad=1),
)}
