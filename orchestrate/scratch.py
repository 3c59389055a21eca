"""Temporary folders that do not outlive the process that made them.

Every folder orchestrate extracts archives into or builds in (``scratch_folder``) is made in
the system's temporary folder as ``orchestrate-<kind>-<random>``, holding an open, locked
file ``.owner`` (``flock``) for as long as it lives. It is removed when its ``with`` ends,
by an exception or a signal turned into one too (the command line turns SIGTERM into an
exception, ``orchestrate.interrupts``), and at interpreter exit for any still alive (a
worker thread's, say). A process killed outright (SIGKILL, a crash, a dask worker the
nanny kills) cannot clean up after itself, but the kernel drops its locks as it dies: the
next ``scratch_folder`` of any orchestrate process removes every such folder whose lock
it can take (``remove_orphans``), and never one whose owner is alive.
"""

import atexit
import os
import shutil
import sys
import tempfile
import types
from contextlib import contextmanager
from pathlib import Path

try:
    import fcntl
except ImportError:  # not POSIX: folders are still removed on exit, orphans are not found
    fcntl = None

PREFIX = "orchestrate-"
OWNER_FILE = ".owner"
_live = {}  # folder -> (the open, locked owner file's descriptor, the owner's process id)


def make_scratch(kind):
    """A new temporary folder ``orchestrate-<kind>-...``, owned by this process until
    ``remove_scratch``; orphans of dead processes are removed first."""
    remove_orphans()
    folder = Path(tempfile.mkdtemp(prefix=f"{PREFIX}{kind}-"))
    # locked under another name, then renamed: another process's remove_orphans that opened
    # an .owner between its creation and its lock would take a free lock and remove the
    # folder of a live owner (two sweep workers starting their first runs together did).
    # Without fcntl there is neither a lock nor an orphan sweep, and Windows cannot rename
    # a file that is open.
    owner = folder / (OWNER_FILE if fcntl is None else f"{OWNER_FILE}.new")
    descriptor = os.open(owner, os.O_CREAT | os.O_RDWR | getattr(os, "O_CLOEXEC", 0), 0o600)
    if fcntl is not None:
        fcntl.flock(descriptor, fcntl.LOCK_EX)
        os.replace(owner, folder / OWNER_FILE)
    _live[folder] = (descriptor, os.getpid())
    return folder


def remove_scratch(folder):
    """Remove a folder of ``make_scratch`` and everything in it (idempotent)."""
    folder = Path(folder)
    descriptor, owner = _live.pop(folder, (None, os.getpid()))
    if owner != os.getpid():  # a forked child's copy of its parent's folder: not its to remove
        return
    shutil.rmtree(folder, ignore_errors=True)
    forget_imports_from(folder)
    if descriptor is not None:
        os.close(descriptor)


def forget_imports_from(folder):
    """Drop what Python imported from ``folder`` and the sys.path entries into it. A Python
    FMU's binary puts its resources on sys.path and imports its model and its copy of
    pythonfmu from there; once the folder is gone, a later import in this process must find
    the installed pythonfmu, and an FMU rebuilt with other code its own model, not the
    modules of a folder that no longer exists."""
    prefixes = tuple({os.path.join(str(folder), ""), os.path.join(os.path.realpath(folder), "")})
    inside = lambda path: bool(path) and os.path.join(str(path), "").startswith(prefixes)  # noqa: E731
    sys.path[:] = [entry for entry in sys.path if not inside(entry)]
    for entry in [entry for entry in sys.path_importer_cache if inside(entry)]:
        del sys.path_importer_cache[entry]
    forgotten = {name for name, module in list(sys.modules.items()) if inside(getattr(module, "__file__", None))}
    while forgotten:
        for name in forgotten:
            del sys.modules[name]
        forgotten = modules_holding(forgotten)


def modules_holding(names):
    """The names of the modules that hold an object of the (forgotten) modules ``names``: they
    were imported while those were, and bound what they found there (the installed
    ``orchestrate.python_fmu`` glue first imported by an FMU's run subclasses the FMU's copy of
    pythonfmu's Fmi2Slave), so they must be imported again as well."""
    names = set(names)

    def stale(value):
        if isinstance(value, types.ModuleType):
            return value.__name__ in names
        owner = getattr(value, "__module__", None) if isinstance(value, (type, types.FunctionType)) else None
        return owner in names

    return {name for name, module in list(sys.modules.items())
            if any(stale(value) for value in list((getattr(module, "__dict__", None) or {}).values()))}


@contextmanager
def scratch_folder(kind):
    """``make_scratch(kind)`` for the duration of a ``with``; removed however it ends."""
    folder = make_scratch(kind)
    try:
        yield folder
    finally:
        remove_scratch(folder)


def remove_orphans(parent=None):
    """Remove the scratch folders in ``parent`` (default: the temporary folder) whose owner
    process is gone, i.e. whose owner file's lock is free; the folders removed."""
    if fcntl is None:
        return []
    parent = Path(parent or tempfile.gettempdir())
    removed = []
    try:
        entries = list(os.scandir(parent))
    except OSError:
        return removed
    for entry in entries:
        if not entry.name.startswith(PREFIX) or Path(entry.path) in _live:
            continue
        try:
            descriptor = os.open(Path(entry.path) / OWNER_FILE, os.O_RDWR | getattr(os, "O_CLOEXEC", 0))
        except OSError:  # no owner file (not ours, or in its first microseconds): not ours to open
            continue
        try:
            fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:  # the owner is alive
            os.close(descriptor)
            continue
        shutil.rmtree(entry.path, ignore_errors=True)
        os.close(descriptor)
        removed.append(Path(entry.path))
    return removed


@atexit.register
def remove_live_folders():
    """Remove this process's scratch folders (at interpreter exit, and when an FMU calls exit())."""
    for folder in list(_live):
        remove_scratch(folder)
