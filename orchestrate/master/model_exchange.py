"""Model Exchange: the components the master integrates rather than steps.

All Model Exchange (ME) components of a system form one ODE: their continuous states side
by side in one vector, solved by CVODE through fmpy's SUNDIALS binding (its
``fmpy.sundials.CVodeSolver``, given callbacks that serve every component at once). At each
right-hand-side evaluation the connections among the ME components are moved in dependency
order (the stages the planner made from ModelStructure's output dependencies; an algebraic
loop among them is refused when planning), then every component's derivatives are got.

Events, as FMI 2.0 section 3.1 and FMI 3.0 section 3.1 describe the ME master:
- time events: the smallest nextEventTime the components announce is a stop time of the
  integration;
- state events: CVODE's root finding on the event indicators of every component;
- step events: completedIntegratorStep's enterEventMode after each integration to a stop;
at an event every component enters event mode and the discrete states are updated (with
the connections moved between rounds) until none needs another round, then continuous-time
mode and CVODE restarts from the new states.

With co-simulation components beside them, the ME part advances as one unit over each
communication step (``advance``), its inputs from the co-simulation outputs held over the
step: CVODE then restarts at every communication point, where those inputs jump.

An isolated ME component (master.isolation) is integrated the same way: its fmpy wrapper's
calls go to the isolation proxy, which forwards them to the component's worker process.
"""

import ctypes
import math
from dataclasses import dataclass

import numpy as np

from ..errors import OrchestrateError
from ..fmi.termination import TerminateRequested
from . import last_words
from .steps import FmuFailed, compile_stage, move, raise_if_failed

CO_SIMULATION, MODEL_EXCHANGE = "CoSimulation", "ModelExchange"
INTERFACES = (CO_SIMULATION, MODEL_EXCHANGE)
#: CVODE's relative tolerance when the run gives none (the absolute one: this times each
#: state's nominal value, as fmpy sets it)
DEFAULT_RELATIVE_TOLERANCE = 1e-6
#: CVODE's internal steps allowed between two stops (a communication point or an event)
MAX_SOLVER_STEPS = 1_000_000
#: rounds of discrete-state updates at one event before the run is stopped
MAX_EVENT_ITERATIONS = 100


@dataclass
class ModelExchangePlan:
    """The ME part of a plan: its components (names, in SSD order), the stages of the links
    among them in dependency order, whether links from co-simulation components feed them
    (then CVODE restarts at each communication point), and CVODE's settings."""
    components: list
    stages: list
    fed_from_co_simulation: bool
    relative_tolerance: float
    max_step: float


#: CVODE's largest step when the run gives none, in communication steps: BDF left free (or
#: at 100 steps) takes steps of a second on the AUV's smooth closed loop, whose error over
#: 600 s then stops shrinking with the tolerance at 2e-6 m; at 10 steps it follows the
#: tolerance down to 1.5e-9 m (benchmarks/model_exchange.py prints both)
DEFAULT_MAX_STEP_IN_STEPS = 10


def checked_settings(relative_tolerance, max_step, step_size):
    """(relative tolerance, maximum step) of CVODE: the run's, checked, or the defaults
    (``step_size``: the communication step)."""
    tolerance = DEFAULT_RELATIVE_TOLERANCE if relative_tolerance is None else relative_tolerance
    if not (isinstance(tolerance, (int, float)) and math.isfinite(tolerance) and 0 < tolerance < 1):
        raise OrchestrateError(f"relative tolerance {relative_tolerance!r} must be a number between 0 and 1")
    step = DEFAULT_MAX_STEP_IN_STEPS * step_size if max_step is None else max_step
    if not (isinstance(step, (int, float)) and step > 0 and not math.isnan(step)):
        raise OrchestrateError(f"integrator maximum step {max_step!r} must be a number > 0")
    return float(tolerance), float(step)


@dataclass
class Member:
    """One ME component in the ODE: its Instance, where its states and event indicators sit
    in the system's vectors, and its FMI functions' names."""
    instance: object
    states: int
    indicators: int
    state_offset: int
    indicator_offset: int
    completed_step: bool          # needsCompletedIntegratorStep
    derivative_names: list        # der(x) names, for messages

    @property
    def fmi3(self):
        return self.instance.prefix == "fmi3"

    @property
    def derivatives_call(self):
        return "fmi3GetContinuousStateDerivatives" if self.fmi3 else "fmi2GetDerivatives"


class FmiCall:
    """An fmpy wrapper's call noted for last_words, its refusal made FmuFailed; its result."""

    def __init__(self, member):
        self.member = member

    def __call__(self, name, time, function, *arguments):
        instance = self.member.instance
        last_words.note(instance.name, f"{instance.prefix}{name}", time)
        try:
            return function(*arguments)
        except Exception as error:  # fmpy's FMICallException carries the status
            status = getattr(error, "status", None)
            if status is None:
                raise
            raise_if_failed(status, instance, f"{instance.prefix}{name}", time)
            raise


class ModelExchangeSystem:
    """The ME components of a run as one ODE (see the module's docstring). Made after their
    initialization, with their inputs set: it runs their initial event iteration, enters
    continuous-time mode and sets CVODE up. ``events`` lists the times of the events met."""

    def __init__(self, me_plan, instances, plan, time):
        from fmpy.sundials import CVodeSolver  # loaded only for runs with ME components

        self.plan = me_plan
        self.stages = [compile_stage(stage, instances) for stage in me_plan.stages]
        self.members, states, indicators = [], 0, 0
        for name in me_plan.components:
            description = plan.components[name].model_description
            member = Member(instances[name], description.numberOfContinuousStates,
                            description.numberOfEventIndicators, states, indicators,
                            bool(description.modelExchange.needsCompletedIntegratorStep),
                            [d.variable.name for d in description.derivatives])
            states, indicators = states + member.states, indicators + member.indicators
            self.members.append(member)
        self.calls = [FmiCall(member) for member in self.members]
        self.time = time
        self.events = []
        self.next_event = None
        self.failure = None
        self.update_discrete_states(time)  # FMI 2 and 3: exitInitializationMode leaves ME in event mode
        self.each("EnterContinuousTimeMode", time, lambda fmu: fmu.enterContinuousTimeMode())
        self.set_time(time)
        system = self

        class Solver(CVodeSolver):
            """fmpy's CVODE with the callbacks' failures kept: a failed right-hand side or root
            function returns -1 (CVODE then stops) and the failure is raised by ``step``."""

            def f(self, t, y, ydot, user_data):
                return system.guarded(CVodeSolver.f, self, t, y, ydot, user_data)

            def g(self, t, y, gout, user_data):
                return system.guarded(CVodeSolver.g, self, t, y, gout, user_data)

        self.solver = Solver(nx=states, nz=indicators, get_x=self.get_states, set_x=self.set_states,
                             get_dx=self.get_derivatives, get_z=self.get_indicators,
                             get_nominals=self.get_nominals, set_time=self.set_time, input=HeldInputs(),
                             startTime=time, maxStep=me_plan.max_step,
                             relativeTolerance=me_plan.relative_tolerance, maxNumSteps=MAX_SOLVER_STEPS)
        self.stop_time = stop_time_setter()
        quiet_errors(self.solver)

    # ------------------------------------------------------------------ the ODE's callbacks
    def guarded(self, function, *arguments):
        try:
            return function(*arguments)
        except Exception as error:  # back in CVODE no exception can pass: kept, raised by advance
            self.failure = self.failure or error
            return -1

    def each(self, name, time, action):
        """``action(fmu)`` for every member, the call named ``name`` (without its prefix)."""
        return [call(name, time, action, member.instance.fmu) for member, call in zip(self.members, self.calls)]

    def set_time(self, time):
        self.time = time
        for member, call in zip(self.members, self.calls):
            call("SetTime", time, member.instance.fmu.setTime, time)

    def blocks(self, pointer, size_of, offset_of):
        """(member, its call, pointer to its block of the vector at ``pointer``) for the members
        with a block."""
        base = ctypes.cast(pointer, ctypes.c_void_p).value
        double = ctypes.sizeof(ctypes.c_double)
        for member, call in zip(self.members, self.calls):
            if size_of(member):
                yield member, call, ctypes.cast(base + double * offset_of(member), ctypes.POINTER(ctypes.c_double))

    def state_blocks(self, pointer):
        return self.blocks(pointer, lambda m: m.states, lambda m: m.state_offset)

    def get_states(self, pointer, size):
        for member, call, block in self.state_blocks(pointer):
            call("GetContinuousStates", self.time, member.instance.fmu.getContinuousStates, block, member.states)

    def set_states(self, pointer, size):
        for member, call, block in self.state_blocks(pointer):
            call("SetContinuousStates", self.time, member.instance.fmu.setContinuousStates, block, member.states)

    def get_nominals(self, pointer, size):
        for member, call, block in self.state_blocks(pointer):
            call("GetNominalsOfContinuousStates", self.time, member.instance.fmu.getNominalsOfContinuousStates,
                 block, member.states)

    def get_derivatives(self, pointer, size):
        """Every member's derivatives at the states and time set, the connections among them
        moved first; a NaN or infinite derivative stops the run, naming it."""
        self.move_connections()
        for member, call, block in self.state_blocks(pointer):
            fmu = member.instance.fmu
            get = fmu.getContinuousStateDerivatives if member.fmi3 else fmu.getDerivatives
            call(member.derivatives_call[4:], self.time, get, block, member.states)
            values = np.ctypeslib.as_array(block, (member.states,))
            if not np.all(np.isfinite(values)):
                i = int(np.flatnonzero(~np.isfinite(values))[0])
                name = member.derivative_names[i] if i < len(member.derivative_names) else f"derivative {i}"
                raise FmuFailed(f"FMU '{member.instance.name}': {member.derivatives_call} gave '{name}' = "
                                f"{float(values[i])!r} at t = {self.time:g} s", self.time, "non-finite",
                                member.instance.name)

    def get_indicators(self, pointer, size):
        self.move_connections()
        for member, call, block in self.blocks(pointer, lambda m: m.indicators, lambda m: m.indicator_offset):
            call("GetEventIndicators", self.time, member.instance.fmu.getEventIndicators, block, member.indicators)

    def move_connections(self):
        """The links among the ME components, in dependency order."""
        for stage in self.stages:
            move(stage, self.time, False)

    # ------------------------------------------------------------------ integration and events
    def advance(self, time, until):
        """Integrate the ODE from ``time`` to ``until`` (the next communication point), through
        the events on the way; the states and outputs are then those at ``until``."""
        if self.plan.fed_from_co_simulation:  # its inputs jumped at the point
            self.set_time(time)
            self.solver.reset(time)
        while until - time > 1e-12 * max(1.0, abs(until)):
            target = until
            if self.next_event is not None and self.next_event < until:
                target = max(self.next_event, time)
            if target - time > 1e-12 * max(1.0, abs(target)):
                time = self.integrate(time, target)
            else:  # a time event now: no integration before it
                self.state_event = False
            self.set_time(time)
            self.move_connections()
            step_event = self.completed_integrator_step(time, until)
            time_event = self.next_event is not None and abs(time - self.next_event) <= 1e-12 * max(1.0, abs(time))
            if self.state_event or time_event or step_event:
                self.events.append(time)
                self.each("EnterEventMode", time, lambda fmu: fmu.enterEventMode())
                self.update_discrete_states(time, until)
                self.each("EnterContinuousTimeMode", time, lambda fmu: fmu.enterContinuousTimeMode())
                self.solver.reset(time)
        return time

    def integrate(self, time, target):
        """CVODE from ``time`` towards ``target``, which it does not pass; the time reached (a
        state event's, or ``target``). Sets ``state_event``."""
        # a stop where the model or its inputs change discontinuously: at a time event, and
        # with co-simulation inputs at the point; else CVODE steps on and interpolates
        stop = self.next_event
        if self.plan.fed_from_co_simulation:
            stop = target if stop is None else min(stop, target)
        if stop is not None:
            self.stop_time(self.solver.cvode_mem, stop)
        self.failure = None
        try:
            _, roots, reached = self.solver.step(time, target)
            # fmpy takes any positive flag for a root; CVODE's return at a stop time is one too
            self.state_event = bool(np.any(roots))
        except Exception as error:  # fmpy's RuntimeError for a failed CVode (or its message's TypeError)
            if self.failure is not None:
                raise self.failure from None
            detail = self.solver.error_info[3] if self.solver.error_info else str(error)
            names = ", ".join(self.plan.components)
            raise FmuFailed(f"CVODE failed integrating the Model Exchange components ({names}) from t = "
                            f"{time:g} s: {detail}", time, "error") from None
        if self.failure is not None:
            raise self.failure
        return reached

    def completed_integrator_step(self, time, until):
        """fmi2/fmi3CompletedIntegratorStep of the members that need it: whether one asks for
        event mode (a step event); a terminate request ends the run."""
        event = False
        for member, call in zip(self.members, self.calls):
            if member.completed_step:
                enter, terminate = call("CompletedIntegratorStep", time, member.instance.fmu.completedIntegratorStep)
                if terminate:
                    raise TerminateRequested(time, until - time, time, member.instance.name)
                event = event or bool(enter)
        return event

    def update_discrete_states(self, time, until=None):
        """Event iteration: every member's newDiscreteStates (FMI 3: updateDiscreteStates),
        the connections moved before each round, until none needs another; sets
        ``next_event`` to the earliest time event announced."""
        for _ in range(MAX_EVENT_ITERATIONS):
            self.move_connections()
            needed, announced = False, []
            for member, call in zip(self.members, self.calls):
                fmu = member.instance.fmu
                update = fmu.updateDiscreteStates if member.fmi3 else fmu.newDiscreteStates
                more, terminate, _, _, defined, next_time = call(
                    "UpdateDiscreteStates" if member.fmi3 else "NewDiscreteStates", time, update)
                if terminate:
                    raise TerminateRequested(time, 0.0 if until is None else until - time, time, member.instance.name)
                needed = needed or bool(more)
                if defined:
                    announced.append(next_time)
            if not needed:
                self.next_event = min(announced) if announced else None
                if self.next_event is not None and self.next_event < time:
                    raise FmuFailed(f"FMU '{self.members[0].instance.name}': a time event at t = "
                                    f"{self.next_event:g} s announced at t = {time:g} s, in the past",
                                    time, "error")
                self.move_connections()
                return
        names = ", ".join(self.plan.components)
        raise FmuFailed(f"the Model Exchange components ({names}) still need new discrete states after "
                        f"{MAX_EVENT_ITERATIONS} rounds of the event iteration at t = {time:g} s", time, "loop")


class HeldInputs:
    """What CVodeSolver sets its inputs with: the ME components' inputs are held over a
    communication step, so nothing."""

    def apply(self, time, *arguments, **options):
        pass


def quiet_errors(solver):
    """CVODE's failures reach the run's error through fmpy's handler only: SUNDIALS' own
    handler, which prints them to stderr, is cleared (the handlers are a stack)."""
    from fmpy.sundials.libraries import sundials_core
    from fmpy.sundials.sundials_context import SUNContext, SUNContext_PushErrHandler
    clear = sundials_core.SUNContext_ClearErrHandlers
    clear.argtypes, clear.restype = [SUNContext], ctypes.c_int
    clear(solver.sunctx)
    SUNContext_PushErrHandler(solver.sunctx, solver.ehfun_, None)


def stop_time_setter():
    """CVodeSetStopTime, which fmpy's binding leaves out: CVODE then never evaluates the model
    past a time event or a communication point (where inputs jump)."""
    from fmpy.sundials.libraries import sundials_cvode
    from fmpy.sundials.sundials_types import sunrealtype
    function = sundials_cvode.CVodeSetStopTime
    function.argtypes = [ctypes.c_void_p, sunrealtype]
    function.restype = ctypes.c_int
    return function
