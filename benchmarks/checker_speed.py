"""The time ``orchestrate check`` takes per FMU: each check in a child forked from one warm
worker per FMU (the default where the system can fork) against one fresh interpreter per
check, with the verdicts of both compared, beside fmpy's validate_fmu (the XML alone); then
the whole set in one command, one FMU at a time and ``--jobs`` at a time.

    python benchmarks/checker_speed.py [FMU or folder ...] [--jobs N] [--repeat R]

Default FMUs: the Reference FMUs (orchestrate.paths.reference_fmus_dir) and build/fmu/*.fmu
of this checkout. Prints the date, the machine and its load, since the figures are wall
times of processes on a shared machine.
"""

import argparse
import datetime
import os
import platform
import sys
import time
from pathlib import Path

REPOSITORY = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPOSITORY))

from orchestrate import paths  # noqa: E402
from orchestrate.check import check_fmu, run_check  # noqa: E402


def default_fmus():
    return sorted(paths.reference_fmus_dir().rglob("*.fmu")) + sorted((REPOSITORY / "build" / "fmu").glob("*.fmu"))


def fmus_of(arguments):
    found = []
    for argument in arguments:
        argument = Path(argument)
        found += sorted(argument.rglob("*.fmu")) if argument.is_dir() else [argument]
    return found


def verdicts(report):
    return [(check["name"], check["status"]) for check in report["checks"]]


def best_of(repeat, function):
    """(the least wall time of ``repeat`` calls, the last call's value)."""
    best = float("inf")
    for _ in range(repeat):
        started = time.perf_counter()
        value = function()
        best = min(best, time.perf_counter() - started)
    return best, value


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("fmus", nargs="*", help="FMUs, or folders searched for *.fmu")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="FMUs at a time in the set run")
    parser.add_argument("--repeat", type=int, default=1, help="runs of each measurement; the least is shown")
    arguments = parser.parse_args()
    fmus = fmus_of(arguments.fmus) if arguments.fmus else default_fmus()
    if not fmus:
        raise SystemExit("no FMUs: give some, or build them (orchestrate build) and get the Reference FMUs")
    from fmpy.validation import validate_fmu

    print(f"{datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC, {platform.node()} "
          f"({platform.machine()}, {os.cpu_count()} cores), load average {os.getloadavg()[0]:.1f} at the start")
    width = max(len(fmu.parent.name + "/" + fmu.name) for fmu in fmus)
    print(f"{'FMU':<{width}}  warm s  cold s  speed-up  fmpy validate s  same verdicts")
    warm_total = cold_total = 0.0
    for fmu in fmus:
        warm, warm_report = best_of(arguments.repeat, lambda: check_fmu(fmu, warm=True))
        cold, cold_report = best_of(arguments.repeat, lambda: check_fmu(fmu, warm=False))
        validate, _ = best_of(arguments.repeat, lambda: validate_fmu(str(fmu)))
        warm_total, cold_total = warm_total + warm, cold_total + cold
        same = "yes" if verdicts(warm_report) == verdicts(cold_report) else "NO"
        print(f"{fmu.parent.name + '/' + fmu.name:<{width}}  {warm:6.2f}  {cold:6.2f}  {cold / warm:7.1f}x  "
              f"{validate:15.3f}  {same}")
    print(f"{'total':<{width}}  {warm_total:6.2f}  {cold_total:6.2f}  {cold_total / warm_total:7.1f}x")
    with open(os.devnull, "w") as quiet:
        one, _ = best_of(arguments.repeat, lambda: run_check(fmus, out=quiet, jobs=1))
        parallel, _ = best_of(arguments.repeat, lambda: run_check(fmus, out=quiet, jobs=arguments.jobs))
    print(f"all {len(fmus)} FMUs in one command (warm): {one:.1f} s one at a time, "
          f"{parallel:.1f} s {arguments.jobs} at a time; load average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
