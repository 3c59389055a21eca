"""Setting the FMUs up for a run: extract and instantiate each (FMI 2.0 or 3.0, behind the
FMI 2.0 signatures the loop calls), apply the parameter values, initialize, release."""

import ctypes
import hashlib
import os
import shutil
import tempfile
from functools import partial
from pathlib import Path

import fmpy
from fmpy.fmi2 import FMU2Model, FMU2Slave
from fmpy.fmi3 import FMU3Model, FMU3Slave

from ..extraction import ExtractionBudget, extract_archive
from ..errors import one_line
from ..fmi.driver import FMI2_ACCESSORS, FMI3_ACCESSORS, raw_function
from ..fmi.log import LOGS, instantiate_logged
from ..fmi.platforms import binary_mismatch, carried_platforms, missing_binary
from ..python_fmu import exit_guard
from . import isolation as isolation_module
from . import last_words
from .steps import (ASKED_TO_TERMINATE, FMI2_VALUE_KINDS, FMI3_VALUE_KINDS, Accessor, FmuFailed, Instance, call,
                    last_refusal_in,
                    ports_in_order, text_getter)


class UnpackedFmus:
    """The FMUs of the runs given this, extracted into ``folder`` (the caller removes it):
    each distinct archive once, known by its content (SHA-256), and charged to ``budget``
    (an extraction.ExtractionBudget, default a fresh one) once, however many components share
    it, so the limits guard each archive and not the number of components using it. The
    runs of a sweep's worker share one of these; a single run has its own. Folders are
    numbered, never named after a component (the SSD chose those names). An FMU that may be
    instantiated only once per process (canBeInstantiatedOnlyOncePerProcess) gets a copy of
    its folder for each further component: a library loaded again from the same path would
    be the same library."""

    def __init__(self, folder, budget=None):
        self.folder = Path(folder)
        self.budget = budget or ExtractionBudget()
        self.digests = {}     # FMU path -> SHA-256 of the archive
        self.extracted = {}   # SHA-256 -> its folder
        self.owners = {}      # SHA-256 -> the component that uses the folder itself
        self.copies = {}      # component name -> its own copy (once-per-process FMUs)

    def unzip_directory(self, component):
        """The folder ``component``'s FMU is extracted in, extracting it the first time."""
        path = str(component.fmu_path)
        if path not in self.digests:
            self.digests[path] = archive_digest(component.fmu_path)
        digest = self.digests[path]
        if digest not in self.extracted:
            self.extracted[digest] = extract_fmu(component, self.folder / f"{len(self.extracted):05d}",
                                                 self.budget)
            self.owners[digest] = component.name
        if not once_per_process(component) or self.owners[digest] == component.name:
            return self.extracted[digest]
        if component.name not in self.copies:
            copy = self.folder / f"copy-{len(self.copies):05d}"
            shutil.copytree(self.extracted[digest], copy)
            self.copies[component.name] = str(copy)
        return self.copies[component.name]


def archive_digest(path):
    """SHA-256 of the file at ``path``."""
    digest = hashlib.sha256()
    with open(path, "rb") as file:
        for block in iter(lambda: file.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def once_per_process(component):
    return bool(getattr(component.kind, "canBeInstantiatedOnlyOncePerProcess", False))


def extract_fmu(component, folder, budget=None):
    """Extract one FMU into ``folder`` (charging ``budget``, an extraction.ExtractionBudget);
    the folder, as a string."""
    return str(extract_archive(component.fmu_path, folder, budget, kind="FMU",
                               label=f"component '{component.name}' ({component.fmu_path})"))


def instantiate(component, unpacked, isolation=None):
    """Instantiate ``component``'s FMU (FMI 2 or 3, co-simulation or model exchange as its
    plan says) from its folder in ``unpacked`` (an UnpackedFmus, which extracts it the first
    time); an Instance whose C functions all take (component, ...) the FMI 2 way, whatever
    the FMU's version (a Model Exchange one has no doStep: orchestrate.master.model_exchange
    integrates it). A component ``isolation`` (master.isolation.Isolation) names runs in a
    worker process: fmpy opens the isolation proxy in place of its binary."""
    model_description = component.model_description
    real_directory = tempfile.mkdtemp(prefix="remote-", dir=unpacked.folder) \
        if getattr(component, "remote", None) else unpacked.unzip_directory(component)  # served: no archive here
    isolated = isolation is not None and component.name in isolation
    unzip_directory = isolation_module.proxy_directory(
        component, real_directory, tempfile.mkdtemp(prefix="isolated-", dir=unpacked.folder)) \
        if isolated else real_directory
    fmi3 = component.fmi_version == "3.0"
    model_exchange = component.model_exchange
    function = ("fmi3InstantiateModelExchange" if model_exchange else "fmi3InstantiateCoSimulation") if fmi3 \
        else "fmi2Instantiate"
    last_words.note(component.name, function)
    identifier = component.model_identifier
    working_folder = os.getcwd()
    classes = (FMU3Model, FMU2Model) if model_exchange else (FMU3Slave, FMU2Slave)
    try:
        fmu = (classes[0] if fmi3 else classes[1])(
            guid=model_description.guid, unzipDirectory=unzip_directory,
            modelIdentifier=identifier, instanceName=component.name)
    except Exception as error:  # fmpy raises plain Exceptions, after changing the folder
        os.chdir(working_folder)
        raise FmuFailed(f"component '{component.name}' ({component.fmu_path}): "
                        f"{unloadable(unzip_directory, identifier, fmi3, error)}", None, "instantiation",
                        component.name) from None
    if isolated:
        try:  # a served component's server may refuse now (busy, another FMU)
            isolation_module.prepare(fmu.dll, component, real_directory, isolation, unpacked.folder)
        except BaseException:
            fmu.freeLibrary()
            raise
    else:
        exit_guard.install(fmu.dll._name)  # its binary is loaded now; any pythonfmu FMU, ours or not
    try:
        # pythonfmu FMUs send nothing, not even errors, to the logger unless logging is on
        log = instantiate_logged(fmu, component.name, fmi3)
    except Exception:
        fmu.freeLibrary()
        why = last_refusal_in(LOGS[component.name])
        raise FmuFailed(f"FMU '{component.name}': {function} failed" + (f": {why[:300]}" if why else ""), None,
                        "instantiation") from None
    handle = ctypes.c_void_p(fmu.component)
    prefix = "fmi3" if fmi3 else "fmi2"
    suffixes = FMI3_ACCESSORS if fmi3 else FMI2_ACCESSORS
    suffix_of_kind = {kind: suffixes[fmi_type] for fmi_type, kind in
                      (FMI3_VALUE_KINDS if fmi3 else FMI2_VALUE_KINDS).items()}
    accessors = {kind: accessor(fmu, prefix, suffix, fmi3) for kind, suffix in suffix_of_kind.items()}
    c_do_step = None if model_exchange else raw_function(fmu, f"{prefix}DoStep")
    do_step, terminate_simulation, last_successful_time = fmi3_do_step(c_do_step) if fmi3 and c_do_step else \
        (c_do_step, None, None)
    instance = Instance(component.name, fmu, handle, accessors, do_step, c_do_step, log,
                        prefix=prefix, do_step_name=f"{prefix}DoStep",
                        terminate_simulation=terminate_simulation, last_successful_time=last_successful_time,
                        isolated=isolated,
                        refused_set=partial(isolation_module.refused_set, fmu.dll, handle, component) if isolated
                        else None)
    instance.recorded = ports_in_order(instance, component.recorded)
    instance.do_step_call = last_words.call_id(component.name, instance.do_step_name)
    for kind_accessor in accessors.values():
        kind_accessor.get_call = last_words.call_id(component.name, kind_accessor.get_name)
        kind_accessor.set_call = last_words.call_id(component.name, kind_accessor.set_name)
    return instance


def unloadable(unzip_directory, identifier, fmi3, error):
    """Why the FMU's binary for this machine did not load, in one line naming the file and
    the platforms the FMU carries."""
    folder = Path(unzip_directory)
    library = folder / "binaries" / (fmpy.platform_tuple if fmi3 else fmpy.platform) / \
        f"{identifier}{fmpy.sharedLibraryExtension}"
    members = [p.relative_to(folder).as_posix() for p in (folder / "binaries").glob("*/*") if p.is_file()]
    carried = ", ".join(carried_platforms(members, identifier)) or "none"
    named = library.relative_to(folder).as_posix()
    if not library.is_file():  # the plan has checked this already, from the archive
        return missing_binary(members, identifier, "3.0" if fmi3 else "2.0")
    reason = binary_mismatch(library) or one_line(error).replace(f"{library}. ", "").replace(str(library), named)
    return f"{named} cannot be loaded: {reason} (the FMU carries binaries for {carried})"


def accessor(fmu, prefix, suffix, fmi3):
    """The get and set functions of one FMI type (fmi2GetInteger, fmi3SetFloat32, ...), the
    FMI 3 ones behind FMI 2 signatures (without the value count, which is the size here:
    the master moves scalars); a String get copies the texts it is given at once."""
    get_name, set_name = f"{prefix}Get{suffix}", f"{prefix}Set{suffix}"
    c_get, c_set = raw_function(fmu, get_name), raw_function(fmu, set_name)
    if fmi3:
        def get(instance, references, size, values):
            return c_get(instance, references, size, values, size)

        def set_values(instance, references, size, values):
            return c_set(instance, references, size, values, size)
    else:
        get, set_values = c_get, c_set
    if suffix == "String":  # the texts copied and checked at once
        get = text_getter(c_get, fmi3)
    return Accessor(get, set_values, get_name, set_name, c_get, c_set)


def fmi3_do_step(do_step):
    """fmi3DoStep behind the FMI 2 signature, and the c_bool and c_double it writes
    terminateSimulation and lastSuccessfulTime to. A set terminateSimulation adds
    ASKED_TO_TERMINATE to the status returned, so that steps.step looks further only when the
    status is above warning; the event and early-return flags are not used: the master asks
    for neither."""
    event, terminate, early, last = ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), ctypes.c_double()
    flags = (ctypes.pointer(event), ctypes.pointer(terminate), ctypes.pointer(early), ctypes.pointer(last))
    promise = {True: ctypes.c_bool(True), False: ctypes.c_bool(False)}

    def step(instance, time, step_size, no_set_prior):
        status = do_step(instance, time, step_size, promise[bool(no_set_prior.value)], *flags)
        return status + ASKED_TO_TERMINATE if terminate.value else status
    return step, terminate, last


def apply_parameters(plan, instances):
    for name, variable, value in plan.parameter_values:
        instance = instances[name]
        # fmpy's setters are named after the FMI function: setReal, setFloat64, setInt64...
        suffix = (FMI3_ACCESSORS if instance.prefix == "fmi3" else FMI2_ACCESSORS)[variable.type]
        setter = getattr(instance.fmu, f"set{suffix}")
        call(lambda: setter([variable.valueReference], [value]), instance,
             f"{instance.prefix}Set{suffix} ({variable.name} = {value!r})", plan.start_time)


def initialize(plan, instances, inputs=None):
    """Initialize every FMU; ``inputs`` (inputs.InputSetter) are set in initialization mode,
    where fmpy sets them."""
    start, stop = plan.start_time, plan.stop_time
    for instance in instances.values():
        fmu = instance.fmu
        if instance.prefix == "fmi2":
            call(lambda: fmu.setupExperiment(startTime=start, stopTime=stop), instance,
                 "fmi2SetupExperiment", start)
            call(fmu.enterInitializationMode, instance, "fmi2EnterInitializationMode", start)
        else:
            call(lambda: fmu.enterInitializationMode(startTime=start, stopTime=stop), instance,
                 "fmi3EnterInitializationMode", start)
        if inputs is not None and inputs.instance is instance:
            inputs.apply(start)
        call(fmu.exitInitializationMode, instance, f"{instance.prefix}ExitInitializationMode", start)


def release(instance):
    last_words.note(instance.name, f"{instance.prefix}FreeInstance")
    try:
        instance.fmu.freeInstance()
    except Exception:  # a failed FMU may refuse even this; the run's error matters more
        pass
