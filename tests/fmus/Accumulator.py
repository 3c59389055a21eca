from orchestrate.python_fmu import InternalField, TableSlave, Variable
from pythonfmu import DefaultExperiment


class Accumulator(TableSlave):
    description = "explicit Euler integrator: x(t + h) = x(t) + h u(t); x does not feed u through"
    default_experiment = DefaultExperiment(0.0, 10.0, 0.1)
    variables = (
        Variable("x0", "parameter", 0.0, unit="m"),
        Variable("u", "input", 0.0, unit="m/s"),
        Variable("x", "output", unit="m"),
    )
    internal_fields = (InternalField("state"),)
    state = 0.0

    def initialize(self):
        self.state = self.x0

    def compute_outputs(self):
        self.x = self.state

    def advance(self, t, h):
        self.state += h * self.u
