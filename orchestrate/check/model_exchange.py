"""Behaviour checks of the Model Exchange interface: the ME call sequence over a short
integration (with its events), the continuous states' get/set round trip and nominals,
derivatives equal to the variables ModelStructure names as the states' derivatives, and
state events (a longer integration: each crossing of an event indicator an event that
changes something). Each skips an FMU without Model Exchange.

The integration is the checker's own, explicit Euler on steps of a hundredth of the default
step, short (MAX_STEPS): a check of the calls, not of accuracy; the master's solver is
orchestrate.master.model_exchange. Not checked yet: the derivatives against the states'
motion in co-simulation (the Reference FMUs' co-simulation steps by a fixed internal step,
so a short doStep does not show it).
"""

import ctypes
import math
from contextlib import contextmanager

import numpy as np

from ..fmi.driver import status_name
from ..fmi.log import instantiate_logged
from . import proxied
from .driver import last_logged_error
from .declare import Finding, Questionable, behaviour_check, passed, skipped

#: Euler steps of the call-sequence run
MAX_STEPS = 200
#: rounds of discrete-state updates at one event before the FMU is said not to settle
MAX_EVENT_ITERATIONS = 100
POINTER = ctypes.POINTER(ctypes.c_double)


class ModelExchangeRun:
    """One ME instance driven by fmpy (FMU2Model / FMU3Model), every refused call a Finding
    naming the call and the time, and what the instance logged last about it (through the
    isolation proxy: what its worker did, as the co-simulation checks' findings say)."""

    NAME = "check"

    def __init__(self, unzip_dir, md):
        from fmpy.fmi2 import FMU2Model
        from fmpy.fmi3 import FMU3Model
        self.md, self.fmi3 = md, md.fmiVersion.startswith("3")
        self.prefix = "fmi3" if self.fmi3 else "fmi2"
        self.nx, self.nz = md.numberOfContinuousStates, md.numberOfEventIndicators
        self.fmu = (FMU3Model if self.fmi3 else FMU2Model)(
            guid=md.guid, unzipDirectory=unzip_dir, modelIdentifier=md.modelExchange.modelIdentifier,
            instanceName=self.NAME)
        self.time = 0.0
        self.next_event = None
        self.events = []
        self.values_changed = False   # valuesOfContinuousStatesChanged since the last look
        self.idle_crossings = []      # (time, indicator) of crossings whose event changed nothing
        self.real_outputs = [v.valueReference for v in md.modelVariables
                             if v.causality == "output" and v.type in ("Real", "Float64")]
        proxied.prepare_instance(self.fmu, self.NAME)  # an FMU checked through the isolation proxy
        # logging as the checks always had it (off): only the errors an FMU logs anyway are kept
        self.call("Instantiate" + ("ModelExchange" if self.fmi3 else ""),
                  lambda: instantiate_logged(self.fmu, self.NAME, self.fmi3, logging_on=False))

    def call(self, name, function, *arguments):
        try:
            return function(*arguments)
        except Exception as error:
            status = getattr(error, "status", None)
            outcome = f"returned {status_name(status)}{last_logged_error(self.NAME)}" if status is not None \
                else f"failed: {error}"
            raise Finding(f"{self.prefix}{name} at t = {self.time:g} s {outcome}") from None

    def initialize(self, start, stop):
        self.time = start
        if self.fmi3:
            self.call("EnterInitializationMode", lambda: self.fmu.enterInitializationMode(startTime=start,
                                                                                           stopTime=stop))
        else:
            self.call("SetupExperiment", lambda: self.fmu.setupExperiment(startTime=start, stopTime=stop))
            self.call("EnterInitializationMode", self.fmu.enterInitializationMode)
        self.call("ExitInitializationMode", self.fmu.exitInitializationMode)
        self.update_discrete_states()
        self.call("EnterContinuousTimeMode", self.fmu.enterContinuousTimeMode)

    def update_discrete_states(self):
        name = "UpdateDiscreteStates" if self.fmi3 else "NewDiscreteStates"
        update = self.fmu.updateDiscreteStates if self.fmi3 else self.fmu.newDiscreteStates
        for _ in range(MAX_EVENT_ITERATIONS):
            more, terminate, _, values_changed, defined, next_time = self.call(name, update)
            self.values_changed = self.values_changed or values_changed
            if terminate:
                return True
            if not more:
                self.next_event = next_time if defined else None
                return False
        raise Finding(f"{self.prefix}{name} still asks for new discrete states after {MAX_EVENT_ITERATIONS} "
                      f"rounds at t = {self.time:g} s")

    def states(self):
        x = np.zeros(self.nx)
        if self.nx:
            self.call("GetContinuousStates", self.fmu.getContinuousStates, x.ctypes.data_as(POINTER), self.nx)
        return x

    def set_states(self, x):
        x = np.ascontiguousarray(x, dtype=float)
        self.call("SetContinuousStates", self.fmu.setContinuousStates, x.ctypes.data_as(POINTER), self.nx)

    def derivatives(self):
        dx = np.zeros(self.nx)
        get = self.fmu.getContinuousStateDerivatives if self.fmi3 else self.fmu.getDerivatives
        if self.nx:
            self.call("GetContinuousStateDerivatives" if self.fmi3 else "GetDerivatives", get,
                      dx.ctypes.data_as(POINTER), self.nx)
        return dx

    def indicators(self):
        z = np.zeros(self.nz)
        if self.nz:
            self.call("GetEventIndicators", self.fmu.getEventIndicators, z.ctypes.data_as(POINTER), self.nz)
        return z

    def nominals(self):
        n = np.zeros(self.nx)
        if self.nx:
            self.call("GetNominalsOfContinuousStates", self.fmu.getNominalsOfContinuousStates,
                      n.ctypes.data_as(POINTER), self.nx)
        return n

    def set_time(self, time):
        self.time = time
        self.call("SetTime", self.fmu.setTime, time)

    def event(self):
        """Event mode, the discrete states updated, continuous-time mode; True if the FMU asks
        to terminate."""
        self.events.append(self.time)
        self.call("EnterEventMode", self.fmu.enterEventMode)
        if self.update_discrete_states():
            return True
        self.call("EnterContinuousTimeMode", self.fmu.enterContinuousTimeMode)
        return False

    def euler(self, h, steps):
        """Up to ``steps`` explicit Euler steps of ``h`` with time, state and step events;
        the indicators' sign changes that the event iteration met (a list of times)."""
        crossings = []
        z = self.indicators()
        for _ in range(steps):
            target = self.time + h
            if self.next_event is not None and self.next_event < target:
                target = max(self.next_event, self.time)
            x, dx = self.states(), self.derivatives()
            step = target - self.time
            self.set_time(target)
            if self.nx:
                self.set_states(x + step * dx)
            z_new = self.indicators()
            crossed = bool(np.any(np.sign(z_new) != np.sign(z)))
            enter, terminate = self.call("CompletedIntegratorStep", self.fmu.completedIntegratorStep)
            if terminate:
                return crossings
            time_event = self.next_event is not None and abs(self.time - self.next_event) <= 1e-12
            if crossed:
                crossings.append(self.time)
                before = self.observed()
                self.values_changed = False
            if crossed or time_event or enter:
                if self.event():
                    return crossings
            if crossed and not self.values_changed and np.array_equal(before, self.observed()):
                which = int(np.flatnonzero(np.sign(z_new) != np.sign(z))[0])
                self.idle_crossings.append((self.time, which))
            z = self.indicators()
        return crossings

    def observed(self):
        """The states and the Real outputs now: what an event may change."""
        getter = self.fmu.getFloat64 if self.fmi3 else self.fmu.getReal
        outputs = self.call("GetFloat64" if self.fmi3 else "GetReal", getter, self.real_outputs) \
            if self.real_outputs else []
        return np.concatenate([self.states(), np.array(outputs, dtype=float)])

    def rk4(self, span, substeps):
        """(the states now, the states after integrating ``span`` by classical RK4 in ``substeps``
        steps, inputs held); the FMU is left at the end."""
        initial = self.states()
        x, t, h = initial.copy(), self.time, span / substeps

        def f(time, states):
            self.set_time(time)
            self.set_states(states)
            return self.derivatives()
        for _ in range(substeps):
            k1 = f(t, x)
            k2 = f(t + h / 2, x + h / 2 * k1)
            k3 = f(t + h / 2, x + h / 2 * k2)
            k4 = f(t + h, x + h * k3)
            x, t = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4), t + h
        self.set_time(t)
        self.set_states(x)
        return initial, x

    def terminate(self):
        self.call("Terminate", self.fmu.terminate)




@contextmanager
def model_exchange_run(unzip_dir, md):
    run = ModelExchangeRun(unzip_dir, md)
    try:
        yield run
    finally:
        try:
            run.fmu.freeInstance()
        except Exception:  # a failed FMU may refuse even this; the finding matters more
            pass


def experiment(md):
    """(start, stop, the Euler step) from the default experiment."""
    default = md.defaultExperiment
    start = float(default.startTime) if default and default.startTime is not None else 0.0
    stop = float(default.stopTime) if default and default.stopTime is not None else start + 1.0
    step = float(default.stepSize) if default and default.stepSize is not None else (stop - start) / 500
    return start, stop, step / 100


def without_model_exchange(md, needs=()):
    """Why a Model Exchange check skips ``md``, or None when it runs: no such interface, or
    none of what the check ``needs`` ("continuous states", "event indicators")."""
    if md.modelExchange is None:
        return skipped("the FMU has no Model Exchange interface")
    counts = {"continuous states": md.numberOfContinuousStates, "event indicators": md.numberOfEventIndicators}
    missing = [need for need in needs if counts[need] == 0]
    return skipped(f"the FMU has no {missing[0]}") if missing else None


@behaviour_check(
    "ME call sequence",
    fmi2="FMI 2.0.3 §3.2.3: the state machine of Model Exchange (instantiate, set up, initialization, event "
         "mode, continuous-time mode, fmi2SetTime, fmi2SetContinuousStates, fmi2GetDerivatives, "
         "fmi2GetEventIndicators, fmi2CompletedIntegratorStep, fmi2Terminate); §3.2.2 the event iteration",
    fmi3="FMI 3.0 'Model Exchange' state machine and 'Event Mode': the same calls with "
         "fmi3UpdateDiscreteStates and fmi3GetContinuousStateDerivatives",
    fails="a call of the sequence is refused, the event iteration does not settle, or a derivative or event "
          "indicator is NaN or infinite",
    skips="the FMU has no Model Exchange interface")
def call_sequence(unzip_dir, md):
    """A short explicit-Euler integration through every call of the ME sequence, events handled."""
    skip = without_model_exchange(md)
    if skip:
        return skip
    start, stop, h = experiment(md)
    with model_exchange_run(unzip_dir, md) as run:
        run.initialize(start, stop)
        crossings = run.euler(h, MAX_STEPS)
        for name, values in (("derivative", run.derivatives()), ("event indicator", run.indicators())):
            if not np.all(np.isfinite(values)):
                raise Finding(f"a {name} is {float(values[~np.isfinite(values)][0])!r} at t = {run.time:g} s")
        run.terminate()
    return passed(f"{MAX_STEPS} Euler steps of {h:g} s from t = {start:g} s: {len(run.events)} events, "
                  f"{len(crossings)} event-indicator crossings")


@behaviour_check(
    "ME continuous states",
    fmi2="FMI 2.0.3 §3.2.2: fmi2SetContinuousStates / fmi2GetContinuousStates set and return the state "
         "vector; fmi2GetNominalsOfContinuousStates: nominal values > 0",
    fmi3="FMI 3.0 'Model Exchange': fmi3SetContinuousStates / fmi3GetContinuousStates; "
         "fmi3GetNominalsOfContinuousStates: nominals > 0",
    fails="the states got back differ from the states set, or a nominal is not a positive finite number",
    skips="the FMU has no Model Exchange interface or no continuous states")
def continuous_states(unzip_dir, md):
    """Set the states (moved by their nominals), get them back equal; nominals positive."""
    skip = without_model_exchange(md, needs=("continuous states",))
    if skip:
        return skip
    start, stop, _ = experiment(md)
    with model_exchange_run(unzip_dir, md) as run:
        run.initialize(start, stop)
        nominals = run.nominals()
        bad = [i for i, n in enumerate(nominals) if not (math.isfinite(n) and n > 0)]
        if bad:
            raise Finding(f"the nominal of continuous state {bad[0]} is {float(nominals[bad[0]])!r}, not > 0")
        moved = run.states() + 0.01 * nominals
        run.set_states(moved)
        back = run.states()
        if not np.array_equal(back, moved):
            i = int(np.flatnonzero(back != moved)[0])
            raise Finding(f"continuous state {i} set to {float(moved[i])!r} is got back as {float(back[i])!r}")
        run.terminate()
    return passed(f"{md.numberOfContinuousStates} states round trip; nominals {', '.join(f'{n:g}' for n in nominals)}")


@behaviour_check(
    "ME derivatives",
    fmi2="FMI 2.0.3 §3.2.2 fmi2GetDerivatives and §2.2.8 ModelStructure/Derivatives: the derivative "
         "variables are the derivatives of the states (the same model as the co-simulation interface)",
    fmi3="FMI 3.0 'Model Exchange' fmi3GetContinuousStateDerivatives and 'ModelStructure' "
         "ContinuousStateDerivative: the derivatives of the states",
    fails="the derivatives got disagree with the values of the variables ModelStructure names as the states' "
          "derivatives",
    warns="an FMU with co-simulation too: the states' mean rate over one default co-simulation step differs "
          "from their Model Exchange integration's by more than 5 % and what a first-order solver inside the "
          "FMU would miss (no clause makes the two interfaces one model, but a tool's user expects it)",
    skips="the FMU has no Model Exchange interface or no continuous states")
def derivatives(unzip_dir, md):
    """getDerivatives equals the der(x) variables' values; with co-simulation too, the states
    move over one default step as the derivatives, integrated (RK4), move them."""
    skip = without_model_exchange(md, needs=("continuous states",))
    if skip:
        return skip
    start, stop, _ = experiment(md)
    getter = "getFloat64" if md.fmiVersion.startswith("3") else "getReal"
    derivative_refs = [d.variable.valueReference for d in md.derivatives]
    with model_exchange_run(unzip_dir, md) as run:
        run.initialize(start, stop)
        dx = run.derivatives()
        # FMI 3: a derivative may be an array variable, read whole (the values as many as the states)
        count = {"nValues": md.numberOfContinuousStates} if md.fmiVersion.startswith("3") else {}
        declared = np.array(run.call("Get" + getter[3:], lambda: getattr(run.fmu, getter)(derivative_refs, **count)))
        step = motion_step(md)
        integrated = run.rk4(step, MOTION_SUBSTEPS) if step is not None else None
        dx_end = run.derivatives() if step is not None else None
        run.terminate()
    scale = 1e-9 * (1 + np.abs(dx))
    if np.any(np.abs(declared - dx) > scale):
        i = int(np.argmax(np.abs(declared - dx) - scale))
        name = md.derivatives[i].variable.name if len(md.derivatives) == len(dx) else f"derivative {i}"
        raise Finding(f"{run.prefix}GetDerivatives gives {float(dx[i])!r} for '{name}', "
                      f"whose variable reads {float(declared[i])!r} at t = {start:g} s")
    if integrated is None:
        return passed(f"the {len(dx)} derivatives equal their variables at t = {start:g} s (no co-simulation "
                      "interface, or array states, to compare their motion with)")
    initial, integrated = integrated
    moved = co_simulation_motion(unzip_dir, md, start, stop, step)
    if moved is None:
        return passed(f"the {len(dx)} derivatives equal their variables at t = {start:g} s (the states are not "
                      "readable in co-simulation)")
    slope_me, slope_cs = (integrated - initial) / step, (moved - initial) / step
    # a first-order solver inside the FMU misses the mean rate by up to half the rate's change
    bound = MOTION_AGREEMENT * (np.abs(slope_me) + np.abs(dx)) + 0.5 * np.abs(dx_end - dx) + \
        1e-9 * (1 + np.abs(initial)) / step
    if np.any(np.abs(slope_cs - slope_me) > bound):
        i = int(np.argmax(np.abs(slope_cs - slope_me) - bound))
        name = md.derivatives[i].variable.derivative.name
        raise Questionable(f"state '{name}' moves at {float(slope_cs[i]):.6g}/s over a co-simulation step of "
                           f"{step:g} s from t = {start:g} s, at {float(slope_me[i]):.6g}/s by the Model Exchange "
                           "derivatives: the two interfaces are not the same model there")
    return passed(f"the {len(dx)} derivatives equal their variables, and move the states as co-simulation does "
                  f"over {step:g} s")


#: How far the states' mean rates over one co-simulation step may differ from their Model
#: Exchange integration's, relative: the FMU's own co-simulation solver (a fixed Euler or RK4
#: step inside the FMU) is not the checker's RK4
MOTION_AGREEMENT = 0.05
MOTION_SUBSTEPS = 50


def motion_step(md):
    """The co-simulation step over which the motions are compared (the default step), or None
    where there is no co-simulation or a state is an array."""
    if md.coSimulation is None or any(getattr(d.variable, "dimensions", None) for d in md.derivatives):
        return None
    default = md.defaultExperiment
    return float(default.stepSize) if default and default.stepSize else 1e-3


def co_simulation_motion(unzip_dir, md, start, stop, step):
    """The states after one co-simulation step from the start (None: not got)."""
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave
    fmi3 = md.fmiVersion.startswith("3")
    references = [d.variable.derivative.valueReference for d in md.derivatives]
    fmu = (FMU3Slave if fmi3 else FMU2Slave)(guid=md.guid, unzipDirectory=unzip_dir,
                                            modelIdentifier=md.coSimulation.modelIdentifier, instanceName="motion")
    try:
        proxied.prepare_instance(fmu, "motion")
        fmu.instantiate()
        if fmi3:
            fmu.enterInitializationMode(startTime=start, stopTime=stop)
        else:
            fmu.setupExperiment(startTime=start, stopTime=stop)
            fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        fmu.doStep(start, step)
        return np.array((fmu.getFloat64 if fmi3 else fmu.getReal)(references), dtype=float)
    except Exception:  # the subject is Model Exchange: a co-simulation that refuses is its own checks' finding
        return None
    finally:
        try:
            fmu.freeInstance()
        except Exception:
            pass


#: The state-events run: Euler steps of a tenth of the default step, to the stop time or this many
STATE_EVENT_STEPS = 20000


@behaviour_check(
    "ME state events",
    fmi2="FMI 2.0.3 §3.1: an event indicator's change of sign is a state event, at which the master calls "
         "fmi2EnterEventMode and fmi2NewDiscreteStates; the indicators are declared for the model's switching",
    fmi3="FMI 3.0 'Model Exchange' / 'Event Indicators': a sign change of an event indicator is a state event "
         "handled in Event Mode",
    fails="the event mode of a crossing is refused or does not settle",
    warns="an event indicator crosses and its event changes nothing: no state, no output, no "
          "valuesOfContinuousStatesChanged (an indicator for no switching)",
    skips="the FMU has no Model Exchange interface or no event indicators, or none crosses over the run")
def state_events(unzip_dir, md):
    """Euler from the start towards the stop time: every crossing an event, and each such
    event changing something."""
    skip = without_model_exchange(md, needs=("event indicators",))
    if skip:
        return skip
    start, stop, h = experiment(md)
    h *= 10
    with model_exchange_run(unzip_dir, md) as run:
        run.initialize(start, stop)
        crossings = run.euler(h, min(STATE_EVENT_STEPS, max(1, int((stop - start) / h))))
        run.terminate()
    if not crossings:
        return skipped(f"no event indicator crossed over {run.time - start:g} s of Euler steps of {h:g} s")
    if run.idle_crossings:
        time, which = run.idle_crossings[0]
        raise Questionable(f"event indicator {which} crossed at t = {time:g} s and its event changed no state, "
                           f"no output and no continuous state value ({len(run.idle_crossings)} of "
                           f"{len(crossings)} crossings alike)")
    return passed(f"{len(crossings)} crossings over {run.time - start:g} s, each an event that changed the model")

