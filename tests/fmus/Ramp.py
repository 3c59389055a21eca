from orchestrate.python_fmu import InternalField, TableSlave, Variable
from pythonfmu import DefaultExperiment


class Ramp(TableSlave):
    description = "s = slope t + s0, read from the FMU's own time; also the angle a = s in deg"
    default_experiment = DefaultExperiment(0.0, 10.0, 0.1)
    variables = (
        Variable("slope", "parameter", 1.0, unit="m/s"),
        Variable("s0", "parameter", 0.0, unit="m"),
        Variable("s", "output", unit="m"),
        Variable("angle", "output", unit="deg"),
    )
    internal_fields = (InternalField("now"),)
    now = 0.0

    def initialize(self):
        self.now = self._time

    def compute_outputs(self):
        self.s = self.slope * self.now + self.s0
        self.angle = self.s

    def advance(self, t, h):
        self.now = t + h
