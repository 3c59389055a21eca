"""The behaviour checks of ``orchestrate check``: what an FMU does, not what its XML says.

Each check runs in its own Python process (``python -m orchestrate.check.worker``), so a
crash (a signal) or a hang (the time limit) is a finding about that check, and the checker
itself survives. The parent extracts the FMU once and passes the folder; the worker loads
it with fmpy (FMU2Slave or FMU3Slave behind one small driver), runs the check and writes
its result as JSON to a file (not stdout, which the FMU may write to).

What counts, decided once here:
- Inputs are driven with their start values (set in initialization mode), unless a check
  says otherwise. Outputs are read at every communication point.
- "Refused" means a status of discard, error or fatal; ok and warning mean "accepted".
  An illegal call (doStep before initialization is exited) must be refused, at the call.
  A NaN input should be refused at the set call or, at the latest, at the next doStep (the
  project's pythonfmu FMUs log an error at the set and discard the step: pythonfmu cannot
  return an error status from a setter); no clause requires it, so a NaN accepted is a
  warning, and so is fatal for it (fatal leaves the instance unusable for a value a master
  can simply replace). Levels and clauses: ``clauses``; a ``Finding`` fails, a
  ``Questionable`` warns.
- A terminate request (fmi2DoStep: fmi2Discard and fmi2Terminated; fmi3DoStep:
  terminateSimulation) is legal: a run ends there (``TerminateRequested``, caught by
  ``continue_run`` and the checks that step by themselves) and a check judges the points
  before it. What counts as one is orchestrate.fmi.termination's rule, the master's too: a
  discard the FMU explained with a logged refusal is a refusal (pythonfmu 0.7 answers
  fmi2Terminated true after any discard).
- Runs are compared bit for bit (NaN equals NaN).
- The call sequence and the variable-step run go to the DefaultExperiment's stop time; the
  comparisons (determinism, reset, FMU state, two instances) cover the first
  ``COMPARISON_STEPS`` communication steps, which is where a nondeterminism or a lost or
  shared state shows, so that one FMU's check stays well within a minute on a shared
  machine (a Python FMU's step costs about 0.1 ms). Determinism compares a run with the
  call-sequence run, made in another process (a nondeterminism seeded by time, address or
  process shows there); state that leaks between instances of one process is what the
  two-instances check (separate runs, then side by side) catches.
"""

import ctypes
import json
import math
import os
import pickle
import signal
import subprocess
import sys
import time as clock
from pathlib import Path

import pythonfmu_exit_guard
from fmpy.fmi1 import FMICallException

from ..fmi import log
from ..fmi.driver import DISCARD, FATAL, REFUSED, FmuDriver, raw_function, status_name
from ..fmi.termination import (TerminateRequested, fmi2_discard_asks_to_terminate, fmi2_last_successful_time,
                               is_terminate_request)
from ..fmi.variables import REAL_TYPES
from .clauses import LEVELS
from .static import TYPES_WITHOUT_START
from ..scratch import scratch_folder

COMPARISON_STEPS = 3000
#: Communication steps before the dependency and NaN probes (a point in step mode).
PROBE_AFTER_STEPS = 3
#: Factors of the nominal step of the variable-step run (irregular, mean 2).
VARIABLE_STEP_FACTORS = (1.0, 0.5, 3.0, 0.25, 2.25, 5.0)
#: Environment variable naming the folder where checks of one FMU leave traces for others.
TRACES_VARIABLE = "ORCHESTRATE_CHECK_TRACES"

FMI2_REQUIRED_FUNCTIONS = (
    "fmi2GetTypesPlatform", "fmi2GetVersion", "fmi2SetDebugLogging", "fmi2Instantiate",
    "fmi2FreeInstance", "fmi2SetupExperiment", "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode", "fmi2Terminate", "fmi2Reset", "fmi2GetReal", "fmi2GetInteger",
    "fmi2GetBoolean", "fmi2GetString", "fmi2SetReal", "fmi2SetInteger", "fmi2SetBoolean",
    "fmi2SetString", "fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative",
    # co-simulation
    "fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives", "fmi2DoStep",
    "fmi2CancelStep", "fmi2GetStatus", "fmi2GetRealStatus", "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus", "fmi2GetStringStatus",
)
#: The common functions of fmi3Functions.h but the model-exchange and scheduled-execution
#: instantiation, and the co-simulation ones.
FMI3_REQUIRED_FUNCTIONS = (
    "fmi3GetVersion", "fmi3SetDebugLogging", "fmi3InstantiateCoSimulation", "fmi3FreeInstance",
    "fmi3EnterInitializationMode", "fmi3ExitInitializationMode", "fmi3EnterEventMode",
    "fmi3Terminate", "fmi3Reset",
    *(f"fmi3{verb}{kind}" for verb in ("Get", "Set") for kind in (
        "Float32", "Float64", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64",
        "UInt64", "Boolean", "String", "Binary", "Clock")),
    "fmi3GetNumberOfVariableDependencies", "fmi3GetVariableDependencies", "fmi3GetFMUState",
    "fmi3SetFMUState", "fmi3FreeFMUState", "fmi3SerializedFMUStateSize", "fmi3SerializeFMUState",
    "fmi3DeserializeFMUState", "fmi3GetDirectionalDerivative", "fmi3GetAdjointDerivative",
    "fmi3EnterConfigurationMode", "fmi3ExitConfigurationMode", "fmi3GetIntervalDecimal",
    "fmi3GetIntervalFraction", "fmi3GetShiftDecimal", "fmi3GetShiftFraction",
    "fmi3SetIntervalDecimal", "fmi3SetIntervalFraction", "fmi3SetShiftDecimal",
    "fmi3SetShiftFraction", "fmi3EvaluateDiscreteStates", "fmi3UpdateDiscreteStates",
    # co-simulation
    "fmi3EnterStepMode", "fmi3GetOutputDerivatives", "fmi3DoStep",
)

#: (prefix, accessor suffix) -> the C type of one value
C_TYPES = {("fmi2", "Real"): ctypes.c_double, ("fmi2", "Integer"): ctypes.c_int,
           ("fmi2", "Boolean"): ctypes.c_int, ("fmi3", "Float64"): ctypes.c_double,
           ("fmi3", "Float32"): ctypes.c_float, ("fmi3", "Boolean"): ctypes.c_bool,
           **{("fmi3", f"{sign}Int{bits}"): getattr(ctypes, f"c_{sign.lower()}int{bits}")
              for sign in ("", "U") for bits in (8, 16, 32, 64)}}


class Finding(Exception):
    """A check's failure: the message is the finding's detail; ``info`` what else was seen.
    ``level`` is "fail" (a clause of the standard is violated) or "warn" (Questionable)."""

    level = "fail"

    def __init__(self, detail, info=()):
        super().__init__(detail)
        self.info = list(info)


class Questionable(Finding):
    """A finding that no "shall" of the standard backs: legal but questionable, a warning."""

    level = "warn"


# ------------------------------------------------------------------------------ parent side
def run_in_subprocess(check, unzip_dir, time_limit, traces_dir=None):
    """Run behaviour check ``check`` on the extracted FMU in a fresh process (``traces_dir``:
    a folder the checks of this FMU share, see ``reference_trace_file``).

    Returns {"status": "pass"|"fail"|"skip", "detail": str, "info": [str]}; a crash, a hang
    past ``time_limit`` seconds or a worker that dies without a result is a "fail".
    """
    with scratch_folder("check") as scratch:
        result_file = scratch / "result.json"
        log_file = scratch / "log.txt"
        environment = dict(os.environ)
        # the worker imports this very orchestrate (and exit guard), installed or not
        roots = [str(Path(__file__).resolve().parents[2]), str(Path(pythonfmu_exit_guard.__file__).parent)]
        environment["PYTHONPATH"] = os.pathsep.join(
            dict.fromkeys(roots + [p for p in environment.get("PYTHONPATH", "").split(os.pathsep) if p]))
        environment.pop(TRACES_VARIABLE, None)
        if traces_dir is not None:
            environment[TRACES_VARIABLE] = str(traces_dir)
        with open(log_file, "wb") as log:
            # its own session, so that a hung worker and anything it started are killed together
            worker = subprocess.Popen(
                [sys.executable, "-m", "orchestrate.check.worker", check, str(unzip_dir),
                 str(result_file)], stdin=subprocess.DEVNULL, stdout=log, stderr=log,
                env=environment, start_new_session=True)
            try:
                code = worker.wait(timeout=time_limit)
            except subprocess.TimeoutExpired:
                os.killpg(worker.pid, signal.SIGKILL)
                worker.wait()
                return failed(f"did not finish within the time limit of {time_limit:g} s "
                              f"(a hang?); killed{log_tail(log_file)}")
            except BaseException:  # interrupted: leave no worker behind
                os.killpg(worker.pid, signal.SIGKILL)
                worker.wait()
                raise
        if result_file.exists():
            return read_result(result_file, log_file)
        if code < 0:
            return failed(f"the process running the FMU crashed: killed by "
                          f"{signal_name(-code)}{log_tail(log_file)}")
        return failed(f"the process running the FMU exited with code {code} without a "
                      f"result{log_tail(log_file)}")


def read_result(result_file, log_file):
    """The worker's result, checked: an FMU that corrupts the interpreter it runs in (seen
    with pythonfmu FMUs instantiated again after their last instance was freed) can make the
    worker write nonsense."""
    try:
        result = json.loads(result_file.read_text(encoding="utf-8"))
    except ValueError:
        result = None
    if not isinstance(result, dict) or result.get("status") not in LEVELS:
        return failed(f"the process running the FMU wrote no valid result (the FMU may have "
                      f"corrupted it){log_tail(log_file)}")
    return result


def signal_name(number):
    try:
        return signal.Signals(number).name
    except ValueError:
        return f"signal {number}"


def log_tail(log_file, lines=6):
    text = log_file.read_text(encoding="utf-8", errors="replace").strip().splitlines()
    if not text:
        return ""
    return "; last output:\n    " + "\n    ".join(line[:300] for line in text[-lines:])


def failed(detail, info=()):
    return {"status": "fail", "detail": detail, "info": list(info)}


def warned(detail, info=()):
    return {"status": "warn", "detail": detail, "info": list(info)}


def passed(detail="", info=()):
    return {"status": "pass", "detail": detail, "info": list(info)}


def skipped(detail):
    return {"status": "skip", "detail": detail, "info": []}


# ------------------------------------------------------------------------------ the driver
class Driver(FmuDriver):
    """The checks' view of one FMU instance (orchestrate.fmi.driver.FmuDriver): the scalar
    inputs and outputs it drives and reads, raw C handles for the calls made at every step,
    and ``require``-style calls that turn a refusal into a Finding."""

    def __init__(self, unzip_dir, model_description, instance_name):
        super().__init__(name=instance_name, unzip_dir=unzip_dir, model_description=model_description,
                         instantiate=False)
        self.md = model_description
        self.fmu = self.slave
        # scalars only: an FMI 3.0 array or a clocked variable needs calls the checks do not make
        scalars = [v for v in model_description.modelVariables if v.type in self.accessors
                   and v.type not in ("String", "Binary")
                   and not getattr(v, "dimensions", None) and not getattr(v, "clocks", None)]
        self.output_variables = [v for v in scalars if v.causality == "output"]
        self.input_variables = [v for v in scalars if v.causality == "input"]
        self.time = None
        self.terminated_at = None  # the step's start time where the FMU asked to terminate
        self.asked_to_terminate = False  # by the last step
        self.log_mark = 0  # the messages logged before stepping began (termination's rule)
        self._readers = self._do_step = None

    def instantiate(self):
        try:
            super().instantiate()
        except RuntimeError as error:
            raise Finding(str(error)) from None
        self._prepare_raw_calls()

    def _prepare_raw_calls(self):
        """Raw handles and ready arguments for the calls made at every step (doStep and the
        output reads): a 60000-step run spends most of its time in fmpy's wrappers otherwise."""
        component = ctypes.c_void_p(self.fmu.component)
        prefix = self.prefix
        self._readers = []
        for suffix, variables in group_by_accessor(self.output_variables, self.accessors).items():
            size = len(variables)
            values = (C_TYPES[prefix, suffix] * size)()
            arguments = [component, (ctypes.c_uint * size)(*[v.valueReference for v in variables]),
                         ctypes.c_size_t(size), values]
            if self.fmi3:
                arguments.append(ctypes.c_size_t(size))
            self._readers.append((raw_function(self.fmu, f"{prefix}Get{suffix}"), arguments,
                                  values, [self.output_variables.index(v) for v in variables]))
        self._flags = [ctypes.c_bool() for _ in range(3)] + [ctypes.c_double()]
        self._flag_references = [ctypes.byref(flag) for flag in self._flags]
        self._do_step = (raw_function(self.fmu, f"{prefix}DoStep"), component)

    def initialize(self, start, stop, inputs=None):
        """Enter and exit initialization mode with the inputs at ``inputs`` ({variable: value},
        default their start values); raises Finding if the FMU refuses."""
        self.require(self.enter_initialization(start, stop), "entering initialization mode")
        for variable, value in (inputs or start_values(self.input_variables)).items():
            self.require(self.set_value(variable, value), f"setting input '{variable.name}' = {value!r}")
        self.require(self.exit_initialization(), "exitInitializationMode")
        self.time = start
        self.log_mark = len(self.messages)

    def enter_initialization(self, start, stop):
        """Set up (FMI 2.0) and enter initialization mode: the worse of the statuses."""
        return max(self.setup(start, stop), super().enter_initialization())

    def step(self, time, step_size):
        """One doStep from ``time``; returns its status (a refused step leaves ``self.time``)."""
        function, component = self._do_step
        if self.fmi3:
            status = function(component, ctypes.c_double(time), ctypes.c_double(step_size), True,
                              *self._flag_references)
            _, terminate, early_return, last_time = self._flags
            self.asked_to_terminate = is_terminate_request(status, terminate.value, self.messages, self.log_mark)
            if status < REFUSED and early_return.value:
                raise Finding(f"fmi3DoStep from t = {time!r} s by {step_size!r} s returned early at "
                              f"t = {last_time.value!r} s, which the instance did not allow")
        else:
            status = function(component, ctypes.c_double(time), ctypes.c_double(step_size), 1)
            self.asked_to_terminate = status == DISCARD and fmi2_discard_asks_to_terminate(
                self.fmu.dll, self.fmu.component, self.messages, self.log_mark)
        if status < REFUSED:
            self.time = time + step_size
        return status

    def time_reached(self):
        """(the time the FMU says it reached, where that comes from); the time is None when
        the FMU does not say (fmi2GetRealStatus(fmi2LastSuccessfulTime) is optional)."""
        if self.fmi3:
            return self._flags[3].value, "fmi3DoStep's lastSuccessfulTime"
        return (fmi2_last_successful_time(self.fmu.dll, self.fmu.component),
                "fmi2GetRealStatus(fmi2LastSuccessfulTime)")

    def require_step(self, time, step_size):
        """A step that must succeed; a terminate request raises TerminateRequested."""
        status = self.step(time, step_size)
        if self.asked_to_terminate:
            self.terminated_at = time
            raise TerminateRequested(time, step_size, self.time_reached()[0])
        if status >= REFUSED:
            raise Finding(f"doStep from t = {time!r} s by {step_size!r} s returned "
                          f"{status_name(status)}{self.last_message()}")

    def read_outputs(self):
        """The outputs' values, in ModelVariables order (a tuple)."""
        row = [None] * len(self.output_variables)
        for function, arguments, values, positions in self._readers:
            status = function(*arguments)
            if status >= REFUSED:
                raise Finding(f"reading the outputs at t = {self.time!r} s returned "
                              f"{status_name(status)}{self.last_message()}")
            for position, value in zip(positions, values):
                row[position] = value
        return tuple(row)

    def set_value(self, variable, value):
        return self.set(variable.name, value)

    def reset(self):
        self.require(super().reset(), f"{self.prefix}Reset")

    def require(self, status, what):
        if status >= REFUSED:
            raise Finding(f"{what} returned {status_name(status)}{self.last_message()}")


def last_logged_error(instance_name=None):
    """': <the last error or discard the FMU logged>' (of one instance, or of any), or ''."""
    text = log.last_error(instance_name)
    return f": {text}" if text else ""


def instantiated(unzip_dir, model_description, instance_name):
    driver = Driver(unzip_dir, model_description, instance_name)
    driver.instantiate()
    return driver


def group_by_accessor(variables, accessors):
    groups = {}
    for variable in variables:
        groups.setdefault(accessors[variable.type], []).append(variable)
    return groups




def parse_value(variable, text):
    if variable.type == "Boolean":
        return text in (True, "true", "1", 1)
    if variable.type in REAL_TYPES:
        return float(text)
    return int(text)


def start_values(variables):
    return {v: parse_value(v, v.start) for v in variables if v.start is not None}


# ------------------------------------------------------------------------------ experiment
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


# ------------------------------------------------------------------------------ the checks
def check_binary_exports(unzip_dir, md):
    """The binary for this platform exists, loads, and exports every required function."""
    import fmpy
    fmi3 = md.fmiVersion.startswith("3")
    platform = fmpy.platform_tuple if fmi3 else fmpy.platform
    identifier = md.coSimulation.modelIdentifier
    suffix = {"linux": ".so", "darwin": ".dylib", "windows": ".dll"}[fmpy.system]
    library = Path(unzip_dir) / "binaries" / platform / (identifier + suffix)
    if not library.exists():
        present = sorted(p.relative_to(unzip_dir).as_posix()
                         for p in (Path(unzip_dir) / "binaries").rglob("*") if p.is_file())
        raise Finding(f"no binary for this platform: {library.relative_to(unzip_dir).as_posix()} is "
                      f"missing (the FMU has: {', '.join(present) or 'no binaries'})")
    try:
        handle = ctypes.CDLL(str(library))
    except OSError as error:
        raise Finding(f"{library.name} cannot be loaded: {error}") from None
    required = FMI3_REQUIRED_FUNCTIONS if fmi3 else FMI2_REQUIRED_FUNCTIONS
    missing = [name for name in required if not hasattr(handle, name)]
    if missing:
        raise Finding(f"{library.name} does not export {len(missing)} required function"
                      f"{'s' if len(missing) > 1 else ''}: {', '.join(missing)}")
    return passed(f"{library.relative_to(unzip_dir).as_posix()} exports all {len(required)} "
                  f"required functions")


def check_call_sequence(unzip_dir, md):
    """Instantiate, initialize, step to the stop time reading the outputs, terminate, free."""
    experiment = Experiment(md)
    driver = instantiated(unzip_dir, md, "call_sequence")
    rows = run(driver, experiment, experiment.steps)
    driver.require(driver.status(driver.fmu.terminate), "terminate")
    driver.fmu.freeInstance()
    reference = reference_trace_file()
    if reference is not None:
        with open(reference, "wb") as file:
            pickle.dump(rows, file)
    for k, row in enumerate(rows):
        for variable, value in zip(driver.output_variables, row):
            if isinstance(value, float) and math.isnan(value):
                raise Questionable(f"output '{variable.name}' is NaN at t = {experiment.time(k):g} s "
                                   f"with every input at its start value")
    if driver.terminated_at is not None:
        return passed(f"{len(rows) - 1} steps of {experiment.step:g} s from {experiment.start:g} s, "
                      f"inputs at their start values{terminated_note(driver)}")
    return passed(f"{experiment.steps} steps of {experiment.step:g} s from {experiment.start:g} "
                  f"to {experiment.stop:g} s, inputs at their start values")


def reference_trace_file():
    """Where the call-sequence check leaves its outputs for the determinism check (a file in
    the parent's scratch folder of this FMU), or None outside ``check_fmu``."""
    folder = os.environ.get(TRACES_VARIABLE)
    return Path(folder) / "call_sequence.pickle" if folder else None


def check_readable_variables(unzip_dir, md):
    """Every declared variable can be read with the getter of its type, right after
    initialization and after the first step (both standards allow any variable to be read
    there), the independent variable included: FMI 2.0 and 3.0 say its "actual value can be
    inquired with fmi2GetReal / fmi3Get{VariableType}", and that value is the current
    communication point. A refusal names the variable, its value reference and the call."""
    experiment = Experiment(md)
    driver = instantiated(unzip_dir, md, "readable_variables")
    # the getter of every type (the driver's accessors), String and Binary included, which
    # no other check reads; clocks are read only in event mode, so not here
    readers = driver.accessors
    readable, not_read = [], {}
    for variable in md.modelVariables:
        if getattr(variable, "dimensions", None):
            not_read.setdefault("arrays", []).append(variable.name)
        elif getattr(variable, "clocks", None) or variable.type not in readers:
            not_read.setdefault("clocks and clocked variables" if variable.type == "Clock" or
                                getattr(variable, "clocks", None) else f"type {variable.type}",
                                []).append(variable.name)
        else:
            readable.append(variable)
    if not readable:
        return skipped("the FMU declares no variable a scalar getter reads")
    driver.initialize(experiment.start, experiment.stop)
    problems, lagging = read_each(driver, readable, readers, "after exitInitializationMode", experiment.start)
    ended = None
    try:
        driver.require_step(experiment.start, experiment.step)
    except TerminateRequested as request:  # legal: the reads before it are judged
        ended = f"{request} (legal): no reads after the first doStep"
    else:
        refused, late = read_each(driver, readable, readers, "after the first doStep", experiment.time(1))
        problems, lagging = problems + refused, lagging + late
    driver.free()
    info = [f"not read ({kind}, which need calls this check does not make): {', '.join(names)}"
            for kind, names in not_read.items()] + ([ended] if ended else [])
    if problems or lagging:
        problems += lagging
        shown = "; ".join(problems[:8]) + (f"; and {len(problems) - 8} more" if len(problems) > 8 else "")
        message = (f"{len(problems)} read{'s' if len(problems) > 1 else ''} of declared variables "
                   f"refused or wrong: {shown}")
        if len(problems) > len(lagging):
            raise Finding(message, info)
        # read, but not the communication point: no "shall" equates the two (an FMU whose
        # fixed solver step is longer than the communication step may report its own time)
        raise Questionable(f"the independent variable read {len(lagging)} time{'s' if len(lagging) > 1 else ''} "
                           f"away from the communication point: {shown}", info)
    return passed(f"all {len(readable)} declared variables read after initialization and after a step",
                  info)


def read_each(driver, variables, readers, moment, time):
    """Read each variable alone with the getter of its type: (the refusals, the reads of the
    independent variable that are not the communication point), as sentences."""
    problems, lagging = [], []
    logged_messages = log.LOGS.setdefault(driver.name, [])
    for variable in variables:
        function = f"{driver.prefix}Get{readers[variable.type]}"
        where = (f"'{variable.name}' (value reference {variable.valueReference}, {variable.causality}): "
                 f"{function} {moment} at t = {time:g} s")
        logged = len(logged_messages)
        try:
            (value,) = getattr(driver.fmu, "get" + readers[variable.type])([variable.valueReference])
        except FMICallException as error:
            said = [text for level, text in logged_messages[logged:] if level >= REFUSED]
            problems.append(f"{where} returned {status_name(error.status)}"
                            + (f": {' '.join(said[-1].split())[:200]}" if said else ""))
            continue
        if variable.causality == "independent" and not (
                isinstance(value, float) and math.isclose(value, time, rel_tol=1e-12, abs_tol=1e-12)):
            lagging.append(f"{where} read {value!r}, not the current communication point")
    return problems, lagging


def check_determinism(unzip_dir, md):
    """A run gives the outputs of the call-sequence run, made in another process, bit for bit
    (without that run, e.g. when it failed: two runs here, one instance after the other)."""
    experiment = Experiment(md)
    steps = comparison_steps(experiment)
    reference = reference_trace_file()
    traces = []
    if reference is not None and reference.exists():
        with open(reference, "rb") as file:
            traces.append(pickle.load(file)[:steps + 1])
    where = "this process and the call-sequence run's" if traces else "both in this process"
    while len(traces) < 2:
        driver = instantiated(unzip_dir, md, f"determinism_{len(traces) + 1}")
        traces.append(run(driver, experiment, steps))
        driver.free()
    difference = first_difference(driver, experiment, *traces)
    if difference:
        raise Questionable(f"two runs with the same inputs differ: {difference}")
    return passed(f"two runs of {len(traces[1]) - 1} steps ({where}) are identical{terminated_note(driver)}")


def check_reset(unzip_dir, md):
    """Run, reset, initialize again and rerun: the same outputs as the first run (a run that
    ended on a terminate request is terminated first, as the standard asks of a master)."""
    experiment = Experiment(md)
    steps = comparison_steps(experiment)
    driver = instantiated(unzip_dir, md, "reset")
    first = run(driver, experiment, steps)
    first_end, driver.terminated_at = driver.terminated_at, None
    if first_end is not None:
        driver.require(driver.status(driver.fmu.terminate), f"{driver.prefix}Terminate")
    driver.reset()
    second = run(driver, experiment, steps)
    driver.free()
    if first_end != driver.terminated_at:
        def ending(end, rows):
            return (f"asked to terminate in the step from t = {end:g} s" if end is not None
                    else f"ran {len(rows) - 1} steps")
        raise Finding(f"the run after {driver.prefix}Reset differs from the first run: the first "
                      f"{ending(first_end, first)}, the one after reset {ending(driver.terminated_at, second)} "
                      f"(a reset FMU must be in the state it had after instantiation)")
    difference = first_difference(driver, experiment, first, second)
    if difference:
        raise Finding(f"the run after {driver.prefix}Reset differs from the first run: {difference}")
    return passed(f"the run after reset equals the first ({len(second) - 1} steps){terminated_note(driver)}")


def state_not_declared(md, fmi2_flag):
    """A skip result if the capability flag (FMI 2.0 spelling) is not declared, else None."""
    if getattr(md.coSimulation, fmi2_flag):  # fmpy's name in both versions
        return None
    flag = fmi2_flag.replace("FMUstate", "FMUState") if md.fmiVersion.startswith("3") else fmi2_flag
    return skipped(f"{flag} is not declared")


def halfway(unzip_dir, md, instance_name):
    """A new instance run halfway through the comparison steps: (driver, experiment, middle, steps)."""
    experiment = Experiment(md)
    steps = comparison_steps(experiment)
    middle = steps // 2
    driver = instantiated(unzip_dir, md, instance_name)
    rows = run(driver, experiment, middle)
    if driver.terminated_at is not None:
        # the FMU asked to terminate before the middle: take the state halfway to that point
        steps = len(rows) - 1
        middle = steps // 2
        driver.free()
        driver = instantiated(unzip_dir, md, instance_name)
        run(driver, experiment, middle)
    return driver, experiment, middle, steps


def check_fmu_state(unzip_dir, md):
    """Get the state halfway, run on, set it back and rerun: the same outputs."""
    not_declared = state_not_declared(md, "canGetAndSetFMUstate")
    if not_declared:
        return not_declared
    driver, experiment, middle, steps = halfway(unzip_dir, md, "fmu_state")
    state = driver.get_state()
    first = continue_run(driver, experiment, middle, steps)
    driver.set_state(state)
    second = continue_run(driver, experiment, middle, steps)
    driver.free_state(state)
    driver.free()
    difference = first_difference(driver, experiment, first, second, middle)
    if difference:
        raise Finding(f"the FMU state taken at t = {experiment.time(middle):g} s does not restore "
                      f"the run: after setting it back, {difference}")
    return passed(f"state taken at t = {experiment.time(middle):g} s restores the run "
                  f"({steps - middle} steps compared)")


def check_serialized_state(unzip_dir, md):
    """Serialize the state halfway, run on, deserialize into a fresh instance and rerun there."""
    not_declared = state_not_declared(md, "canSerializeFMUstate")
    if not_declared:
        return not_declared
    original, experiment, middle, steps = halfway(unzip_dir, md, "serialized_state_original")
    state = original.get_state()
    data = original.serialize(state)
    original.free_state(state)
    first = continue_run(original, experiment, middle, steps)
    original.free()
    copy = instantiated(unzip_dir, md, "serialized_state_copy")
    run(copy, experiment, 0)
    restored = copy.deserialize(data)
    copy.set_state(restored)
    copy.free_state(restored)
    second = continue_run(copy, experiment, middle, steps)
    copy.free()
    difference = first_difference(copy, experiment, first, second, middle)
    if difference:
        raise Finding(f"the serialized state of t = {experiment.time(middle):g} s ({len(data)} bytes), "
                      f"deserialized into a new instance, does not restore the run: {difference}")
    return passed(f"the serialized state ({len(data)} bytes) restores the run in a new instance")


def check_two_instances(unzip_dir, md):
    """Two instances alive at once, stepped in turn with different inputs, each give what
    they give alone."""
    if md.coSimulation.canBeInstantiatedOnlyOncePerProcess:
        return skipped("canBeInstantiatedOnlyOncePerProcess is declared")
    experiment = Experiment(md)
    steps = comparison_steps(experiment)
    probe = Driver(unzip_dir, md, "probe")
    inputs_a = start_values(probe.input_variables)
    inputs_b = {}
    for variable, value in inputs_a.items():
        moved = perturbed(variable, value, 0.1)
        inputs_b[variable] = value if moved is None else moved
    alone = []
    for label, inputs in (("a", inputs_a), ("b", inputs_b)):
        driver = instantiated(unzip_dir, md, f"alone_{label}")
        alone.append(run(driver, experiment, steps, inputs))
        driver.free()
    a, b = instantiated(unzip_dir, md, "side_by_side_a"), instantiated(unzip_dir, md, "side_by_side_b")
    a.initialize(experiment.start, experiment.stop, inputs_a)
    b.initialize(experiment.start, experiment.stop, inputs_b)
    together = ([a.read_outputs()], [b.read_outputs()])
    ended = set()
    for k in range(steps):
        for driver, rows in zip((a, b), together):
            if driver in ended:
                continue
            try:
                driver.require_step(experiment.time(k), experiment.step)
            except TerminateRequested:
                ended.add(driver)
                continue
            rows.append(driver.read_outputs())
        if len(ended) == 2:
            break
    a.free()
    b.free()
    for label, expected, actual in zip(("first", "second"), alone, together):
        difference = first_difference(a, experiment, expected, actual)
        if difference:
            raise Finding(f"the {label} of two instances stepped side by side (different inputs) "
                          f"differs from its run alone: {difference}")
    changed = [v.name for v in inputs_a if inputs_a[v] != inputs_b[v]]
    return passed(f"two instances stepped in turn for {len(together[0]) - 1} steps equal their separate runs"
                  + (f" (inputs differing: {', '.join(changed)})" if changed else " (no inputs)")
                  + terminated_note(a))


def check_variable_step(unzip_dir, md):
    """Irregular communication steps complete and land on the stop time."""
    if not md.coSimulation.canHandleVariableCommunicationStepSize:
        return skipped("canHandleVariableCommunicationStepSize is not declared")
    experiment = Experiment(md)
    driver = instantiated(unzip_dir, md, "variable_step")
    driver.initialize(experiment.start, experiment.stop)
    time, k, smallest, largest = experiment.start, 0, math.inf, 0.0
    while time < experiment.stop:
        step_size = experiment.step * VARIABLE_STEP_FACTORS[k % len(VARIABLE_STEP_FACTORS)]
        if time + step_size > experiment.stop - 0.1 * experiment.step:
            step_size = experiment.stop - time  # the last step lands on the stop time, no sliver
        try:
            driver.require_step(time, step_size)
        except TerminateRequested:
            driver.free()
            return passed(f"{k} steps of {smallest:.3g} .. {largest:.3g} s{terminated_note(driver)}")
        driver.read_outputs()
        smallest, largest = min(smallest, step_size), max(largest, step_size)
        time = experiment.stop if step_size == experiment.stop - time else time + step_size
        k += 1
    reached, where = driver.time_reached()
    driver.free()
    if reached is not None and not math.isclose(reached, experiment.stop, rel_tol=1e-12, abs_tol=1e-12):
        raise Finding(f"after {k} irregular steps that end at the stop time {experiment.stop!r} s, "
                      f"{where} says the FMU is at t = {reached!r} s")
    return passed(f"{k} steps of {smallest:.3g} .. {largest:.3g} s reached the stop time "
                  f"{experiment.stop:g} s", [f"{where}: {reached!r} s" if reached is not None else
                                             f"{where} is not available: the landing is not confirmed "
                                             f"by the FMU"])


def check_illegal_call(unzip_dir, md):
    """doStep before initialization is exited is refused with a status, not a crash."""
    experiment = Experiment(md)
    observed = []
    for moment in ("right after instantiation", "in initialization mode"):
        driver = instantiated(unzip_dir, md, "illegal_" + moment.split()[-1])
        if moment == "in initialization mode":
            driver.require(driver.enter_initialization(experiment.start, experiment.stop),
                           "entering initialization mode")
        status = driver.step(experiment.start, experiment.step)
        if status < REFUSED:
            raise Finding(f"doStep {moment} (before exitInitializationMode) returned "
                          f"{status_name(status)}: an illegal call must be refused")
        observed.append(f"{moment}: {status_name(status)}")
        driver.fmu.freeInstance()
    return passed("doStep before initialization is exited is refused (" + "; ".join(observed) + ")")


def check_nan_inputs(unzip_dir, md):
    """A NaN on each Real input is refused at the set call or at the next doStep."""
    experiment = Experiment(md)
    probe = Driver(unzip_dir, md, "probe")
    real_inputs = [v for v in probe.input_variables if v.type in REAL_TYPES]
    if not real_inputs:
        return skipped("the FMU has no Real inputs")
    outcomes = {}
    for variable in real_inputs:
        driver = instantiated(unzip_dir, md, f"nan_{variable.name}")
        run(driver, experiment, PROBE_AFTER_STEPS)
        if driver.terminated_at is not None:
            return skipped(f"the FMU asked to terminate before t = {experiment.time(PROBE_AFTER_STEPS):g} s")
        time = experiment.time(PROBE_AFTER_STEPS)
        where = f"{driver.prefix}Set{driver.accessors[variable.type]}"
        status = driver.set_value(variable, math.nan)
        if status < REFUSED:
            where, status = "the next doStep", driver.step(time, experiment.step)
        if status < REFUSED:
            raise Questionable(f"input '{variable.name}' = NaN at t = {time:g} s was accepted silently: "
                          f"the set call and the next doStep returned ok")
        if status == FATAL:
            raise Questionable(f"input '{variable.name}' = NaN at t = {time:g} s was answered with status "
                          f"fatal at {where}: expected discard or error (the instance stays usable)")
        outcomes.setdefault(f"refused at {where} with {status_name(status)}", []).append(variable.name)
        driver.free()
    return passed(f"NaN refused on all {len(real_inputs)} Real inputs",
                  [f"{outcome}: {', '.join(names)}" for outcome, names in outcomes.items()])


def check_dependencies(unzip_dir, md):
    """Perturb each input at a communication point and see which outputs change before the
    next step; a change the Outputs dependencies do not declare is a finding."""
    experiment = Experiment(md)
    driver = Driver(unzip_dir, md, "dependencies")
    if not driver.input_variables or not driver.output_variables:
        return skipped("the FMU has no inputs" if not driver.input_variables else "the FMU has no outputs")
    declared = declared_dependencies(md)
    driver.instantiate()
    run(driver, experiment, PROBE_AFTER_STEPS)
    if driver.terminated_at is not None:
        return skipped(f"the FMU asked to terminate before t = {experiment.time(PROBE_AFTER_STEPS):g} s")
    time = experiment.time(PROBE_AFTER_STEPS)
    baseline = driver.read_outputs()
    undeclared, info = [], []
    for variable, value in start_values(driver.input_variables).items():
        changed = set()
        for scale in (1e-3, -1e-3):
            moved = perturbed(variable, value, scale)
            if moved is None:
                continue
            driver.require(driver.set_value(variable, moved), f"setting input '{variable.name}' = {moved!r}")
            changed |= {o.name for o, a, b in zip(driver.output_variables, baseline, driver.read_outputs())
                        if not same_value(a, b)}
            driver.require(driver.set_value(variable, value), f"setting input '{variable.name}' back")
        for output in driver.output_variables:
            depends = declared.get(output.name)
            if depends is None:
                continue  # no dependency list: the output may depend on every input
            if output.name in changed and variable.name not in depends:
                undeclared.append(f"'{output.name}' changes with input '{variable.name}'")
            elif output.name not in changed and variable.name in depends:
                info.append(f"'{output.name}' declares a dependency on '{variable.name}' that did not "
                            f"show at t = {time:g} s (it may be inactive there)")
    driver.free()
    if undeclared:
        raise Finding(f"at t = {time:g} s, outputs change with inputs they declare no dependency on "
                        f"(a master would order them wrongly): {'; '.join(undeclared)}", info)
    if info:
        return warned(f"every output change observed at t = {time:g} s is declared, but "
                      f"{len(info)} declared dependenc{'ies' if len(info) > 1 else 'y'} did not show", info)
    return passed(f"every output change observed at t = {time:g} s is declared")


def check_start_values(unzip_dir, md):
    """Every variable whose start is exact (initial = "exact", the default of parameters,
    constants and FMI 3.0 inputs) reports that start when it is first readable: in
    initialization mode, nothing set (fmi2/fmi3Get* are allowed there; the Instantiated
    state allows no get). One get call per variable, so a refusal names its variable."""
    experiment = Experiment(md)
    fmi3 = md.fmiVersion.startswith("3")
    exact = [v for v in md.modelVariables if v.initial == "exact" and v.start is not None
             and v.type not in TYPES_WITHOUT_START]
    if not exact:
        return skipped("no variable has an exact start value")
    driver = instantiated(unzip_dir, md, "start_values")
    driver.require(driver.enter_initialization(experiment.start, experiment.stop),
                   "entering initialization mode")
    differences, refused = [], []
    for variable in exact:
        declared = declared_start(variable, fmi3)
        getter = getattr(driver.fmu, "get" + driver.accessors[variable.type])
        arguments = ([variable.valueReference], len(declared)) if fmi3 else ([variable.valueReference],)
        values = driver.call(getter, *arguments)
        label = f"'{variable.name}' (value reference {variable.valueReference})"
        if values is None:
            refused.append(f"{label}: {driver.prefix}Get{driver.accessors[variable.type]} returned "
                           f"{status_name(driver.statuses[-1])}{driver.last_message()}")
            continue
        reported = [reported_value(variable, value) for value in values]
        if reported != declared:
            shown = (lambda values: values[0] if len(values) == 1 else values)
            differences.append(f"{label}: declared start {shown(declared)!r}, reported {shown(reported)!r}")
    driver.free()
    if refused or differences:
        raise Finding("in initialization mode, nothing set: " + "; ".join(refused + differences))
    return passed(f"all {len(exact)} variables with an exact start report it in initialization mode")


def declared_start(variable, fmi3):
    """The declared start as the getter returns it: a list (FMI 3.0 arrays have several)."""
    text = variable.start
    if variable.type == "String":
        return [text]
    if variable.type == "Binary":
        return [bytes.fromhex(text) if isinstance(text, str) else bytes(text)]
    tokens = text.split() if isinstance(text, str) else [text]
    if variable.type == "Boolean":
        return [token in (True, "true", "1", 1) for token in tokens]
    if variable.type == "Float32":
        return [float(ctypes.c_float(float(token)).value) for token in tokens]
    if variable.type in REAL_TYPES:
        return [float(token) for token in tokens]
    return [int(token) for token in tokens]


def reported_value(variable, value):
    if variable.type == "String":
        return value.decode("utf-8") if isinstance(value, bytes) else value
    if variable.type == "Boolean":
        return bool(value)
    if variable.type in REAL_TYPES:
        return float(value)
    if variable.type == "Binary":
        return bytes(value)
    return int(value)


def declared_dependencies(md):
    """{output name: set of input names it declares, or None for "depends on every known"}."""
    declared = {}
    for unknown in md.outputs:
        if unknown.dependencies is None:
            declared[unknown.variable.name] = None
        else:
            declared[unknown.variable.name] = {v.name for v in unknown.dependencies}
    return declared


#: name -> function, in the report's order.
CHECKS = {
    "binary exports": check_binary_exports,
    "call sequence": check_call_sequence,
    "readable variables": check_readable_variables,
    "determinism": check_determinism,
    "reset": check_reset,
    "get/set FMU state": check_fmu_state,
    "serialized FMU state": check_serialized_state,
    "two instances": check_two_instances,
    "variable step size": check_variable_step,
    "illegal call sequence": check_illegal_call,
    "NaN inputs": check_nan_inputs,
    "dependencies": check_dependencies,
    "start values kept": check_start_values,
}


# ------------------------------------------------------------------------------ worker side
def worker(check, unzip_dir, result_file):
    from fmpy import read_model_description
    started = clock.perf_counter()
    try:
        md = read_model_description(unzip_dir)
        result = CHECKS[check](unzip_dir, md)
    except Finding as finding:
        result = {"status": finding.level, "detail": str(finding), "info": finding.info}
    except TerminateRequested as request:  # a check that does not end its run there itself
        result = skipped(f"{request}, which is legal, before the check could judge anything")
    except Exception as error:  # an fmpy error, a failed load, a missing function...
        result = failed(f"{type(error).__name__}: {' '.join(str(error).split())[:500]}"
                        f"{last_logged_error()}")
    result["seconds"] = round(clock.perf_counter() - started, 3)
    Path(result_file).write_text(json.dumps(result), encoding="utf-8")
