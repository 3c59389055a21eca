"""One FMU instance, FMI 2.0 or 3.0 co-simulation, driven call by call: the driver the
compliance checks and the tests share.

Every FMI call made through ``call`` returns the FMU's status as an int (fmpy raises for
discard and worse; the status is taken from its exception) and appends it to ``statuses``,
so a caller can tell a refusal from an acceptance. Values are set and got by variable name,
with the accessor of the variable's type. The instance's warnings and errors are in
``messages`` (``orchestrate.fmi.log``). The master does not drive FMUs through this class:
its loop calls their C functions directly (``orchestrate.master.loop``).
"""

import ctypes
from pathlib import Path

from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave
from fmpy.model_description import read_model_description

from .. import scratch
from ..extraction import extract_archive, inspect_archive
from ..python_fmu import exit_guard
from . import log

OK, WARNING, DISCARD, ERROR, FATAL, PENDING = range(6)
STATUS_NAMES = ("ok", "warning", "discard", "error", "fatal", "pending")
#: A status at or above this refuses the call: discard, error, fatal.
REFUSED = DISCARD
#: fmpy's accessor suffix (getReal, setFloat64, ...) of each variable type.
FMI2_ACCESSORS = {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer",
                  "Boolean": "Boolean", "String": "String"}
FMI3_ACCESSORS = {**{name: name for name in ("Float32", "Float64", "Int8", "UInt8", "Int16", "UInt16",
                                              "Int32", "UInt32", "Int64", "UInt64", "Boolean",
                                              "String", "Binary")},
                  "Enumeration": "Int64"}


def raw_function(fmu, name):
    """A fresh handle on the FMU's C function ``name`` with no argtypes, so a call passes
    ready ctypes objects through unconverted (half the cost of fmpy's prototyped handle)."""
    function = fmu.dll[name]  # indexing, unlike attribute access, is not cached by ctypes
    function.restype = ctypes.c_int
    return function


def status_name(status):
    return f"status {STATUS_NAMES[status]}" if 0 <= status < len(STATUS_NAMES) else f"illegal status {status}"


class FmuDriver:
    """An FMI 2.0 or 3.0 co-simulation instance.

    ``fmu_path``: the .fmu (extracted to a temporary folder, removed by ``free``) or the
    folder of an unpacked FMU, or give ``unzip_dir`` and ``model_description`` of an FMU
    already extracted. ``start_values``
    ({name: value}) are set right after instantiation; ``token`` replaces the GUID /
    instantiation token (to test that a wrong one is refused); ``instantiate=False`` leaves
    the instantiation to ``instantiate()``."""

    def __init__(self, fmu_path=None, name="instance", start_values=None, token=None,
                 unzip_dir=None, model_description=None, instantiate=True):
        self.path = Path(fmu_path) if fmu_path is not None else None
        if unzip_dir is None and self.path is not None and self.path.is_dir():
            unzip_dir = self.path  # an FMU unpacked already is used as it is
        if model_description is None and unzip_dir is None:
            inspect_archive(fmu_path, kind="FMU")  # before its modelDescription is read from it
        self.description = model_description or read_model_description(str(unzip_dir or fmu_path))
        self.version = int(self.description.fmiVersion[0])
        self.fmi3 = self.version == 3
        self.prefix = f"fmi{self.version}"
        self.name = name
        self.variables = {v.name: v for v in self.description.modelVariables}
        self.references = {v.name: v.valueReference for v in self.description.modelVariables}
        self.types = {v.name: v.type for v in self.description.modelVariables}
        self.outputs = [v.name for v in self.description.modelVariables if v.causality == "output"]
        self.accessors = FMI3_ACCESSORS if self.fmi3 else FMI2_ACCESSORS
        self.statuses = []
        self.start_time = 0.0
        self._extracted = None
        if unzip_dir is None:
            self._extracted = scratch.make_scratch("fmu")
            try:
                unzip_dir = extract_archive(fmu_path, self._extracted, kind="FMU")
            except Exception:
                scratch.remove_scratch(self._extracted)
                raise
        self.slave = (FMU3Slave if self.fmi3 else FMU2Slave)(
            guid=token or (self.description.instantiationToken if self.fmi3 else self.description.guid),
            unzipDirectory=str(unzip_dir), instanceName=name,
            modelIdentifier=self.description.coSimulation.modelIdentifier)
        # its binary is loaded now: a pythonfmu FMU, ours or not, must not crash us at exit
        exit_guard.install()
        self.messages = []
        if instantiate:
            self.instantiate()
            for variable, value in (start_values or {}).items():
                self.set(variable, value)

    # ---------------------------------------------------------------- life cycle
    def instantiate(self):
        """fmi2Instantiate / fmi3InstantiateCoSimulation with logging on (pythonfmu FMUs send
        nothing, not even errors, unless it is on); raises RuntimeError if no instance."""
        try:
            self.messages = log.instantiate_logged(self.slave, self.name, self.fmi3)
        except Exception:  # fmpy raises a plain Exception when the FMU returns no instance
            self.messages = log.LOGS[self.name]
            function = "fmi3InstantiateCoSimulation" if self.fmi3 else "fmi2Instantiate"
            raise RuntimeError(f"{function} of instance '{self.name}' returned no instance"
                               + self.last_message()) from None

    def call(self, function, *arguments):
        """``function(*arguments)`` (an fmpy method); its result, or None if refused. The
        status goes to ``statuses`` (see ``status``)."""
        try:
            result = function(*arguments)
        except FMICallException as failed:
            self.statuses.append(failed.status)
            return None
        self.statuses.append(OK)
        return result

    def status(self, function, *arguments):
        """``function(*arguments)``'s status as an int."""
        self.call(function, *arguments)
        return self.statuses[-1]

    def setup(self, start_time=0.0, stop_time=None):
        """fmi2SetupExperiment (FMI 3.0 takes the times at enter_initialization): a status."""
        self.start_time, self.stop_time = start_time, stop_time
        if self.fmi3:
            self.statuses.append(OK)
            return OK
        return self.status(self.slave.setupExperiment, None, start_time, stop_time)

    def enter_initialization(self):
        if self.fmi3:
            return self.status(self.slave.enterInitializationMode, None, self.start_time,
                               getattr(self, "stop_time", None))
        return self.status(self.slave.enterInitializationMode)

    def exit_initialization(self):
        return self.status(self.slave.exitInitializationMode)

    def initialize(self, start_time=0.0, stop_time=None):
        """Set up, enter and exit initialization mode; returns the driver (for chaining). The
        statuses are in ``statuses``."""
        self.setup(start_time, stop_time)
        self.enter_initialization()
        self.exit_initialization()
        return self

    def do_step(self, time, step, no_set_prior=True):
        return self.status(self.slave.doStep, time, step, no_set_prior)

    def reset(self):
        return self.status(self.slave.reset)

    def terminate(self):
        return self.status(self.slave.terminate)

    def free(self):
        """Terminate if possible, free the instance (a failed FMU may refuse either) and
        remove the folder it was extracted to. The library stays loaded: fmpy's freeLibrary
        unloads it under any other instance of the same FMU in the process."""
        for function in (self.slave.terminate, self.slave.freeInstance):
            try:
                function()
            except Exception:  # noqa: BLE001 (the instance's earlier failure is what matters)
                pass
        if self._extracted is not None:
            scratch.remove_scratch(self._extracted)
            self._extracted = None

    # ---------------------------------------------------------------- values
    def accessor(self, name):
        """fmpy's accessor suffix for the variable ``name`` (Real, Float64, Int32, ...)."""
        return self.accessors[self.types[name]]

    def set(self, name, value):
        """Set one variable; the status."""
        setter = getattr(self.slave, "set" + self.accessor(name))
        return self.status(setter, [self.references[name]], [value])

    def get(self, *names):
        """The values of ``names`` (one accessor type, Real / Float64 by default for no
        names); None if refused."""
        suffix = self.accessor(names[0]) if names else ("Float64" if self.fmi3 else "Real")
        getter = getattr(self.slave, "get" + suffix)
        return self.call(getter, [self.references[n] for n in names])

    # ---------------------------------------------------------------- FMU state
    def get_state(self):
        return self.slave.getFMUState() if self.fmi3 else self.slave.getFMUstate()

    def set_state(self, state):
        return self.slave.setFMUState(state) if self.fmi3 else self.slave.setFMUstate(state)

    def free_state(self, state):
        return self.slave.freeFMUState(state) if self.fmi3 else self.slave.freeFMUstate(state)

    def serialize(self, state):
        return self.slave.serializeFMUState(state) if self.fmi3 else self.slave.serializeFMUstate(state)

    def deserialize(self, data):
        return self.slave.deserializeFMUState(data) if self.fmi3 else self.slave.deSerializeFMUstate(data)

    # ---------------------------------------------------------------- log
    def logged(self, *fragments):
        """Whether one message the instance logged contains every fragment."""
        return any(all(f in message for f in fragments) for _, message in self.messages)

    def last_message(self):
        """': <the last error or discard the instance logged>', or ''."""
        text = log.last_error(self.name)
        return f": {text}" if text else ""
