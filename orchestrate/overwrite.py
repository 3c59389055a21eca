"""The one rule for every file a command writes (pack, run, sweep, plot, build).

A command never replaces one of its own inputs: the target is compared with each input by
resolved path and by file identity (the same device and inode: a hard link, a symbolic
link, ``sub/../x`` all name the input). It never replaces anything that is not a regular
file (a device node, a socket, a FIFO, a folder): renaming over ``/dev/full`` would swap
the device node for a file, writing into a FIFO would block. And it replaces an existing
regular file only when the command's rule allows it (``may_replace``), the rule each
command documents in docs/guarantees.md. Each refusal is one line naming the path.

A file is written beside its target and renamed into place (``replacing``), so a reader
never sees it half-written and a failure leaves the target as it was; the rule is checked
before the work and again just before the rename.
"""

import os
import stat
import tempfile
from contextlib import contextmanager
from pathlib import Path

from .errors import OrchestrateError

KINDS = ((stat.S_ISDIR, "a folder"), (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
         (stat.S_ISFIFO, "a FIFO"), (stat.S_ISSOCK, "a socket"))


def same_file(path, other):
    """Whether ``path`` and ``other`` name one file: the same resolved path, or the same
    device and inode."""
    path, other = Path(path), Path(other)
    if path.resolve() == other.resolve():
        return True
    try:
        return os.path.samefile(path, other)
    except OSError:  # one of them does not exist
        return False


def kind_of(status):
    """'a folder', 'a FIFO', ... for what is not a regular file; None for a regular file."""
    return next((name for test, name in KINDS if test(status.st_mode)),
                None if stat.S_ISREG(status.st_mode) else "not a regular file")


def check_target(target, inputs=(), may_replace=True, rule=""):
    """Refuse (OrchestrateError) to write ``target`` if it is one of ``inputs``, if it
    exists and is not a regular file, or if it exists and ``may_replace`` is false
    (``rule`` then says what to do instead). A symbolic link is judged by what it points
    to: a link to a device is refused as the device."""
    target = Path(target)
    for source in inputs:
        if source is not None and same_file(target, source):
            raise OrchestrateError(f"{target} is an input of this command ({source}): it is never "
                                   "written over; give another output")
    try:
        status = os.stat(target)
    except FileNotFoundError:
        return
    except OSError as error:
        raise OrchestrateError(f"{target}: cannot be written ({error.strerror})") from None
    kind = kind_of(status)
    if kind is not None:
        raise OrchestrateError(f"{target} exists and is {kind}: only a regular file is ever replaced; "
                               "give another output")
    if not may_replace:
        raise OrchestrateError(f"{target} exists{': ' + rule if rule else ''}")


def check_folder_free_of_inputs(folder, inputs):
    """Refuse to replace ``folder`` whole when it holds (at any depth) one of ``inputs``."""
    folder = Path(folder).resolve()
    for source in inputs:
        if source is None:
            continue
        resolved = Path(source).resolve()
        if resolved == folder or folder in resolved.parents:
            raise OrchestrateError(f"{folder} holds {source}, an input of this command: it is never "
                                   "removed; give another output")


@contextmanager
def replacing(target, inputs=(), may_replace=True, rule=""):
    """A path beside ``target`` to write, renamed to ``target`` when the ``with`` ends
    without an error (removed otherwise), after ``check_target`` before and after the work.
    The file gets the mode the umask gives, as a file opened anew would."""
    target = Path(target)
    check_target(target, inputs, may_replace, rule)
    target.parent.mkdir(parents=True, exist_ok=True)
    handle, scratch = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name[:40]}.", suffix=".tmp")
    os.close(handle)
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(scratch, 0o666 & ~umask)  # mkstemp's is private (0600)
        yield Path(scratch)
        check_target(target, inputs, may_replace, rule)
        os.replace(scratch, target)
    finally:
        if os.path.lexists(scratch):
            os.remove(scratch)


def write_bytes(target, data, inputs=(), may_replace=True, rule=""):
    """``data`` as the file ``target``, by ``replacing``; returns ``target`` as a Path."""
    with replacing(target, inputs, may_replace, rule) as scratch:
        scratch.write_bytes(data)
    return Path(target)


def write_text(target, text, inputs=(), may_replace=True, rule=""):
    return write_bytes(target, text.encode("utf-8"), inputs, may_replace, rule)
