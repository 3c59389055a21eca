from orchestrate.python_fmu import TableSlave, Variable
from pythonfmu import DefaultExperiment


class Gain(TableSlave):
    description = "y = k u + b, direct feedthrough"
    default_experiment = DefaultExperiment(0.0, 10.0, 0.1)
    variables = (
        Variable("k", "parameter", 2.0, unit="1"),
        Variable("b", "parameter", 0.0),
        Variable("u", "input", 0.0),
        Variable("y", "output", depends_on=("u",)),
    )

    def compute_outputs(self):
        self.y = self.k * self.u + self.b

    def advance(self, t, h):
        pass
