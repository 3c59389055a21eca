"""The FMU state of a TableSlave: its form, the checks a state must pass before it is taken,
and the calls that get, set and (de)serialize it (``FmuStateCalls``).

A state is a JSON-able dict: which FMU made it (``fmu``: the model name, ``guid``: the hash of
its sources), ``time``, ``mode``, ``refusal`` (the kept refusal or None), ``values`` (every
parameter and input by name) and ``internal`` (the FMU's internal state, one entry per
``InternalField`` the class declares). Serialized, it is that dict as UTF-8 JSON.

A state to restore is taken only if it holds what a live instance of the FMU can hold: the
same FMU, every entry there and no other, a finite time, a mode that exists, parameters and
inputs their setter would take (``Variable.problem``: finite Reals, the ranges), internal
entries as declared. pythonfmu calls the deserialization on the class, where nothing can be
logged and an exception would become fmi2Fatal, so bytes that are no state at all become a
``RefusedState`` and everything is judged, and logged, when the state is set. The messages
are the native FMUs' (fmu_src/c/fmi/fmu_state.c) where both check the same thing.
"""

import json
import math
import traceback
from dataclasses import dataclass
from functools import cached_property, partial

from .model_description import source_guid

#: The life-cycle states, in the order of the FMI 2.0 state machine (TableSlave._mode).
MODES = ("instantiated", "initialization", "stepping", "terminated")
STATE_KEYS = ("fmu", "guid", "time", "mode", "refusal", "values", "internal")
_STATE_ENTRIES = dict.fromkeys(STATE_KEYS)
#: A live state is a few kB; more than this is not parsed.
MAX_STATE_BYTES = 1 << 20


@dataclass(frozen=True)
class InternalField:
    """One entry of an FMU's internal state (an attribute, not an FMI variable); the FMU state
    saves, restores and checks it from this declaration alone.

    attribute: the instance attribute; the state's key is its name without leading '_'.
    length: a sequence of that many numbers (a tuple on the instance), None for one number.
    finite: a live instance only ever holds finite numbers there (a NaN or an infinity in a
    state is refused). optional: None is a value too (nothing latched yet)."""

    attribute: str
    length: int = None
    finite: bool = True
    optional: bool = False

    @property
    def key(self):
        return self.attribute.lstrip("_")

    def dump(self, value):
        return list(value) if self.length is not None else value

    def load(self, value):
        if value is None:
            return None
        return tuple(float(v) for v in value) if self.length is not None else float(value)

    def problem(self, value):
        """Why ``value`` (from a state) cannot be this field's, or None."""
        label = f"internal '{self.key}'"
        if value is None and self.optional:
            return None
        if self.length is None:
            return _number_problem(label, value, self.finite)
        if not isinstance(value, list) or len(value) != self.length:
            return f"{label} = {_short(value)}: it must be a list of {self.length} numbers"
        for index, element in enumerate(value):
            problem = _number_problem(f"internal '{self.key}[{index}]'", element, self.finite)
            if problem:
                return problem
        return None


def _is_number(value):
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _short(value):
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _number_problem(label, value, finite):
    if not _is_number(value):
        return f"{label} = {_short(value)}: it must be a number"
    try:
        number = float(value)
    except OverflowError:  # an integer of hundreds of digits
        return f"{label} = {_short(value)}: it is beyond the range of a Real"
    if finite and not math.isfinite(number):
        return f"{label} = {number!r}: it must be finite"
    return None


class RefusedState:
    """What deserialization gives for bytes that are no state: refused when it is set."""

    def __init__(self, data, problem):
        self.data, self.problem = bytes(data), problem


class DeserializedState(dict):
    """A state read from bytes: its problems are reported as fmi2DeSerializeFMUstate's."""


class LiveState(dict):
    """A state a live instance made (fmi2GetFMUstate): a host can hand it back, or hand it to
    another FMU, but not change it, so only whose it is needs checking."""


def state_to_bytes(state):
    """The serialized ``state``; never raises (a state that is not one serializes to bytes that
    deserialize to a refusal)."""
    if isinstance(state, RefusedState):
        return state.data
    try:
        return json.dumps(state).encode("utf-8")
    except (TypeError, ValueError):
        return b""


def state_from_bytes(data):
    """A DeserializedState, or a RefusedState saying why the bytes are none; never raises."""
    data = bytes(data)
    if len(data) > MAX_STATE_BYTES:
        return RefusedState(b"", f"{len(data)} bytes: more than a state can have ({MAX_STATE_BYTES})")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as error:
        return RefusedState(data, f"{len(data)} bytes that are not a state (not UTF-8 at byte {error.start})")
    try:
        state = json.loads(text)
    except (ValueError, RecursionError) as error:
        return RefusedState(data, f"{len(data)} bytes that are not a state (JSON: {error})")
    if not isinstance(state, dict):
        return RefusedState(data, f"the data holds a {type(state).__name__}, not a state")
    return DeserializedState(state)


def entry_checks(variables, internal_fields):
    """The checks ``state_problem`` makes of the entries of a state of an FMU with these
    parameters and inputs (``Variable``) and ``InternalField`` declarations: ({name: check},
    {key: check}), each check(value) giving a problem or None. Made once per instance."""
    return ({v.name: partial(_value_problem, v) for v in variables},
            {f.key: f.problem for f in internal_fields})


def state_problem(state, model_name, guid, checks):
    """Why ``state`` is not one a live instance of this FMU can hold, or None; ``checks``:
    ``entry_checks`` of the FMU. A LiveState of this FMU is one."""
    problem = identity_problem(state, model_name, guid)
    if problem:
        return problem
    if type(state) is LiveState:
        return None
    problem = _keys_problem("the state", state, _STATE_ENTRIES)
    if problem:
        return problem
    problem = _number_problem("time", state["time"], finite=True)
    if problem:
        return problem
    if state["mode"] not in MODES:
        return f"mode = {_short(state['mode'])}: it must be one of {', '.join(map(repr, MODES))}"
    if state["refusal"] is not None and not isinstance(state["refusal"], str):
        return f"refusal = {_short(state['refusal'])}: it must be a text or null"
    values, internal = checks
    return _entries_problem("values", state["values"], values) or _entries_problem("internal", state["internal"],
                                                                                   internal)


def identity_problem(state, model_name, guid):
    """Why ``state`` is not one of the FMU ``model_name`` built as ``guid``, or None."""
    if not isinstance(state, dict):
        return f"it is a {type(state).__name__}, not a state of {model_name}"
    if state.get("fmu") != model_name:
        return f"it is not a state of {model_name}: it is a state of {_short(state.get('fmu'))}"
    if state.get("guid") != guid:
        return (f"it is a state of {model_name} built from other sources (guid {_short(state.get('guid'))}, "
                f"this FMU's is {guid})")
    return None


def _entries_problem(what, mapping, checks):
    """Why ``mapping`` does not hold exactly the entries of ``checks`` ({key: check(value) ->
    problem or None}), each passing its check; or None."""
    if not isinstance(mapping, dict):
        return f"{what} = {_short(mapping)}: it must be a mapping of names to values"
    problem = _keys_problem(what, mapping, checks)
    if problem:
        return problem
    for key, check in checks.items():
        problem = check(mapping[key])
        if problem:
            return problem
    return None


def _keys_problem(what, mapping, expected):
    if mapping.keys() == expected.keys():
        return None
    for key in expected:
        if key not in mapping:
            return f"{what}: '{key}' is missing"
    for key in mapping:
        if key not in expected:
            return f"{what}: '{_short(key)[1:-1] if isinstance(key, str) else key}' is not an entry of it"
    return None


def _value_problem(variable, value):
    """Why ``value`` cannot be the parameter or input ``variable``'s, or None (Variable.problem
    after a test of its type; a message is made only for a problem)."""
    kind = variable.type_name
    if kind == "Real":
        if not _is_number(value):
            return _labelled(variable, value, "it must be a Real")
        try:
            value = float(value)
        except OverflowError:  # an integer of hundreds of digits
            return _labelled(variable, value, "it is beyond the range of a Real")
    elif kind == "Integer":
        if not isinstance(value, int) or isinstance(value, bool):
            return _labelled(variable, value, "it must be an Integer")
        if not -2**31 <= value < 2**31:
            return _labelled(variable, value, "it must be a 32-bit Integer")
    elif not isinstance(value, bool):
        return _labelled(variable, value, "it must be a Boolean")
    problem = variable.problem(value)
    return None if problem is None else _labelled(variable, value, f"it {problem}")


def _labelled(variable, value, problem):
    return f"{variable.causality} '{variable.name}' = {_short(value)}: {problem}"


class FmuStateCalls:
    """fmi2GetFMUstate, fmi2SetFMUstate and the (de)serialization of TableSlave (a part of it:
    it uses the slave's ``_refuse``, ``_parameters_changed`` and its hooks
    ``internal_state`` / ``restore_internal_state``)."""

    @cached_property
    def _guid(self):
        return source_guid(self.resources)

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

    # pythonfmu calls these two on the class: what is not a state is refused when it is set
    @staticmethod
    def _fmu_state_to_bytes(state):
        return state_to_bytes(state)

    @staticmethod
    def _fmu_state_from_bytes(data):
        return state_from_bytes(data)
