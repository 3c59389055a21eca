"""FMUs in processes of their own: an isolated component's FMI calls go to a worker process
(worker.c) that loads the FMU's binary, through a proxy library (proxy.c) that the master
loads in place of that binary. The proxy exports the FMU's FMI 2.0 / 3.0 functions,
co-simulation and Model Exchange, so the master resolves and calls them as any FMU's
(instances.py, the Python loop, the compiled loop, every coupling scheme, the Model Exchange
integrator): nothing else knows a component is isolated.

What it buys: an FMU that crashes, calls exit(), aborts or exceeds the call timeout ends its
worker only; the call returns Fatal after a message naming the component, the call and the
signal or exit status, the run fails as on any Fatal (its rows kept, the other FMUs freed),
and the worker's stdout and stderr are in ``<component>.worker.log`` of the results folder.
The same worker also serves an FMU to masters over TCP (``orchestrate serve``: listen.h,
remote.py): a remote component's proxy is handed a connection instead of starting a worker.

What it costs: one exchange per FMU and step (the proxy batches the sets before a doStep and
the gets after it into it), two for an FMU whose outputs depend on its inputs. A local worker
exchanges its messages through a region of shared memory (a memfd) beside its socket pair: the
waiting side spins a bounded time, yielding its core between rounds, then sleeps on a futex,
and looks at the socket for the peer's end and at the clock for the call timeout meanwhile
(protocol.h). Two environment variables, read when a worker starts, choose otherwise:
ORCHESTRATE_ISOLATION_TRANSPORT=stream (the socket pair alone, as TCP to a Windows worker or a
served FMU always is) and ORCHESTRATE_ISOLATION_SPIN_US (the spin before sleeping, default
50). benchmarks/isolation_cost.py measures both transports. In Model Exchange: one exchange per
right-hand side of an FMU alone (setTime and setContinuousStates go with the derivatives) --
benchmarks/isolation_model_exchange.py.

Both are compiled with the machine's C compiler at first use into the build folder
(orchestrate.compiled), as the stepping kernel.
"""

import ctypes
import os
import re
import shutil
from dataclasses import dataclass
from pathlib import Path

import fmpy

from ... import compiled
from ...errors import OrchestrateError
from .remote import connected
from ..steps import FMI2_VALUE_KINDS, FMI3_VALUE_KINDS, VALUE_KINDS

FMI_KINDS = {"fmi2": FMI2_VALUE_KINDS, "fmi3": FMI3_VALUE_KINDS}

HERE = Path(__file__).resolve().parent
PROTOCOL = HERE / "protocol.h"
LISTEN = HERE / "listen.h"
RELAY = HERE / "relay.h"
WARNINGS = ("-std=c99", "-Wall", "-Wextra", "-O2")
#: The worker's exit status when it cannot load the FMU's binary (protocol.h).
UNLOADABLE = 125
#: The call timeout of an isolated component unless the run sets one (seconds).
DEFAULT_CALL_TIMEOUT = 60.0


@dataclass(frozen=True)
class Isolation:
    """Which components of a run are isolated (names), their call timeout in seconds (None:
    none), the folder their workers' logs go to and are kept in (a worker's failure names its
    log there; None: the caller's scratch folder, removed afterwards, so the failure quotes
    the log's last line only), and whether the proxy batches a step's sets
    and gets into its doStep (a run; False: every call is its own exchange with the FMU's own
    status and values, as the compliance checker needs, and no output is served from a doStep's
    reply on the strength of its declared dependencies, which the checker tests)."""
    components: frozenset
    call_timeout: object = DEFAULT_CALL_TIMEOUT
    log_folder: object = None
    batched: bool = True

    def __contains__(self, name):
        return name in self.components


def chosen(plan, isolate=None, call_timeout=None):
    """The Isolation of a run of ``plan``: the components its SSD marks isolated and those
    ``isolate`` names (True or "all": every one, co-simulation or Model Exchange; a name or a
    list of names; None or False: none more). An unknown name is refused in one line."""
    names = {name for name, component in plan.components.items() if getattr(component, "isolated", False)}
    if isolate is True or isolate == "all":
        names = set(plan.components)
    elif isolate:
        asked = [isolate] if isinstance(isolate, str) else list(isolate)
        unknown = [name for name in asked if name not in plan.components]
        if unknown:
            looks_like_a_system = any(name.endswith((".ssp", ".fmu")) or "/" in name for name in unknown)
            raise OrchestrateError(f"--isolate: no component named {', '.join(map(repr, unknown))} "
                                   f"(the system has {', '.join(plan.components)})"
                                   + ("; --isolate takes the names that follow it: put the system before it"
                                      if looks_like_a_system else ""))
        names |= set(asked)
    if call_timeout is not None and (isinstance(call_timeout, bool) or not call_timeout > 0):
        raise OrchestrateError(f"--call-timeout: {call_timeout!r} is not a number of seconds above 0")
    if call_timeout is not None and not names:  # a call in the master's process cannot be stopped
        raise OrchestrateError("--call-timeout limits the calls of isolated components, and none is: "
                               "add --isolate (all) or --isolate NAME,...")
    return Isolation(frozenset(names), DEFAULT_CALL_TIMEOUT if call_timeout is None else float(call_timeout))


def parsed_isolate(text):
    """``--isolate`` as given: "" (the option alone) is every component, else a list of names."""
    return True if text in ("", "all") else [name.strip() for name in text.split(",") if name.strip()]


def build_proxy():
    return compiled.build(HERE / "proxy.c", (*WARNINGS, "-fPIC", "-shared"), depends=(PROTOCOL, RELAY))


def build_worker():
    return compiled.build(HERE / "worker.c", WARNINGS, depends=(PROTOCOL, LISTEN, RELAY), suffix="", libraries=("-ldl",))


#: Where an FMU keeps its 64-bit Windows binary, by FMI version.
WINDOWS_FOLDERS = {"2.0": "win64", "3.0": "x86_64-windows"}
#: What runs a Windows worker here: Wine's 64-bit loader (Debian wine64) and the cross compiler
#: that builds the worker (Debian gcc-mingw-w64-x86-64).
WINE, CROSS_COMPILER = "wine64", "x86_64-w64-mingw32-gcc"
#: Where Debian's wine64 package puts the loader when the wine package (its /usr/bin wrapper) is absent.
DEBIAN_WINE64 = "/usr/lib/wine/wine64"


def wine_loader():
    """Wine's 64-bit loader: wine64 on PATH, else Debian's; None if neither is there."""
    return shutil.which(WINE) or (DEBIAN_WINE64 if os.access(DEBIAN_WINE64, os.X_OK) else None)


def windows_binary(member_names, identifier, fmi_version):
    """The archive member of an FMU's 64-bit Windows binary (its namelist ``member_names``), or None."""
    member = f"binaries/{WINDOWS_FOLDERS[fmi_version]}/{identifier}.dll"
    return member if member in member_names else None


def build_windows_worker():
    cross = shutil.which(CROSS_COMPILER)
    if cross is None:
        raise FileNotFoundError(f"no {CROSS_COMPILER} (Debian gcc-mingw-w64-x86-64) to build the Windows worker")
    return compiled.build(HERE / "worker.c", (*WARNINGS, "-static-libgcc"), depends=(PROTOCOL, RELAY), suffix=".exe",
                          libraries=("-lws2_32",), cc=cross)


def without_wine(missing, why_not):
    """The one line refusing an FMU whose only binary is Windows' (``missing``: what
    fmi.platforms.missing_binary says) where ``why_not`` (windows_unavailable) keeps Wine from
    running it."""
    return f"{missing}; Wine would run its Windows binary in an isolation worker, but {why_not}"


def windows_unavailable():
    """Why a Windows binary cannot run here in a worker under Wine (no wine64, no cross
    compiler, no isolation at all), in words that follow "but"; None when it can."""
    if os.name != "posix" or fmpy.platform_tuple != "x86_64-linux":
        return f"this machine is {fmpy.platform_tuple}, not x86_64 Linux"
    if wine_loader() is None:
        return f"{WINE} is not installed (Debian wine64)"
    why = unavailable_reason()
    if why:
        return why
    try:
        build_windows_worker()
    except compiled.subprocess.CalledProcessError as error:
        return f"the Windows worker did not compile: {' '.join((error.stderr or '').split())[:300]}"
    except (OSError, compiled.subprocess.SubprocessError) as error:
        return f"there is no Windows worker: {error}"
    return None


def unavailable_reason():
    """Why isolation cannot be had on this machine (no C compiler, a failed build), or None."""
    try:
        build_proxy()
        build_worker()
    except compiled.subprocess.CalledProcessError as error:
        return f"the isolation worker did not compile: {' '.join((error.stderr or '').split())[:300]}"
    except (OSError, compiled.subprocess.SubprocessError, OrchestrateError) as error:
        return f"no isolation worker: {error}"
    return None


def log_name(component):
    """The file name of a component's worker log (a component name may hold any character)."""
    return re.sub(r"[^A-Za-z0-9._-]", "_", component) + ".worker.log"


def proxy_directory(component, unzip_directory, folder):
    """A folder fmpy opens as ``component``'s FMU: the proxy as its binary, the FMU's own
    resources (linked); the FMU's binary is the one the worker loads."""
    why = unavailable_reason()
    if why:
        raise OrchestrateError(f"component '{component.name}' cannot be isolated: {why}")
    fmi3 = component.fmi_version == "3.0"
    platform = fmpy.platform_tuple if fmi3 else fmpy.platform
    identifier = component.model_identifier
    binaries = Path(folder) / "binaries" / platform
    binaries.mkdir(parents=True, exist_ok=True)
    (binaries / f"{identifier}{fmpy.sharedLibraryExtension}").symlink_to(build_proxy())
    resources = Path(unzip_directory) / "resources"
    if resources.is_dir():
        (Path(folder) / "resources").symlink_to(resources, target_is_directory=True)
    return str(folder)


def real_binary(component, unzip_directory):
    """The FMU's own binary the worker loads: this machine's, or the Windows one."""
    if getattr(component, "windows_only", False):
        return Path(unzip_directory) / windows_binary([f"binaries/{WINDOWS_FOLDERS[component.fmi_version]}/"
                                                       f"{component.model_identifier}.dll"],
                                                      component.model_identifier, component.fmi_version)
    fmi3 = component.fmi_version == "3.0"
    platform = fmpy.platform_tuple if fmi3 else fmpy.platform
    return Path(unzip_directory) / "binaries" / platform / f"{component.model_identifier}{fmpy.sharedLibraryExtension}"


def worker_command(component, unzip_directory, exports=None):
    """The worker's command line: the native worker handed the stream as file descriptor 3
    (the proxy adds ``--shared 4``, the shared region's memfd, unless the stream alone is
    asked for), or the Windows worker under Wine, which connects to the port the proxy puts in place of
    ADDRESS, loading the binary by its path on Wine's Z: drive (the root). ``exports`` (names
    of functions): instead, the worker that loads the binary, prints which of them it does not
    export, one a line, and ends (exit status UNLOADABLE if it cannot load it)."""
    binary = real_binary(component, unzip_directory)
    windows = getattr(component, "windows_only", False)
    path = "Z:" + str(binary.resolve()).replace("/", "\\") if windows else str(binary)
    if exports is not None:
        mode = ["--exports", path, *exports]
    else:
        mode = ["--connect", "ADDRESS", path] if windows else ["--fd", "3", path]
    if not windows:
        return [str(build_worker()), *mode]
    return [shutil.which("env") or "/usr/bin/env", "WINEDEBUG=-all", wine_loader(), str(build_windows_worker()), *mode]


def prepare(dll, component, unzip_directory, isolation, scratch):
    """Tell the proxy ``dll`` (as fmpy loaded it) which worker its next instantiate starts:
    the worker on the FMU's real binary, its output to the component's log (in the
    isolation's log folder, kept, else in ``scratch``, which the caller removes), with the
    call timeout. The log's path."""
    kept = isolation.log_folder is not None
    folder = Path(isolation.log_folder if kept else scratch)
    folder.mkdir(parents=True, exist_ok=True)
    log = folder / log_name(component.name)
    served = getattr(component, "remote", None)
    argv = [served.address] if served else worker_command(component, unzip_directory)
    array = (ctypes.c_char_p * (len(argv) + 1))(*[a.encode() for a in argv], None)
    independent = independent_variables(component) if isolation.batched else []
    kinds = (ctypes.c_uint32 * max(1, len(independent)))(*[kind for kind, _ in independent])
    references = (ctypes.c_uint32 * max(1, len(independent)))(*[reference for _, reference in independent])
    dll.orchestrate_proxy_prepare.argtypes = [ctypes.POINTER(ctypes.c_char_p), ctypes.c_char_p, ctypes.c_int,
                                              ctypes.c_double, ctypes.c_size_t, ctypes.c_void_p, ctypes.c_void_p,
                                              ctypes.c_int]
    dll.orchestrate_proxy_prepare.restype = None
    dll.orchestrate_proxy_prepare(array, str(log).encode(), int(kept), float(isolation.call_timeout or 0),
                                  len(independent), kinds, references, int(isolation.batched))
    if served:  # the server's log is its own: its messages on its terminal
        dll.orchestrate_proxy_connected.argtypes = [ctypes.c_int, ctypes.c_char_p]
        dll.orchestrate_proxy_connected.restype = None
        dll.orchestrate_proxy_connected(connected(component.name, served, component.served_description),
                                        served.address.encode())
    return log


def refused_set(dll, handle, component):
    """What the proxy ``dll`` says of instance ``handle`` (of ``component``) when one of its
    calls failed: a set it buffered (returning OK, as the FMU had not yet been asked) and sent
    with a later call, which the FMU refused, so that the later call returned the refusal.
    (status, the set's name, the names of its variables), or None where no set was refused."""
    function = dll.orchestrate_proxy_refused_set
    function.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_size_t, ctypes.POINTER(ctypes.c_uint32),
                         ctypes.c_void_p, ctypes.c_size_t, ctypes.POINTER(ctypes.c_size_t)]
    function.restype = ctypes.c_int
    call, kind, room, count = ctypes.create_string_buffer(40), ctypes.c_uint32(), 64, ctypes.c_size_t()
    references = (ctypes.c_uint32 * room)()
    status = function(handle, call, len(call), ctypes.byref(kind), references, room, ctypes.byref(count))
    if status == 0:
        return None
    kinds = FMI_KINDS["fmi3" if component.fmi_version == "3.0" else "fmi2"]
    wanted = set(references[:min(count.value, room)])
    # a Model Exchange set (the time, the continuous states) has a code no value kind has
    names = [variable.name for variable in component.model_description.modelVariables
             if variable.valueReference in wanted and variable.type in kinds
             and VALUE_KINDS[kinds[variable.type]].code == kind.value]
    return status, call.value.decode(), names


def independent_variables(component):
    """(value kind code, value reference) of the outputs whose ModelStructure says they depend
    on no input: a set of inputs leaves their values as the last doStep left them, so the
    proxy serves them from the doStep's reply. An output without declared dependencies
    depends on every input (FMI), as does any other variable here."""
    prefix = "fmi3" if component.fmi_version == "3.0" else "fmi2"
    found = []
    for unknown in component.model_description.outputs:
        variable, dependencies = unknown.variable, unknown.dependencies
        if dependencies is None or any(d.causality == "input" for d in dependencies):
            continue
        if variable.type in FMI_KINDS[prefix]:
            found.append((VALUE_KINDS[FMI_KINDS[prefix][variable.type]].code, variable.valueReference))
    return found
