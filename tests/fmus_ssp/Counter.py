from orchestrate.python_fmu import TableSlave, Variable
from pythonfmu import DefaultExperiment


class Counter(TableSlave):
    """Integer and Boolean connectors, for connections between incompatible types."""
    description = "count = number of steps taken while enabled"
    default_experiment = DefaultExperiment(0.0, 1.0, 0.1)
    variables = (
        Variable("enabled", "input", True),
        Variable("level", "input", 0.0, unit="m"),
        Variable("count", "output", 0),
        Variable("level_out", "output", unit="m", depends_on=("level",)),
    )

    def compute_outputs(self):
        self.level_out = self.level

    def advance(self, t, h):
        if self.enabled:
            self.count += 1
