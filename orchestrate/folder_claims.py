"""Output folders claimed by one process at a time: the claim is taken before the folder is
looked at, so the check that a folder may take a run's results and its use are one step
that a second run cannot slip between.

A claim of folder ``o`` is an ``flock``ed file ``.o.orchestrate-lock`` beside it (beside,
not inside: a folder not yet used must stay empty, and one of an earlier run must hold
only that run's files and its user's). The file says who holds it (the command, the process, the host, since when), for the
message a second run gets. It is removed when the claim ends; a process killed outright
leaves it behind, but the kernel drops the lock as the process dies, and the next claim
takes the file over. A claim released while another process opens the file is noticed by
its inode: the newcomer then tries again. Without fcntl (Windows) the file is created
exclusively instead, and one left by a killed process must be removed by hand (the
message names it).

Claims are re-entrant within a process (``orchestrate run`` claims the folder for the run
and its figures, ``orchestrate.api.execute`` for the run alone).
"""

import json
import os
import socket
import sys
import time
from contextlib import contextmanager
from datetime import datetime, timezone
from pathlib import Path

from .errors import OrchestrateError

try:
    import fcntl
except ImportError:  # not POSIX: exclusive creation, see the module docstring
    fcntl = None

LOCK_SUFFIX = ".orchestrate-lock"
#: How long a second claimant waits for the holder's description to be written (s): the
#: holder writes it right after taking the lock.
DESCRIPTION_WAIT = 1.0
_held = {}  # lock path -> [descriptor, count]


def lock_path(folder):
    """The claim file of ``folder``: ``.<name>.orchestrate-lock`` in its parent."""
    folder = Path(os.path.abspath(folder))
    return folder.parent / f".{folder.name or 'root'}{LOCK_SUFFIX}"


@contextmanager
def claimed_folder(folder, command=None):
    """Hold the claim of ``folder`` for the duration of a ``with`` (see ``claim_folder``)."""
    lock = claim_folder(folder, command)
    try:
        yield Path(folder)
    finally:
        release_claim(lock)


def claim_folder(folder, command=None):
    """Claim ``folder`` (made or not) for this process, or refuse naming the folder and the
    process that holds it; ``command`` says what this one is doing (default: its command
    line). Returns the lock path, for ``release_claim``."""
    lock = lock_path(folder)
    if lock in _held:
        _held[lock][1] += 1
        return lock
    try:
        lock.parent.mkdir(parents=True, exist_ok=True)
        descriptor = take_lock(lock, folder)
    except OSError as error:
        raise claim_failure(folder, lock, error) from None
    _held[lock] = [descriptor, 1]
    try:
        os.ftruncate(descriptor, 0)
        os.write(descriptor, json.dumps(holder_description(command)).encode("utf-8"))
    except OSError as error:  # a full disk, say: the claim is not kept half-described
        release_claim(lock)
        raise claim_failure(folder, lock, error) from None
    return lock


def claim_failure(folder, lock, error):
    return OrchestrateError(f"cannot write the results to {folder}: {error.strerror or error} (claiming it "
                            f"with {lock})")


def take_lock(lock, folder):
    """The descriptor of ``lock``, created or taken over, locked by this process."""
    flags = os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0)
    if fcntl is None:
        try:
            return os.open(lock, flags | os.O_EXCL, 0o644)
        except FileExistsError:
            raise refusal(folder, lock, read_description(lock), stale_hint=True) from None
    while True:
        descriptor = os.open(lock, flags, 0o644)
        try:
            fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            description = read_description(lock, descriptor)
            os.close(descriptor)
            raise refusal(folder, lock, description) from None
        try:
            still_there = os.stat(lock).st_ino == os.fstat(descriptor).st_ino
        except FileNotFoundError:
            still_there = False
        if still_there:
            return descriptor
        os.close(descriptor)  # its holder released it as we opened it: try the path again


def release_claim(lock):
    """End a claim of ``claim_folder`` (the outermost one of this process removes the file)."""
    held = _held.get(lock)
    if held is None:
        return
    held[1] -= 1
    if held[1] > 0:
        return
    del _held[lock]
    try:
        os.unlink(lock)  # while still locked: a newcomer who opened it sees its inode gone
    except OSError:
        pass
    os.close(held[0])


def holder_description(command):
    return {"command": command or " ".join(["orchestrate", *sys.argv[1:]]), "pid": os.getpid(),
            "host": socket.gethostname(),
            "since": datetime.now(timezone.utc).isoformat(timespec="seconds").replace("+00:00", "Z")}


def read_description(lock, descriptor=None):
    """The holder's description in ``lock`` ({} if it cannot be read), waiting a moment for a
    holder that has just taken the lock to write it."""
    deadline = time.monotonic() + DESCRIPTION_WAIT
    while True:
        try:
            if descriptor is not None:
                text = os.pread(descriptor, 65536, 0)
            else:
                text = Path(lock).read_bytes()
            described = json.loads(text.decode("utf-8"))
            if isinstance(described, dict):
                return described
        except (OSError, ValueError):
            pass
        if time.monotonic() > deadline:
            return {}
        time.sleep(0.02)


def refusal(folder, lock, described, stale_hint=False):
    holder = "another orchestrate process"
    if described.get("pid") is not None:
        holder = (f"'{described.get('command', 'orchestrate')}' (process {described['pid']} on "
                  f"{described.get('host', 'this host')}, since {described.get('since', 'a moment ago')})")
    hint = f"; if that process is gone, remove {lock}" if stale_hint else ""
    return OrchestrateError(f"{folder} is in use by {holder}: wait for it to end, or give another "
                            f"--output{hint}")
