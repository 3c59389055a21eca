"""Behaviour checks of the call sequence: the binary's exports, a run to the stop time, a
run of irregular steps, and an illegal call refused."""

import ctypes
import math
import pickle
from pathlib import Path

from ..fmi.driver import REFUSED, status_name
from ..fmi.termination import TerminateRequested
from . import proxied
from .declare import Finding, Questionable, behaviour_check, passed, skipped
from .driver import instantiated
from .runs import Experiment, reference_trace_file, run, terminated_note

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
#: Factors of the nominal step of the variable-step run (irregular, mean 2).
VARIABLE_STEP_FACTORS = (1.0, 0.5, 3.0, 0.25, 2.25, 5.0)


@behaviour_check(
    "binary exports", kind="static",
    fmi2="FMI 2.0.3 §2.1.1, §4.2: every function of the API is exported by the binary for the "
         "platform (§2.3 binaries/<platform>)",
    fmi3="FMI 3.0 'Header Files and Naming of Functions', 'FMU Distribution': every function of the"
         " API is exported",
    fails="there is no binary for this platform, it cannot be loaded, or it does not export a "
          "function of the API")
def binary_exports(unzip_dir, md):
    """The binary for this platform exists, loads, and exports every required function (an
    FMU checked through the isolation proxy: as its worker finds loading it)."""
    import fmpy
    fmi3 = md.fmiVersion.startswith("3")
    required = FMI3_REQUIRED_FUNCTIONS if fmi3 else FMI2_REQUIRED_FUNCTIONS
    behind = proxied.behind(unzip_dir)
    folder = Path(behind.real) if behind else Path(unzip_dir)
    platform = fmpy.platform_tuple if fmi3 else fmpy.platform
    identifier = (md.coSimulation or md.modelExchange).modelIdentifier
    suffix = {"linux": ".so", "darwin": ".dylib", "windows": ".dll"}[fmpy.system]
    library = proxied.real_binary(behind) if behind else folder / "binaries" / platform / (identifier + suffix)
    if not library.exists():
        present = sorted(p.relative_to(folder).as_posix()
                         for p in (folder / "binaries").rglob("*") if p.is_file())
        raise Finding(f"no binary for this platform: {library.relative_to(folder).as_posix()} is "
                      f"missing (the FMU has: {', '.join(present) or 'no binaries'})")
    if behind:
        missing = proxied.missing_exports(behind, required)
    else:
        try:
            handle = ctypes.CDLL(str(library))
        except OSError as error:
            raise Finding(f"{library.name} cannot be loaded: {error}") from None
        missing = [name for name in required if not hasattr(handle, name)]
    if missing:
        raise Finding(f"{library.name} does not export {len(missing)} required function"
                      f"{'s' if len(missing) > 1 else ''}: {', '.join(missing)}")
    return passed(f"{library.relative_to(folder).as_posix()} exports all {len(required)} "
                  f"required functions")


@behaviour_check(
    "call sequence",
    fmi2="FMI 2.0.3 §4.2.4: the state machine of co-simulation; §4.2.2 fmi2DoStep; §4.2.3 "
         "fmi2Terminated (a request to terminate ends the run)",
    fmi3="FMI 3.0 'Co-Simulation' state machine and fmi3DoStep (terminateSimulation ends the run)",
    fails="instantiation, initialization, a doStep, an output read or terminate is refused, or "
          "fmi3DoStep returns early unasked, on the way to the stop time",
    warns="an output is NaN with every input at its start value")
def call_sequence(unzip_dir, md):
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


@behaviour_check(
    "variable step size",
    fmi2="FMI 2.0.3 §4.3.1 canHandleVariableCommunicationStepSize; §4.2.3 fmi2LastSuccessfulTime",
    fmi3="FMI 3.0 CoSimulation canHandleVariableCommunicationStepSize; fmi3DoStep "
         "lastSuccessfulTime",
    fails="an irregular step is refused, or the FMU says it reached a time other than the stop time",
    skips="canHandleVariableCommunicationStepSize is not declared")
def variable_step(unzip_dir, md):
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


@behaviour_check(
    "illegal call sequence",
    fmi2="FMI 2.0.3 §2.1.3 fmi2Error (a function call not allowed in the current state) and §4.2.4:"
         " doStep only in stepComplete",
    fmi3="FMI 3.0 'Status Returned by Functions': a call not allowed in the current state must "
         "return fmi3Error",
    fails="doStep before initialization is exited (right after instantiation, or in initialization "
          "mode) is not refused")
def illegal_call(unzip_dir, md):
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
