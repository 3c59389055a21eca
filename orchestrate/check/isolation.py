"""Each check that runs the FMU's binary in a process of its own, so that a crash (a signal)
or a hang (the time limit) is a finding about that check, and the checker itself survives.

Where the system can fork, a warm worker (``WarmWorker``: ``python -m
orchestrate.check.worker --serve``, with fmpy and the checks imported once) forks a fresh
child for each check, which loads the FMU, runs the check and exits: every check still has
a process of its own, whose FMU no other check touched, without paying an interpreter
start-up and the imports each time. The worker itself never loads an FMU, so the FMUs of
one command share one per FMU checked at a time (``WorkerPool``). Elsewhere each check starts its own interpreter
(``run_in_subprocess``). Either way the parent extracts the FMU once and passes the folder,
and the process writes its verdict as JSON to a file (not stdout, which the FMU may write
to, and which goes to a log whose tail a failure quotes).
"""

import contextlib
import json
import os
import queue
import select
import signal
import subprocess
import sys
import time as clock
import traceback
from pathlib import Path

from ..fmi.termination import TerminateRequested
from ..scratch import scratch_folder
from . import proxied
from .declare import LEVELS, Finding, failed, skipped
from .driver import last_logged_error
from .proxied import signal_name
from .registry import BY_NAME
from .runs import TRACES_VARIABLE, shared_model_description

#: Seconds a warm worker may take to start (its imports) or to report a child it forked.
WORKER_START_LIMIT = 120.0
#: The warm workers alive in this process (several when FMUs are checked in parallel).
LIVE_WORKERS = set()


@contextlib.contextmanager
def isolated_runner(warm=None):
    """What runs the checks of one FMU, each in a process of its own: an object whose
    ``run(check_name, unzip_dir, time_limit, traces_dir, isolation)`` gives the verdict (``isolation``:
    the settings of ``proxied.how_checked``, the checks' FMI calls through the isolation proxy) and whose
    ``prepare(unzip_dir)`` may start reading the FMU meanwhile; a warm worker where the
    system can fork (``warm``: force one way or the other), else one interpreter per check."""
    if warm is None:
        warm = hasattr(os, "fork")
    if not warm:
        yield OneInterpreterPerCheck()
        return
    with WarmWorker() as worker:
        yield worker


class OneInterpreterPerCheck:
    """The runner of ``isolated_runner`` where there is no fork: nothing to prepare."""

    @staticmethod
    def run(check, unzip_dir, time_limit, traces_dir=None, isolation=None):
        return run_in_subprocess(check, unzip_dir, time_limit, traces_dir, isolation)

    @staticmethod
    def prepare(unzip_dir):
        pass


def worker_environment(traces_dir=None):
    """The environment of a worker: it imports this very orchestrate, installed or not;
    ``traces_dir`` the folder the checks of one FMU share."""
    environment = dict(os.environ)
    roots = [str(Path(__file__).resolve().parents[2])]
    environment["PYTHONPATH"] = os.pathsep.join(
        dict.fromkeys(roots + [p for p in environment.get("PYTHONPATH", "").split(os.pathsep) if p]))
    environment.pop(TRACES_VARIABLE, None)
    if traces_dir is not None:
        environment[TRACES_VARIABLE] = str(traces_dir)
    return environment


def run_in_subprocess(check, unzip_dir, time_limit, traces_dir=None, isolation=None):
    """Run check ``check`` (its name) on the extracted FMU in a fresh interpreter
    (``traces_dir``: a folder the checks of this FMU share, see ``reference_trace_file``;
    ``isolation``: the settings of ``proxied.how_checked``, or None).

    Returns {"status": "pass"|"fail"|"skip", "detail": str, "info": [str]}; a crash, a hang
    past ``time_limit`` seconds or a worker that dies without a result is a "fail".
    """
    with scratch_folder("check") as scratch:
        result_file = scratch / "result.json"
        log_file = scratch / "log.txt"
        with open(log_file, "wb") as log:
            # its own session, so that a hung worker and anything it started are killed together
            worker = subprocess.Popen(
                [sys.executable, "-m", "orchestrate.check.worker", check, str(unzip_dir),
                 str(result_file), json.dumps(isolation)], stdin=subprocess.DEVNULL, stdout=log, stderr=log,
                env=worker_environment(traces_dir), start_new_session=True)
            try:
                code = worker.wait(timeout=time_limit)
            except subprocess.TimeoutExpired:
                os.killpg(worker.pid, signal.SIGKILL)
                worker.wait()
                return hung(time_limit, log_file)
            except BaseException:  # interrupted: leave no worker behind
                os.killpg(worker.pid, signal.SIGKILL)
                worker.wait()
                raise
        return ended(code, result_file, log_file)


def hung(time_limit, log_file):
    return failed(f"did not finish within the time limit of {time_limit:g} s "
                  f"(a hang?); killed{log_tail(log_file)}")


def ended(code, result_file, log_file):
    """The verdict of a check's process that ended with exit code ``code`` (negative: the
    signal that killed it)."""
    if result_file.exists():
        return read_result(result_file, log_file)
    if code < 0:
        return failed(f"the process running the FMU crashed: killed by "
                      f"{signal_name(-code)}{log_tail(log_file)}")
    return failed(f"the process running the FMU exited with code {code} without a "
                  f"result{log_tail(log_file)}")


class WarmWorker:
    """A worker process that forks one child per check (``serve`` is its side). Requests
    and replies are lines on its stdin and stdout: the parent sends a check as JSON, the
    worker answers the child's pid, then its exit code once it has ended."""

    def __init__(self):
        self._pending = b""
        self._resources = contextlib.ExitStack()
        self.log_file = self._resources.enter_context(scratch_folder("check-worker")) / "worker.txt"
        try:
            with open(self.log_file, "wb") as log:
                self.process = subprocess.Popen(
                    [sys.executable, "-m", "orchestrate.check.worker", "--serve"], stdin=subprocess.PIPE,
                    stdout=subprocess.PIPE, stderr=log, env=worker_environment(), start_new_session=True)
        except BaseException:
            self._resources.close()
            raise
        self.child = None  # the pid of the child running a check, while one does
        self._resources.callback(self._stop)
        LIVE_WORKERS.add(self)

    def __enter__(self):
        return self

    def __exit__(self, *exception):
        self.close()

    def close(self):
        self._resources.close()

    def alive(self):
        return self.process.poll() is None

    def _stop(self):
        # it holds nothing to save (each child has ended, or been killed), and may still be
        # importing when the FMU turned out to need no behaviour check
        LIVE_WORKERS.discard(self)
        kill_group(self.process.pid)
        self.process.wait()
        with contextlib.suppress(OSError):  # a request it could not take is still buffered
            self.process.stdin.close()
        self.process.stdout.close()

    def prepare(self, unzip_dir):
        """Have the worker parse the model description of the FMU in ``unzip_dir`` now, while
        the caller runs the static checks, for the children it will fork for its checks."""
        with contextlib.suppress(OSError):  # a lost worker: its first check will say so
            self.process.stdin.write((json.dumps({"prepare": str(unzip_dir)}) + "\n").encode())
            self.process.stdin.flush()

    def run(self, check, unzip_dir, time_limit, traces_dir=None, isolation=None):
        """As ``run_in_subprocess``, in a child forked from this worker."""
        with scratch_folder("check") as scratch:
            result_file = scratch / "result.json"
            log_file = scratch / "log.txt"
            request = {"check": check, "unzip_dir": str(unzip_dir), "result_file": str(result_file),
                       "log_file": str(log_file), "traces_dir": None if traces_dir is None else str(traces_dir),
                       "isolation": isolation}
            try:
                self.process.stdin.write((json.dumps(request) + "\n").encode())
                self.process.stdin.flush()
            except OSError:
                return self.lost()
            child = self.child = self._reply(WORKER_START_LIMIT)
            if child is None:
                return self.lost()
            try:
                code = self._reply(time_limit)
                if code is None and self.process.poll() is None:  # the child hangs: kill it
                    kill_group(child)
                    self._reply(WORKER_START_LIMIT)
                    return hung(time_limit, log_file)
            except BaseException:  # interrupted: leave no child behind
                kill_group(child)
                raise
            finally:
                self.child = None
            if code is None:  # the worker ended: its child must not outlive it
                kill_group(child)
                return self.lost()
            return ended(code, result_file, log_file)

    def _reply(self, seconds):
        """The worker's next reply (an int), or None after ``seconds`` or at its end."""
        deadline = clock.monotonic() + seconds
        stream = self.process.stdout.fileno()
        while b"\n" not in self._pending:
            remaining = deadline - clock.monotonic()
            if remaining <= 0 or not select.select([stream], [], [], remaining)[0]:
                return None
            data = os.read(stream, 4096)
            if not data:
                return None
            self._pending += data
        line, self._pending = self._pending.split(b"\n", 1)
        return int(line)

    def lost(self):
        return failed(f"the checker's worker process ended unexpectedly{log_tail(self.log_file)}")


class WorkerPool:
    """Warm workers shared by the FMUs of one command, one per FMU checked at a time: a
    worker never loads an FMU itself (each check's child does), so one serves FMU after FMU
    and its start-up is paid once per pool, not per FMU."""

    def __init__(self, size):
        self._idle = queue.SimpleQueue()
        self._workers = []
        try:
            for _ in range(size):
                self._add()
        except BaseException:
            self.close()
            raise

    def _add(self):
        worker = WarmWorker()
        self._workers.append(worker)
        self._idle.put(worker)

    def __enter__(self):
        return self

    def __exit__(self, *exception):
        self.close()

    def close(self):
        for worker in self._workers:
            worker.close()

    @contextlib.contextmanager
    def runner(self):
        """An idle worker for the checks of one FMU (waits for one to be idle)."""
        worker = self._idle.get()
        try:
            yield worker
        finally:
            if worker.alive():
                self._idle.put(worker)
            else:  # lost, e.g. killed: the next FMU gets a new one
                self._add()


def stop_every_worker():
    """Kill every warm worker and the check it runs: what an interrupt leaves to do while
    other threads wait on them (each then returns at once, its worker lost)."""
    for worker in list(LIVE_WORKERS):
        if worker.child is not None:
            kill_group(worker.child)
        kill_group(worker.process.pid)


def kill_group(pid):
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(pid, signal.SIGKILL)


def serve():
    """The warm worker: for each request line on stdin, fork a child that runs the check,
    and answer its pid, then its exit code (negative: the signal that killed it); a request
    to prepare an FMU only parses its model description, and is not answered."""
    import fmpy.fmi2  # noqa: F401  (what every child needs, imported once here)
    import fmpy.fmi3  # noqa: F401
    replies = os.dup(1)
    redirect(1, os.devnull, os.O_WRONLY)  # nothing but replies goes to the parent
    parsed = (None, None)  # (the FMU folder of the last request, its model description or None)
    for line in sys.stdin:
        request = json.loads(line)
        folder = request.get("prepare", request.get("unzip_dir"))
        if parsed[0] != folder:
            parsed = (None, None)  # the previous FMU's is not kept beside the next one's
            parsed = (folder, parsed_model_description(folder))
        if "prepare" in request:
            continue
        child = os.fork()
        if child == 0:
            run_child(request, replies, parsed[1])
        os.write(replies, f"{child}\n".encode())
        _, status = os.waitpid(child, 0)
        os.write(replies, f"{os.waitstatus_to_exitcode(status)}\n".encode())


def parsed_model_description(unzip_dir):
    """The model description of the FMU in ``unzip_dir``, parsed once in the worker for all
    the children it forks for that FMU (they share it copy-on-write: parsing 10^5 variables
    takes a second, a second per check), or None where fmpy cannot read it (the children
    then fail on it themselves, each as its own finding). Reading the XML loads no binary."""
    from fmpy import read_model_description
    try:
        return read_model_description(unzip_dir)
    except Exception:
        return None


def run_child(request, replies, model_description=None):
    """In a forked child: a session of its own (so that a hang and what it started are
    killed together), stdout and stderr into the check's log, the check, and the end, with
    the exit code an interpreter of its own would have had."""
    code = 0
    try:
        os.setsid()
        os.close(replies)
        redirect(0, os.devnull, os.O_RDONLY)
        redirect(1, request["log_file"], os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
        os.dup2(1, 2)
        os.environ.pop(TRACES_VARIABLE, None)
        if request["traces_dir"] is not None:
            os.environ[TRACES_VARIABLE] = request["traces_dir"]
        worker(request["check"], request["unzip_dir"], request["result_file"], model_description,
               request["isolation"])
    except SystemExit as request_to_exit:
        code = request_to_exit.code if isinstance(request_to_exit.code, int) else 1
    except BaseException:
        traceback.print_exc()
        code = 1
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        # skip interpreter teardown: some FMUs (pythonfmu's) do not survive it gracefully
        os._exit(code)


def redirect(descriptor, path, flags):
    """Point file descriptor ``descriptor`` at ``path``."""
    opened = os.open(path, flags, 0o644)
    os.dup2(opened, descriptor)
    os.close(opened)


def read_result(result_file, log_file):
    """The worker's result, checked: an FMU that corrupts the interpreter it runs in (seen
    with pythonfmu FMUs instantiated again after their last instance was freed) can make the
    worker write nonsense."""
    try:
        result = json.loads(result_file.read_text(encoding="utf-8"))
    except ValueError:
        result = None
    if not isinstance(result, dict) or result.get("status") not in LEVELS:
        return failed(f"the process running the FMU wrote no valid result (the FMU may have "
                      f"corrupted it){log_tail(log_file)}")
    return result


def log_tail(log_file, lines=6):
    text = log_file.read_text(encoding="utf-8", errors="replace").strip().splitlines()
    if not text:
        return ""
    return "; last output:\n    " + "\n    ".join(line[:300] for line in text[-lines:])


def isolated_folder(result_file):
    """Where a check isolated keeps its proxy folder and its workers' logs: in its scratch."""
    return Path(result_file).parent / "isolated"


def worker(check, unzip_dir, result_file, model_description=None, isolation=None):
    """Run check ``check`` (its name) and write its verdict to ``result_file``
    (``model_description``: the FMU's, already parsed, else read here; ``isolation``: the
    settings of ``proxied.how_checked``, the FMI calls then made through the isolation proxy,
    its workers' logs beside ``result_file``)."""
    started = clock.perf_counter()
    try:
        md = model_description if model_description is not None else shared_model_description(unzip_dir)
        if isolation is not None:
            unzip_dir = proxied.proxy_folder(unzip_dir, md, isolation, isolated_folder(result_file))
        result = BY_NAME[check].run(unzip_dir, md)
    except Finding as finding:
        result = {"status": finding.level, "detail": str(finding), "info": finding.info}
    except TerminateRequested as request:  # a check that does not end its run there itself
        result = skipped(f"{request}, which is legal, before the check could judge anything")
    except Exception as error:  # an fmpy error, a failed load, a missing function...
        result = failed(f"{type(error).__name__}: {' '.join(str(error).split())[:500]}"
                        f"{last_logged_error()}")
    result["seconds"] = round(clock.perf_counter() - started, 3)
    Path(result_file).write_text(json.dumps(result), encoding="utf-8")
