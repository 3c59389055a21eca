"""The model of the pythonfmu check fixtures: a first-order lag x' = (u - x) / T with the
output y = x + k u, correct as it is; each fixture script breaks one thing on purpose."""

import math

from pythonfmu import DefaultExperiment

from orchestrate.python_fmu import InternalField, TableSlave, Variable


class LagFixture(TableSlave):
    description = "first-order lag x' = (u - x) / T, y = x + k u; a check fixture"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=2.0, step_size=0.01)
    variables = (
        Variable("k", "parameter", 2.0, description="feedthrough gain"),
        Variable("T", "parameter", 0.3, unit="s", min=0.0, exclusive_min=True, description="time constant"),
        Variable("u", "input", 1.0, description="input"),
        Variable("x", "output", description="the lag's state"),
        Variable("y", "output", description="x + k u", depends_on=("u",)),
    )
    internal_fields = (InternalField("_x", finite=False),)  # AcceptsNaN lets a NaN in
    _x = 0.5

    def initialize(self):
        self._x = 0.5

    def compute_outputs(self):
        self.x = self._x
        self.y = self._x + self.k * self.u

    def advance(self, time, step):
        self._x = self.u + (self._x - self.u) * math.exp(-step / self.T)
