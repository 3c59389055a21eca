"""A pythonfmu slave whose FMI interface is declared as data.

An FMU class lists its variables (name, causality, unit, range, the inputs an output depends
on) and implements three hooks: ``compute_outputs`` (the direct-feedthrough part, evaluated
lazily when an output is read after an input changed), ``advance`` (one communication step)
and ``internal_state`` / ``restore_internal_state``. This module does the FMI side: variable
registration, the complete modelDescription pythonfmu leaves out (units, ranges,
ModelStructure dependencies, InitialUnknowns, a GUID that is a hash of the sources), the
refusal of non-finite or out-of-range values, call-order checks and FMU state.

pythonfmu 0.7 turns every Python exception into fmi2Fatal and has no way to return
fmi2Error, so a refused call is logged with status error when it is made and the next
``fmi2DoStep`` returns fmi2Discard: the master learns of it at the latest at that step, the
call changes nothing, and no exception ever escapes. Refused are: a NaN/Inf or out-of-range
value, a value set on an output or a calculated parameter, a value reference that is not a
variable of the call's type, a call in a state where the FMI 2.0 state machine does not allow
it, and an FMU state that this FMU cannot hold (``fmu_state``). The native FMUs
(fmu_src/c/fmi_common.h) log the same messages, return fmi2Error from the refused call and
discard the next doStep the same way.
"""

import hashlib
import math
import traceback
import types
import uuid
from dataclasses import dataclass
from functools import cached_property
from operator import attrgetter
from pathlib import Path
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Initial, Fmi2Status

from . import exit_guard
from .fmu_state import (MODES, DeserializedState, LiveState, RefusedState, entry_checks, state_from_bytes,
                         state_problem, state_to_bytes)
from .unit_definitions import UNITS

_TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean}


@dataclass(frozen=True)
class Variable:
    """One FMI variable. ``depends_on`` lists, for an output, the inputs it feeds through."""

    name: str
    causality: str
    start: object = None
    unit: str = ""
    description: str = ""
    min: float = None
    max: float = None
    exclusive_min: bool = False  # the value must be strictly above ``min``
    variability: str = None
    depends_on: tuple = ()

    # cached: problem() asks for both on every value a master sets
    @cached_property
    def type_name(self):
        if isinstance(self.start, bool):
            return "Boolean"
        if isinstance(self.start, int):
            return "Integer"
        return "Real"

    @cached_property
    def resolved_variability(self):
        if self.variability:
            return self.variability
        if self.causality in ("parameter", "calculatedParameter"):
            return "fixed"
        return "continuous" if self.type_name == "Real" else "discrete"

    def problem(self, value):
        """Why ``value`` is not acceptable for this variable, or None."""
        if self.type_name == "Real" and not math.isfinite(value):
            return "is not finite"
        if self.min is not None:
            if self.exclusive_min and not value > self.min:
                return f"must be > {self.min:g}"
            if not self.exclusive_min and value < self.min:
                return f"must be >= {self.min:g}"
        if self.max is not None and value > self.max:
            return f"must be <= {self.max:g}"
        return None


class StepRefused(Exception):
    """Raised by ``advance`` or ``compute_outputs`` when the model cannot go on (fmi2Discard)."""


#: The states in which the FMI 2.0 co-simulation state machine allows each kind of call.
_INSTANTIATED, _INITIALIZATION, _STEPPING = ((mode,) for mode in MODES[:3])
_SET_STATES = MODES[:3]
_GET_STATES = MODES[1:]
_MASK = 0xFFFFFFFF  # pythonfmu hands value references over as C int: show them as unsigned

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


class TableSlave(Fmi2Slave):
    """Base of the project's Python FMUs: maps FMI calls onto a model core."""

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

    # ----------------------------------------------------------------- variable plumbing
    def _register(self, variable):
        kind = _TYPES[variable.type_name]
        causality = Fmi2Causality[variable.causality]
        variability = Fmi2Variability[variable.resolved_variability]
        initial = None
        if variable.causality == "calculatedParameter":
            initial = Fmi2Initial.calculated
        name = variable.name
        if variable.causality == "output" or variable.causality == "calculatedParameter":
            getter = self._output_getter(name)
            setter = None
        else:
            getter = self._plain_getter(name)
            setter = self._checked_setter(variable)
        self.register_variable(kind(name, causality=causality, variability=variability,
                                    initial=initial, description=variable.description or None,
                                    getter=getter, setter=setter))

    def _plain_getter(self, name):
        return lambda: getattr(self, name)

    def _output_getter(self, name):
        def get():
            if self._outputs_stale:
                self._refresh_outputs()
            return getattr(self, name)
        return get

    def _output_setter(self, name, function="fmi2SetReal"):
        variable = self._by_name[name]

        def refuse(value):
            self._refuse(f"{function}: {variable.causality} '{name}' cannot be set")
        return refuse

    def _checked_setter(self, variable):
        name = variable.name
        is_input = variable.causality == "input"
        if is_input and variable.type_name == "Real" and variable.min is None and variable.max is None:
            isfinite = math.isfinite

            def set_input(value):  # the one check an unbounded Real input needs, made cheap
                if isfinite(value):
                    setattr(self, name, value)
                    self._outputs_stale = True
                else:
                    self._refuse_value(variable, value, "is not finite")
            return set_input

        def set_value(value):
            if not is_input and self._mode == "stepping" and variable.resolved_variability != "tunable":
                self._refuse(f"{variable.causality} '{name}' is {variable.resolved_variability} "
                             f"and cannot be set after initialization (t = {self._time:g} s)")
                return
            problem = variable.problem(value)
            if problem is None:
                setattr(self, name, value)
                self._outputs_stale = True
                if not is_input and self._mode == "stepping":
                    self._parameters_changed()
            else:
                self._refuse_value(variable, value, problem)
        return set_value

    def _refuse_value(self, variable, value, problem):
        self._refuse(f"{variable.causality} '{variable.name}' = {value!r} refused at "
                     f"t = {self._time:g} s: it {problem}; the previous value "
                     f"{getattr(self, variable.name)!r} is kept")

    # ----------------------------------------------------------------- refused calls
    _describing = False  # to_xml reads the start values through get_real & co.

    def _call_allowed(self, function, states):
        """True in one of ``states``; else the call is refused, naming it and the state."""
        if self._mode in states or self._describing:
            return True
        allowed = ", ".join(f"'{state}'" for state in states)
        self._refuse(f"{function} called in state '{self._mode}'; it is allowed in state {allowed} only")
        return False

    def _variable_for(self, function, vr, type_name):
        """The Variable of value reference ``vr`` if it is a ``type_name``; else refused."""
        variable = self._variable_at.get(vr)
        if variable is None:
            self._refuse(f"{function}: value reference {vr & _MASK} is not a variable of {self.modelName}")
        elif variable.type_name != type_name:
            self._refuse(f"{function}: value reference {vr & _MASK} is '{variable.name}' of type "
                         f"{variable.type_name}, not {type_name}")
            variable = None
        return variable

    def _get_values(self, function, type_name, vrs, convert, default):
        if not self._call_allowed(function, _GET_STATES):
            return [default] * len(vrs)
        values = []
        for vr in vrs:
            variable = self._variable_for(function, vr, type_name)
            values.append(default if variable is None else convert(self.vars[vr].getter()))
        return values

    def _set_values(self, function, type_name, vrs, values):
        if not self._call_allowed(function, _SET_STATES):
            return
        for vr, value in zip(vrs, values):
            variable = self._variable_for(function, vr, type_name)
            if variable is None:
                continue
            setter = self.vars[vr].setter
            if setter is None:
                self._output_setter(variable.name, function)(value)
            else:
                setter(value)

    # A master gets and sets Reals at every step. pythonfmu's generic get_real and set_real
    # make an isinstance test and a getter call per value, most of the glue's time per step;
    # a master asks for the same references every step, so each list of them gets its
    # getter (one attrgetter: the values in one C call) and its outputs test once.
    def get_real(self, vrs):
        if self._mode in _GET_STATES:
            key = tuple(vrs)
            if key not in self._getters:
                self._getters[key] = self._getter_of(key)
            known = self._getters[key]
            if known is not None:
                getter, reads_outputs = known
                if self._outputs_stale and reads_outputs:
                    self._refresh_outputs()
                values = getter(self)
                return list(values) if len(key) != 1 else [values]
        return self._get_values("fmi2GetReal", "Real", vrs, float, math.nan)

    def _getter_of(self, references):
        """(a function of the FMU giving the values of ``references``, whether one is an
        output), or None if one is not a Real variable's (refused by _get_values)."""
        names = self._real_names
        if any(vr not in names for vr in references):
            return None
        if not references:
            return (lambda slave: ()), False
        return attrgetter(*(names[vr] for vr in references)), not self._output_references.isdisjoint(references)

    def set_real(self, vrs, values):
        if not self._call_allowed("fmi2SetReal", _SET_STATES):
            return
        key = tuple(vrs)
        if key not in self._plain_inputs:
            self._plain_inputs[key] = self._plain_input_names(key)
        names = self._plain_inputs[key]
        if names and all(map(math.isfinite, values)):  # the usual case, set at once
            self.__dict__.update(zip(names, values))  # the variables are plain attributes
            self._outputs_stale = True
            return
        setters = self._real_setters
        for vr, value in zip(vrs, values):
            setter = setters.get(vr)
            if setter is None:
                self._variable_for("fmi2SetReal", vr, "Real")
            else:
                setter(value)

    def get_integer(self, vrs):
        return self._get_values("fmi2GetInteger", "Integer", vrs, int, 0)

    def get_boolean(self, vrs):
        return self._get_values("fmi2GetBoolean", "Boolean", vrs, bool, False)

    def set_integer(self, vrs, values):
        self._set_values("fmi2SetInteger", "Integer", vrs, values)

    def set_boolean(self, vrs, values):
        self._set_values("fmi2SetBoolean", "Boolean", vrs, values)

    def get_string(self, vrs):
        if self._call_allowed("fmi2GetString", _GET_STATES) and vrs:
            self._not_provided("fmi2GetString")
        return [""] * len(vrs)

    def set_string(self, vrs, values):
        if self._call_allowed("fmi2SetString", _SET_STATES) and vrs:
            self._not_provided("fmi2SetString")

    def _not_provided(self, function):
        # logged and not kept, as pythonfmu's C side refuses what it does not provide itself
        self.log(f"{self.instance_name}: {function} is not provided by {self.modelName}: it has no "
                 "String variables", Fmi2Status.error)

    def _plain_input_names(self, references):
        """The names of ``references`` if every one is an unbounded Real input (whose only
        check is that the value is finite), else () (each value then goes to its setter)."""
        names = []
        for vr in references:
            variable = self._by_name.get(self._real_names.get(vr))
            if variable is None or variable.causality != "input" or variable.min is not None \
                    or variable.max is not None:
                return ()
            names.append(variable.name)
        return tuple(names)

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

    # ----------------------------------------------------------------- FMU state
    @cached_property
    def _guid(self):
        return self._source_guid()

    def _get_fmu_state(self):
        return LiveState({
            "fmu": self.modelName,
            "guid": self._guid,
            "time": self._time,
            "mode": self._mode,
            "refusal": self._refusal,
            "values": {v.name: getattr(self, v.name) for v in self._settable},
            "internal": self.internal_state(),
        })

    def _set_fmu_state(self, state):
        """Take ``state`` if a live instance of this FMU can hold it; else refuse it and keep
        the FMU's own (fmu_state.state_problem)."""
        function = ("fmi2DeSerializeFMUstate" if isinstance(state, (DeserializedState, RefusedState))
                    else "fmi2SetFMUstate")
        if isinstance(state, RefusedState):
            problem = state.problem
        else:
            problem = state_problem(state, self.modelName, self._guid, self._state_checks)
        if problem is not None:
            self._refuse(f"{function}: state refused: {problem}")
            return
        kept = self._get_fmu_state()
        try:
            self._restore(state)
        except Exception:  # a subclass's restore_internal_state: never let it out
            self._restore(kept)
            self._refuse(f"{function}: state refused:\n{traceback.format_exc()}")

    def _restore(self, state):
        for variable in self._settable:
            value = state["values"][variable.name]
            setattr(self, variable.name, float(value) if variable.type_name == "Real" else value)
        self._time = float(state["time"])
        self._mode = state["mode"]
        self._refusal = state["refusal"]
        self.restore_internal_state(state["internal"])
        self._outputs_stale = True
        if self._mode == "stepping":
            self._parameters_changed()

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

    # pythonfmu calls these two on the class: what is not a state is refused when it is set
    @staticmethod
    def _fmu_state_to_bytes(state):
        return state_to_bytes(state)

    @staticmethod
    def _fmu_state_from_bytes(data):
        return state_from_bytes(data)

    # ----------------------------------------------------------------- modelDescription
    def to_xml(self, model_options=None):
        self._describing = True
        try:
            root = super().to_xml(model_options or {})
        finally:
            self._describing = False
        root.set("guid", self._source_guid())
        root.attrib.pop("generationDateAndTime", None)
        if getattr(type(self), "description", None):
            root.set("description", type(self).description)
        self._add_unit_definitions(root)
        self._complete_variables(root)
        self._write_model_structure(root)
        return root

    def _source_guid(self):
        """A GUID that is a hash of the FMU's Python sources: same sources, same GUID."""
        digest = hashlib.sha256()
        folder = Path(self.resources or ".")
        for path in sorted(folder.rglob("*.py")):
            if "__pycache__" in path.parts:
                continue
            digest.update(path.relative_to(folder).as_posix().encode())
            digest.update(b"\0")
            digest.update(path.read_bytes())
        return "{" + str(uuid.UUID(bytes=digest.digest()[:16], version=5)) + "}"

    def _add_unit_definitions(self, root):
        used = sorted({v.unit for v in self.variables if v.unit})
        if not used:
            return
        unit_definitions = Element("UnitDefinitions")
        for name in used:
            unit = SubElement(unit_definitions, "Unit", name=name)
            SubElement(unit, "BaseUnit", UNITS[name].base_unit_attributes())
        position = list(root).index(root.find("CoSimulation")) + 1
        root.insert(position, unit_definitions)

    def _complete_variables(self, root):
        for element in root.find("ModelVariables"):
            variable = self._by_name[element.get("name")]
            type_element = element[0]
            if variable.causality == "calculatedParameter":
                type_element.attrib.pop("start", None)
            if variable.unit:
                type_element.set("unit", variable.unit)
            if variable.min is not None and variable.type_name == "Real":
                type_element.set("min", repr(float(variable.min)))
            if variable.max is not None and variable.type_name == "Real":
                type_element.set("max", repr(float(variable.max)))
            if variable.type_name == "Integer":
                if variable.min is not None:
                    type_element.set("min", str(int(variable.min)))
                if variable.max is not None:
                    type_element.set("max", str(int(variable.max)))

    def _write_model_structure(self, root):
        index = {v.name: i + 1 for i, v in enumerate(self.variables)}
        structure = root.find("ModelStructure")
        for child in list(structure):
            structure.remove(child)
        outputs = [v for v in self.variables if v.causality == "output"]
        if outputs:
            element = SubElement(structure, "Outputs")
            for variable in outputs:
                dependencies = " ".join(str(index[name]) for name in variable.depends_on)
                attributes = {"index": str(index[variable.name]), "dependencies": dependencies}
                if dependencies:
                    attributes["dependenciesKind"] = " ".join("dependent" for _ in variable.depends_on)
                SubElement(element, "Unknown", attributes)
        initial_unknowns = [v for v in self.variables
                            if v.causality in ("output", "calculatedParameter")]
        if initial_unknowns:
            element = SubElement(structure, "InitialUnknowns")
            # No dependencies attribute: in initialization an output may depend on any
            # parameter or input, which is what this (conservative, true) form says.
            for variable in initial_unknowns:
                SubElement(element, "Unknown", {"index": str(index[variable.name])})


def parameter_variables(*tables, causality="parameter"):
    """FMI parameters from tables of objects with name, default, unit, description, min, max."""
    return tuple(
        Variable(p.name, causality, p.default, unit=p.unit, description=p.description,
                 min=p.min, max=p.max, exclusive_min=p.exclusive_min)
        for table in tables for p in table)
