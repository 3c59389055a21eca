"""The checks' driver of one FMU instance, and what counts as a refusal.

"Refused" means a status of discard, error or fatal; ok and warning mean "accepted". A
terminate request (fmi2DoStep: fmi2Discard and fmi2Terminated; fmi3DoStep:
terminateSimulation) is legal: a run ends there (``TerminateRequested``, caught by
``runs.continue_run`` and the checks that step by themselves) and a check judges the points
before it. What counts as one is orchestrate.fmi.termination's rule, the master's too: a
discard the FMU explained with a logged refusal is a refusal (pythonfmu 0.7 answers
fmi2Terminated true after any discard). Inputs are driven with their start values (set in
initialization mode), unless a check says otherwise.
"""

import ctypes

from ..fmi import log
from ..fmi.driver import DISCARD, REFUSED, FmuDriver, raw_function, status_name
from ..fmi.termination import (TerminateRequested, fmi2_discard_asks_to_terminate, fmi2_last_successful_time,
                               is_terminate_request)
from ..fmi.variables import REAL_TYPES
from . import proxied
from .declare import Finding

#: (prefix, accessor suffix) -> the C type of one value
C_TYPES = {("fmi2", "Real"): ctypes.c_double, ("fmi2", "Integer"): ctypes.c_int,
           ("fmi2", "Boolean"): ctypes.c_int, ("fmi3", "Float64"): ctypes.c_double,
           ("fmi3", "Float32"): ctypes.c_float, ("fmi3", "Boolean"): ctypes.c_bool,
           **{("fmi3", f"{sign}Int{bits}"): getattr(ctypes, f"c_{sign.lower()}int{bits}")
              for sign in ("", "U") for bits in (8, 16, 32, 64)}}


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
        proxied.prepare_instance(self.fmu, self.name)  # an FMU checked through the isolation proxy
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
