"""Each behaviour check in a process of its own: ``run_in_subprocess`` on the parent's side,
``worker`` in the process (``python -m orchestrate.check.worker``).

A crash (a signal) or a hang (the time limit) is then a finding about that check, and the
checker itself survives. The parent extracts the FMU once and passes the folder; the worker
loads it with fmpy, runs the check and writes its verdict as JSON to a file (not stdout,
which the FMU may write to).
"""

import json
import os
import signal
import subprocess
import sys
import time as clock
from pathlib import Path

import pythonfmu_exit_guard

from ..fmi.termination import TerminateRequested
from ..scratch import scratch_folder
from .declare import LEVELS, Finding, failed, skipped
from .driver import last_logged_error
from .registry import BY_NAME
from .runs import TRACES_VARIABLE


def run_in_subprocess(check, unzip_dir, time_limit, traces_dir=None):
    """Run check ``check`` (its name) on the extracted FMU in a fresh process (``traces_dir``:
    a folder the checks of this FMU share, see ``reference_trace_file``).

    Returns {"status": "pass"|"fail"|"skip", "detail": str, "info": [str]}; a crash, a hang
    past ``time_limit`` seconds or a worker that dies without a result is a "fail".
    """
    with scratch_folder("check") as scratch:
        result_file = scratch / "result.json"
        log_file = scratch / "log.txt"
        environment = dict(os.environ)
        # the worker imports this very orchestrate (and exit guard), installed or not
        roots = [str(Path(__file__).resolve().parents[2]), str(Path(pythonfmu_exit_guard.__file__).parent)]
        environment["PYTHONPATH"] = os.pathsep.join(
            dict.fromkeys(roots + [p for p in environment.get("PYTHONPATH", "").split(os.pathsep) if p]))
        environment.pop(TRACES_VARIABLE, None)
        if traces_dir is not None:
            environment[TRACES_VARIABLE] = str(traces_dir)
        with open(log_file, "wb") as log:
            # its own session, so that a hung worker and anything it started are killed together
            worker = subprocess.Popen(
                [sys.executable, "-m", "orchestrate.check.worker", check, str(unzip_dir),
                 str(result_file)], stdin=subprocess.DEVNULL, stdout=log, stderr=log,
                env=environment, start_new_session=True)
            try:
                code = worker.wait(timeout=time_limit)
            except subprocess.TimeoutExpired:
                os.killpg(worker.pid, signal.SIGKILL)
                worker.wait()
                return failed(f"did not finish within the time limit of {time_limit:g} s "
                              f"(a hang?); killed{log_tail(log_file)}")
            except BaseException:  # interrupted: leave no worker behind
                os.killpg(worker.pid, signal.SIGKILL)
                worker.wait()
                raise
        if result_file.exists():
            return read_result(result_file, log_file)
        if code < 0:
            return failed(f"the process running the FMU crashed: killed by "
                          f"{signal_name(-code)}{log_tail(log_file)}")
        return failed(f"the process running the FMU exited with code {code} without a "
                      f"result{log_tail(log_file)}")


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


def signal_name(number):
    try:
        return signal.Signals(number).name
    except ValueError:
        return f"signal {number}"


def log_tail(log_file, lines=6):
    text = log_file.read_text(encoding="utf-8", errors="replace").strip().splitlines()
    if not text:
        return ""
    return "; last output:\n    " + "\n    ".join(line[:300] for line in text[-lines:])


def worker(check, unzip_dir, result_file):
    """Run check ``check`` (its name) and write its verdict to ``result_file``."""
    from fmpy import read_model_description
    started = clock.perf_counter()
    try:
        md = read_model_description(unzip_dir)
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
