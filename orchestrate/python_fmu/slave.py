"""A pythonfmu slave whose FMI interface is declared as data.

An FMU class lists its variables (name, causality, unit, range, the inputs an output depends
on) and implements three hooks: ``compute_outputs`` (the direct-feedthrough part, evaluated
lazily when an output is read after an input changed), ``advance`` (one communication step)
and ``internal_state`` / ``restore_internal_state``. The package does the FMI side: the
variables as data (``variables``), their registration and the get and set calls that refuse
non-finite or out-of-range values (``values``), the life cycle and its call-order checks
(here), FMU state (``fmu_state``) and the complete modelDescription pythonfmu leaves out
(``model_description``: units, ranges, ModelStructure dependencies, InitialUnknowns, a GUID
that is a hash of the sources).

pythonfmu 0.7 turns every Python exception into fmi2Fatal and has no way to return
fmi2Error, so a refused call is logged with status error when it is made and the next
``fmi2DoStep`` returns fmi2Discard: the master learns of it at the latest at that step, the
call changes nothing, and no exception ever escapes. Refused are: a NaN/Inf or out-of-range
value, a value set on an output or a calculated parameter, a value reference that is not a
variable of the call's type, a call in a state where the FMI 2.0 state machine does not allow
it, and an FMU state that this FMU cannot hold (``fmu_state``). The native FMUs
(fmu_src/c/fmi/fmi_common.h) log the same messages, return fmi2Error from the refused call and
discard the next doStep the same way.
"""

import math
import traceback
import types

from pythonfmu import Fmi2Slave, Real
from pythonfmu.enums import Fmi2Status

from . import exit_guard, model_description
from .fmu_state import MODES, FmuStateCalls, entry_checks
from .values import VariableValues


class StepRefused(Exception):
    """Raised by ``advance`` or ``compute_outputs`` when the model cannot go on (fmi2Discard)."""


#: The states in which the FMI 2.0 co-simulation state machine allows each life-cycle call.
_INSTANTIATED, _INITIALIZATION, _STEPPING = ((mode,) for mode in MODES[:3])

#: Exceptions that mean "the model cannot go on here": reported by their message alone.
#: The core raises ValueError for a domain problem; ArithmeticError covers overflow.
_REFUSALS = (StepRefused, ValueError, ArithmeticError)


#: The methods a master calls at every step, with what they call on every step. CPython
#: (3.11 on) specializes attribute access per code object, for the class it meets: a plant and
#: a controller in one process sharing one code object keep missing those caches, so each
#: subclass gets a copy of its own (measured: some 1.7 us a step for the pair).
PER_STEP_METHODS = ("get_real", "set_real", "do_step", "_refresh_outputs", "_call_refusing")


def own_copy(function):
    """``function`` with a code object of its own (the same code: the same behaviour)."""
    copy = types.FunctionType(function.__code__.replace(), function.__globals__, function.__name__,
                              function.__defaults__, function.__closure__)
    copy.__kwdefaults__, copy.__qualname__, copy.__doc__ = (function.__kwdefaults__, function.__qualname__,
                                                          function.__doc__)
    return copy


class TableSlave(VariableValues, FmuStateCalls, Fmi2Slave):
    """Base of the project's Python FMUs: maps FMI calls onto a model core. The value calls
    are in ``values.VariableValues``, the FMU state calls in ``fmu_state.FmuStateCalls``, the
    completion of the modelDescription in ``model_description``."""

    variables = ()
    #: The internal state (InternalField declarations): saved, restored and checked from this.
    internal_fields = ()

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        for name in PER_STEP_METHODS:
            if name not in vars(cls):
                setattr(cls, name, own_copy(getattr(cls, name)))

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        exit_guard.install()  # whatever the host, it must not abort when it exits
        self.modelName = type(self).__name__
        self._by_name = {v.name: v for v in self.variables}
        self._outputs = [v for v in self.variables if v.causality == "output"]
        self._time = 0.0
        self._mode = "instantiated"
        self._refusal = None
        self._outputs_stale = True
        for variable in self.variables:
            setattr(self, variable.name, 0.0 if variable.start is None else variable.start)
            self._register(variable)
        # value reference -> name, setter of the Real variables, for get_real and set_real
        reals = {vr: var.name for vr, var in self.vars.items() if isinstance(var, Real)}
        computed = {vr for vr, name in reals.items()
                    if self._by_name[name].causality in ("output", "calculatedParameter")}
        self._real_names = reals
        # pythonfmu gives every variable a plain setter; an output's refuses instead
        self._real_setters = {vr: self._output_setter(reals[vr]) if vr in computed
                              else self.vars[vr].setter for vr in reals}
        self._output_references = frozenset(computed)
        self._variable_at = {vr: self._by_name[var.name] for vr, var in self.vars.items()}
        self._settable = [v for v in self.variables if v.causality not in ("output", "calculatedParameter")]
        self._state_checks = entry_checks(self._settable, self.internal_fields)
        self._getters = {}        # references -> (getter, whether it reads an output)
        self._plain_inputs = {}   # references -> their names if all are unbounded Real inputs

    @property
    def stepping(self):
        """True once initialization has been exited (the FMU is in step mode)."""
        return self._mode == "stepping"

    # ----------------------------------------------------------------- hooks for subclasses
    def initialize(self):
        """Called when initialization ends, with every parameter and input already valid."""

    def compute_outputs(self):
        """Set the output attributes from the current inputs and internal state."""

    def parameters_changed(self):
        """Called in step mode whenever parameter values may have changed: when initialization
        ends (before ``initialize``), after an FMU state is restored and after a tunable
        parameter is set, so that what follows from the parameters alone is computed once,
        not at every step."""

    def advance(self, time, step):
        """Advance internal state from ``time`` by ``step``; raise StepRefused to discard."""
        raise NotImplementedError

    def parameter_problems(self):
        """Problems between parameters that no single range expresses (list of strings)."""
        return []

    def internal_state(self):
        """JSON-able internal state not held in FMI variables (from ``internal_fields``)."""
        return {f.key: f.dump(getattr(self, f.attribute)) for f in self.internal_fields}

    def restore_internal_state(self, state):
        for field in self.internal_fields:
            setattr(self, field.attribute, field.load(state[field.key]))

    # ----------------------------------------------------------------- refused calls
    _describing = False  # to_xml reads the start values through get_real & co.

    def _call_allowed(self, function, states):
        """True in one of ``states``; else the call is refused, naming it and the state."""
        if self._mode in states or self._describing:
            return True
        allowed = ", ".join(f"'{state}'" for state in states)
        self._refuse(f"{function} called in state '{self._mode}'; it is allowed in state {allowed} only")
        return False

    def _refresh_outputs(self):
        self._outputs_stale = False
        if self._refusal is not None:
            return
        self._call_refusing(self.compute_outputs, "outputs")
        if self._refusal is not None:
            for output in self._outputs:
                setattr(self, output.name, math.nan)

    def warn(self, message):
        """Log a warning (fmi2Warning): the FMU goes on, the master may want to know."""
        self.log(f"{self.instance_name}: {message}", Fmi2Status.warning)

    def zero_outputs(self):
        """Set every output to 0 (a defined value where the model has none to give yet)."""
        for output in self._outputs:
            setattr(self, output.name, 0.0)

    def _refuse(self, message):
        """Log an error now and make the next doStep return fmi2Discard."""
        self.log(f"{self.instance_name}: {message}", Fmi2Status.error)
        if self._refusal is None:
            self._refusal = message

    # ----------------------------------------------------------------- FMI life cycle
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        if not self._call_allowed("fmi2SetupExperiment", _INSTANTIATED):
            return
        if not math.isfinite(start_time):
            self._refuse(f"setupExperiment: start time {start_time!r} is not finite")
            return
        self._time = start_time

    def enter_initialization_mode(self):
        if self._call_allowed("fmi2EnterInitializationMode", _INSTANTIATED):
            self._mode = "initialization"

    def exit_initialization_mode(self):
        if not self._call_allowed("fmi2ExitInitializationMode", _INITIALIZATION):
            return
        self._mode = "stepping"
        for problem in self.parameter_problems():
            self._refuse(f"invalid parameters: {problem}")
        if self._refusal is None:
            try:
                self.parameters_changed()
                self.initialize()
            except _REFUSALS as refused:
                self._refuse(f"initialization: {refused}")
            except Exception:
                self._refuse(f"initialization failed:\n{traceback.format_exc()}")
        self._outputs_stale = True

    def terminate(self):
        if self._call_allowed("fmi2Terminate", _STEPPING):
            self._mode = "terminated"

    def do_step(self, current_time, step_size):
        # the usual call (in step mode, at the FMU's time, a finite positive step) passes the
        # checks of _step_allowed without making them
        if not (self._mode == "stepping" and current_time == self._time and 0.0 < step_size < math.inf) \
                and not self._step_allowed(current_time, step_size):
            return False
        if self._outputs_stale:
            self._refresh_outputs()
        if self._refusal is not None:
            self.log(f"{self.instance_name}: fmi2DoStep at t = {current_time:g} s discarded: "
                     f"{self._refusal}", Fmi2Status.discard)
            return False
        try:
            self.advance(current_time, step_size)
        except _REFUSALS as refused:
            self.log(f"{self.instance_name}: fmi2DoStep at t = {current_time:g} s discarded: "
                     f"{refused}", Fmi2Status.discard)
            return False
        except Exception:
            self.log(f"{self.instance_name}: fmi2DoStep at t = {current_time:g} s failed:\n"
                     f"{traceback.format_exc()}", Fmi2Status.discard)
            return False
        self._time = current_time + step_size
        self._outputs_stale = True
        return True

    def _step_allowed(self, current_time, step_size):
        """Whether fmi2DoStep may step from ``current_time`` by ``step_size``; else it is
        refused or discarded, and logged."""
        if self._mode in MODES[:2]:
            self._refuse(f"fmi2DoStep called in state '{self._mode}'; initialization must be exited first")
            return False
        if not self._call_allowed("fmi2DoStep", _STEPPING):
            return False
        if not (math.isfinite(step_size) and step_size > 0.0):
            self.log(f"{self.instance_name}: fmi2DoStep at t = {current_time!r} s: step size "
                     f"{step_size!r} refused, it must be finite and > 0", Fmi2Status.discard)
            return False
        if not math.isclose(current_time, self._time, rel_tol=1e-12, abs_tol=1e-12):
            self.log(f"{self.instance_name}: fmi2DoStep from t = {current_time!r} s, but the FMU "
                     f"is at t = {self._time!r} s", Fmi2Status.discard)
            return False
        return True

    def _parameters_changed(self):
        self._call_refusing(self.parameters_changed, "parameters")

    def _call_refusing(self, hook, what):
        """Call ``hook``; what it raises refuses the FMU ("{what} at t = ...: why")."""
        try:
            hook()
        except _REFUSALS as refused:
            self._refuse(f"{what} at t = {self._time:g} s: {refused}")
        except Exception:  # never let an exception out: pythonfmu would make it fmi2Fatal
            self._refuse(f"{what} at t = {self._time:g} s failed:\n{traceback.format_exc()}")

    # ----------------------------------------------------------------- modelDescription
    def to_xml(self, model_options=None):
        self._describing = True
        try:
            root = super().to_xml(model_options or {})
        finally:
            self._describing = False
        return model_description.completed(root, self)
