from orchestrate.python_fmu import TableSlave, Variable
from pythonfmu import DefaultExperiment


class AngleSink(TableSlave):
    description = "passes an angle in rad through: y = theta"
    default_experiment = DefaultExperiment(0.0, 10.0, 0.1)
    variables = (
        Variable("theta", "input", 0.0, unit="rad"),
        Variable("y", "output", unit="rad", depends_on=("theta",)),
    )

    def compute_outputs(self):
        self.y = self.theta

    def advance(self, t, h):
        pass
