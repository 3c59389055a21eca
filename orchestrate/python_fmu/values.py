"""The FMI side of a TableSlave's variable values: each ``Variable`` registered with pythonfmu
with a getter and a checked setter, and fmi2Get/fmi2Set of every type, refusing what the
variable or the state machine does not allow.

A master gets and sets Reals at every step, so those two calls have a fast path (see
``get_real``); the slave gives each FMU class its own copy of them (slave.PER_STEP_METHODS).
"""

import math
from operator import attrgetter

from pythonfmu import Boolean, Fmi2Causality, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Initial, Fmi2Status

from .fmu_state import MODES

_TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean}
#: The states in which the FMI 2.0 co-simulation state machine allows a value to be set or got.
SET_STATES = MODES[:3]
GET_STATES = MODES[1:]
_MASK = 0xFFFFFFFF  # pythonfmu hands value references over as C int: show them as unsigned


class VariableValues:
    """The get and set calls of TableSlave (a part of it: it uses the slave's ``_refuse``,
    ``_call_allowed``, ``_refresh_outputs`` and the tables its ``__init__`` makes)."""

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
        if not self._call_allowed(function, GET_STATES):
            return [default] * len(vrs)
        values = []
        for vr in vrs:
            variable = self._variable_for(function, vr, type_name)
            values.append(default if variable is None else convert(self.vars[vr].getter()))
        return values

    def _set_values(self, function, type_name, vrs, values):
        if not self._call_allowed(function, SET_STATES):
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
        if self._mode in GET_STATES:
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
        if not self._call_allowed("fmi2SetReal", SET_STATES):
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
        if self._call_allowed("fmi2GetString", GET_STATES) and vrs:
            self._not_provided("fmi2GetString")
        return [""] * len(vrs)

    def set_string(self, vrs, values):
        if self._call_allowed("fmi2SetString", SET_STATES) and vrs:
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
