from orchestrate.python_fmu import TableSlave, Variable
from pythonfmu import DefaultExperiment


class ModeSwitch(TableSlave):
    """Integer in, Boolean and Integer out, fed straight through: an enable flag that drops
    when a count reaches its limit, and the count's phase modulo 3 (a mode)."""
    description = "enabled = count < limit; mode = count mod 3"
    default_experiment = DefaultExperiment(0.0, 1.0, 0.1)
    variables = (
        Variable("limit", "parameter", 5),
        Variable("count", "input", 0),
        Variable("enabled", "output", True, depends_on=("count",)),
        Variable("mode", "output", 0, depends_on=("count",)),
    )

    def compute_outputs(self):
        self.enabled = self.count < self.limit
        self.mode = self.count % 3

    def advance(self, t, h):
        pass  # no state: the outputs follow the input
