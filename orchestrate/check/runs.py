"""The runs the behaviour checks make and compare.

- Outputs are read at every communication point; runs are compared bit for bit (NaN
  equals NaN).
- The call sequence and the variable-step run go to the DefaultExperiment's stop time; the
  comparisons (determinism, reset, FMU state, two instances) cover the first
  ``COMPARISON_STEPS`` communication steps, which is where a nondeterminism or a lost or
  shared state shows, so that one FMU's check stays well within a minute on a shared
  machine (a Python FMU's step costs about 0.1 ms).
"""

import math
import os
import pickle
from pathlib import Path

from ..fmi.termination import TerminateRequested
from ..fmi.variables import REAL_TYPES
from ..overwrite import write_bytes

COMPARISON_STEPS = 3000
#: Communication steps before the dependency and NaN probes (a point in step mode).
PROBE_AFTER_STEPS = 3

#: Environment variable naming the folder where checks of one FMU leave traces for others.
TRACES_VARIABLE = "ORCHESTRATE_CHECK_TRACES"


class Experiment:
    """Start, stop and nominal step: the DefaultExperiment's, or fmpy's defaults without one."""

    def __init__(self, model_description):
        default = model_description.defaultExperiment
        self.start = float(default.startTime) if default and default.startTime is not None else 0.0
        self.stop = float(default.stopTime) if default and default.stopTime is not None else self.start + 1.0
        if default and default.stepSize is not None:
            self.step = float(default.stepSize)
        else:
            self.step = (self.stop - self.start) / 500
        self.steps = max(1, round((self.stop - self.start) / self.step))

    def time(self, k):
        return self.start + k * self.step


def run(driver, experiment, steps, inputs=None, on_step=None):
    """Initialize ``driver`` and take ``steps`` nominal steps; returns the outputs at every
    communication point (steps + 1 rows). ``on_step(k)`` runs before step k."""
    driver.initialize(experiment.start, experiment.stop, inputs)
    return continue_run(driver, experiment, 0, steps, on_step)


def continue_run(driver, experiment, first, last, on_step=None):
    """Steps ``first`` .. ``last`` - 1 and the outputs at each point; a terminate request ends
    the run there (``driver.terminated_at``), with the rows before it."""
    rows = [driver.read_outputs()]
    for k in range(first, last):
        if on_step is not None:
            on_step(k)
        try:
            driver.require_step(experiment.time(k), experiment.step)
        except TerminateRequested:
            break
        rows.append(driver.read_outputs())
    return rows


def terminated_note(driver):
    """' (the FMU asked to terminate at t = ...: legal, the run ended there)' or ''."""
    if driver.terminated_at is None:
        return ""
    said = driver.last_message()  # what the FMU logged before stepping, if anything
    return (f"; the FMU asked to terminate in the step from t = {driver.terminated_at:g} s "
            f"(legal: the run ended there, the points before it are judged){said}")


def first_difference(driver, experiment, expected, actual, first_step=0):
    """None if the traces are equal bit for bit, else where and how they differ."""
    for k, (row_a, row_b) in enumerate(zip(expected, actual)):
        for variable, a, b in zip(driver.output_variables, row_a, row_b):
            if not same_value(a, b):
                return (f"output '{variable.name}' at t = {experiment.time(first_step + k):g} s "
                        f"(communication point {first_step + k}): {a!r} then {b!r}")
    if len(expected) != len(actual):
        return f"{len(expected)} communication points then {len(actual)}"
    return None


def same_value(a, b):
    return a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b))


def comparison_steps(experiment):
    return min(experiment.steps, COMPARISON_STEPS)


def perturbed(variable, value, scale):
    """``value`` moved by ``scale`` relative to its size, staying inside [min, max]; None if
    no move fits (a Boolean is toggled, an integer moved by one)."""
    if variable.type == "Boolean":
        return not value
    if variable.type in REAL_TYPES:
        delta = scale * max(1.0, abs(value))
    else:
        delta = 1
    low = float(variable.min) if variable.min is not None else -math.inf
    high = float(variable.max) if variable.max is not None else math.inf
    for candidate in (value + delta, value - delta):
        if low <= candidate <= high and candidate != value:
            return candidate
    return None


def shared_model_description(unzip_dir):
    """The FMU's model description, parsed by the first check's process and kept (a pickle
    in the folder this FMU's checks share) for the others: each check runs in a process of
    its own, and parsing 10^5 variables takes seconds."""
    from fmpy import read_model_description
    folder = os.environ.get(TRACES_VARIABLE)
    kept = Path(folder) / "model_description.pickle" if folder else None
    if kept is not None and kept.is_file():
        with open(kept, "rb") as file:
            return pickle.load(file)
    md = read_model_description(unzip_dir)
    if kept is not None:
        write_bytes(kept, pickle.dumps(md))
    return md


def reference_trace_file():
    """Where the call-sequence check leaves its outputs for the determinism check (a file in
    the parent's scratch folder of this FMU), or None outside ``check_fmu``."""
    folder = os.environ.get(TRACES_VARIABLE)
    return Path(folder) / "call_sequence.pickle" if folder else None
