"""Keep a process that has loaded pythonfmu 0.7 FMUs from corrupting its heap when it exits.

Every FMU that pythonfmu 0.7.0 builds carries the same binary. It holds the interpreter state
in a global ``std::shared_ptr`` and also exports ``finalizePythonInterpreter``, a library
destructor that resets that pointer. At ``exit()`` the C++ static destructor of the pointer runs
first (it was registered with ``__cxa_atexit`` after the loader's own handler) and frees the
control block without clearing the pointer; then the loader runs ``finalizePythonInterpreter``,
which decrements a count inside the freed block. Whether that is harmless depends on what the
allocator has done with the block: now and then glibc aborts with "corrupted double-linked
list" and the process dies with SIGABRT after it has done all its work. ``dlclose`` does not
help, since the binary's unique C++ symbols make it impossible to unload.

The cure is to clear the pointer while it is still valid, i.e. to call
``finalizePythonInterpreter`` of every loaded pythonfmu binary from a Python ``atexit``
handler: in a Python host those run during interpreter finalization, before any C++ static
destructor. The binary's own destructor and static destructor then find an empty pointer and do
nothing. Live FMU instances keep their own reference to the state, so a host that exits without
freeing its instances is unaffected.

Only Linux binaries inside an FMU's ``binaries/`` folder are considered, and only a symbol that
lies inside that very binary's mapping is called.

Nothing at exit may call the dynamic loader. A host that unloads an FMU's binary with
``dlclose`` holds the loader's lock while the binary's destructor runs; pythonfmu's
destructor ends the interpreter from a thread of its own and waits for it, so the
``atexit`` handlers run in that thread, and a ``dlopen`` or ``dlsym`` there waits forever
for the lock (INTO-CPS Maestro with two pythonfmu FMUs hung so). So ``install`` resolves the
finalizers while it may (it runs when an FMU is instantiated, and again for each FMU), and
the handler only reads ``/proc/self/maps`` and calls the finalizers of the binaries still
mapped where they were. And it does nothing in an interpreter that no Python program runs
(``sys.orig_argv`` is empty: pythonfmu started it inside a host that is not Python): there
pythonfmu's own destructors end the interpreter, so the handler runs too late to help.
"""

import atexit
import ctypes
import os
import sys

FINALIZER = "finalizePythonInterpreter"
_installed = False


def loaded_fmu_binaries(maps_text, only=None):
    """{path: (lowest, highest address)} of the shared objects mapped from an FMU's
    ``binaries/`` folder, read from the text of ``/proc/self/maps``; ``only``: the path of
    one binary, the others not looked at."""
    ranges = {}
    for line in maps_text.splitlines():
        if only is not None and only not in line:
            continue
        fields = line.split(maxsplit=5)
        if len(fields) < 6:
            continue
        path = fields[5].removesuffix(" (deleted)")
        if "/binaries/" not in path or not path.endswith(".so"):
            continue
        start, end = (int(address, 16) for address in fields[0].split("-"))
        low, high = ranges.get(path, (start, end))
        ranges[path] = (min(low, start), max(high, end))
    return ranges


def _maps_text():
    with open("/proc/self/maps", "rb") as maps:  # bytes: no codec to look up at exit
        return maps.read().decode("utf-8", "replace")


#: {binary path: (lowest, highest address, its finalizePythonInterpreter)}, resolved at install
_finalizers = {}
#: {binary path: (lowest, highest address)} of every binary looked at, pythonfmu's or not:
#: each is asked once, so a run of hundreds of FMUs does not open every earlier one per FMU
_examined = {}


def remember_pythonfmu_binaries(only=None):
    """Resolve ``finalizePythonInterpreter`` of every pythonfmu binary loaded now and not seen
    before (it calls the loader: never at exit), of the binary ``only`` (a path) if given;
    returns the paths of those resolved."""
    try:
        binaries = loaded_fmu_binaries(_maps_text(), only)
    except OSError:
        return []
    found = []
    for path, (low, high) in binaries.items():
        if path in _finalizers or _examined.get(path) == (low, high):
            continue
        _examined[path] = (low, high)
        try:
            # RTLD_NOLOAD: a handle to the copy already mapped (matched by its name, so a
            # binary whose extraction folder was deleted is still found), never a new load
            library = ctypes.CDLL(path, mode=os.RTLD_NOLOAD | os.RTLD_LAZY)
            finalizer = getattr(library, FINALIZER)
        except (OSError, AttributeError):
            continue
        # dlsym also searches the binary's dependencies; call only the binary's own function
        if not low <= ctypes.cast(finalizer, ctypes.c_void_p).value < high:
            continue
        finalizer.restype = None
        finalizer.argtypes = []
        _finalizers[path] = (low, high, finalizer)
        found.append(path)
    return found


def release_pythonfmu_states():
    """Call ``finalizePythonInterpreter`` of every pythonfmu binary resolved by ``install``
    that is still mapped where it was; returns the paths of the binaries it was called for.
    Calls no function of the dynamic loader."""
    try:
        mapped = loaded_fmu_binaries(_maps_text())
    except OSError:
        return []
    released = []
    for path, (low, high, finalizer) in _finalizers.items():
        if mapped.get(path) != (low, high):
            continue  # unloaded since (or mapped elsewhere): the function is not there any more
        finalizer()
        released.append(path)
    return released


def is_pythonfmu_binary(library):
    """Whether a loaded FMU binary (a ctypes library) is pythonfmu's: it exports the finalizer."""
    try:
        return hasattr(library, FINALIZER)
    except OSError:
        return False


def started_by_python():
    """Whether a Python program runs this interpreter (not a host that embeds it)."""
    return bool(getattr(sys, "orig_argv", sys.argv))


def install(binary=None):
    """Resolve the finalizers of the pythonfmu binaries loaded now, and register
    ``release_pythonfmu_states`` to run at interpreter exit (once per process). Call it again
    after loading more FMUs, with ``binary`` the path of the one just loaded where it is
    known: the others are then not read again (in a process with hundreds of FMUs loaded,
    reading them all per FMU would make loading quadratic). It does nothing outside Linux and in
    an interpreter that a host which is not Python has embedded (see the module's doc)."""
    global _installed
    if not sys.platform.startswith("linux") or not started_by_python():
        return
    if binary is None:
        remember_pythonfmu_binaries()
    elif os.path.realpath(binary) not in _examined:  # loaded again (one FMU, many instances)
        remember_pythonfmu_binaries(os.path.realpath(binary))
    if not _installed:
        atexit.register(release_pythonfmu_states)
        _installed = True
