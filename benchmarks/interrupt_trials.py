"""Interrupt ``orchestrate run`` many times (not a test): for the Python (pythonfmu) and the
native AUV FMUs, SIGINT and SIGTERM, each TRIALS times, a signal once rows stream; counts
how the runs ended (an unguarded master, on Ctrl-C with the Python FMUs, blames an FMU in 12
of 15 tries and crashes at exit in 4). A trial is clean when the exit code is 130 / 143, the
last line says "interrupted by SIG... at t = ...", nothing blames an FMU, the sidecar says
"interrupted" with the rows and the time of the last row, and the temporary folder is empty.

    python benchmarks/interrupt_trials.py [--write FILE] [TRIALS]

With --write, the lines printed are also written to FILE (docs/measurements/interrupts.txt).
"""

import collections
import os
import sys
import tempfile
import time
from pathlib import Path

REPOSITORY = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPOSITORY / "tests"))  # benchmarks use the tests' helpers, not the reverse

from printed import Printed  # noqa: E402
from signalled_runs import interrupt_trial  # noqa: E402

from orchestrate import paths  # noqa: E402


def main():
    printed = Printed("interrupt_trials.py")
    say, arguments = printed.say, printed.arguments
    trials = int(arguments[0]) if arguments else 15
    from auv_cosim.systems import build_auv_ssps
    from auv_cosim.native_build import build_native_ssps
    python_ssp = build_auv_ssps(["auv_sp"])["auv_sp"]
    native_ssp = Path(paths.ssp_dir()) / "auv_sp_native.ssp"
    if not native_ssp.is_file():
        build_native_ssps(fmi_versions=(2,))
    say(f"interrupt trials: {trials} per row; {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, "
          f"load average {os.getloadavg()[0]:.1f}, {os.cpu_count()} cores")
    say(f"{'FMUs':<8} {'signal':<8} {'clean':>6} {'blamed an FMU':>14} {'crashed':>8} {'other':>6}")
    for label, ssp, stop_time in (("Python", python_ssp, 600), ("native", native_ssp, 100000)):
        for signal_name in ("SIGINT", "SIGTERM"):
            counts = collections.Counter()
            for _ in range(trials):
                with tempfile.TemporaryDirectory() as folder:
                    trial = interrupt_trial(ssp, signal_name, folder, stop_time)
                problems = trial.problems()
                if not problems:
                    counts["clean"] += 1
                elif trial.returncode < 0:
                    counts["crashed"] += 1
                elif "FMU '" in trial.stderr:
                    counts["blamed"] += 1
                else:
                    counts["other"] += 1
                    say(f"  {label} {signal_name}: {problems}")
            say(f"{label:<8} {signal_name:<8} {counts['clean']:>6} {counts['blamed']:>14} "
                f"{counts['crashed']:>8} {counts['other']:>6}")
    printed.save()


if __name__ == "__main__":
    main()
