"""The time ``orchestrate check`` takes per FMU: each check in a child forked from one warm
worker per FMU (the default where the system can fork) against one fresh interpreter per
check, with the verdicts of both compared, beside fmpy's validate_fmu (the XML alone); then
the whole set in one command, one FMU at a time and ``--jobs`` at a time.

    python benchmarks/checker_speed.py [FMU or folder ...] [--jobs N] [--repeat R] [--write FILE]

Default FMUs: the Reference FMUs (orchestrate.paths.reference_fmus_dir) and build/fmu/*.fmu
of this checkout. Then ``orchestrate check`` as a user runs it, a process of its own: of one
Reference FMU and of all of them in one command, against the targets. Prints the date, the
machine and its load, since the figures are wall times of processes on a shared machine;
with --write, the report becomes the checker section of that page.
"""

import argparse
import datetime
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

REPOSITORY = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPOSITORY))

from orchestrate import paths  # noqa: E402
from orchestrate.check import check_fmu, run_check  # noqa: E402
from printed import machine, write_section  # noqa: E402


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


def command_seconds(*arguments):
    """The wall time of ``orchestrate check ARGUMENTS`` as a user runs it: a process of its own."""
    started = time.perf_counter()
    subprocess.run([sys.executable, "-m", "orchestrate", "check", *map(str, arguments)], capture_output=True,
                   check=False)
    return time.perf_counter() - started


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("fmus", nargs="*", help="FMUs, or folders searched for *.fmu")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="FMUs at a time in the set run")
    parser.add_argument("--repeat", type=int, default=1, help="runs of each measurement; the least is shown")
    parser.add_argument("--write", metavar="FILE", help="also write the report as the checker section of FILE "
                        "(docs/performance.md)")
    arguments = parser.parse_args()
    fmus = fmus_of(arguments.fmus) if arguments.fmus else default_fmus()
    if not fmus:
        raise SystemExit("no FMUs: give some, or build them (orchestrate build) and get the Reference FMUs")
    from fmpy.validation import validate_fmu

    started, load = f"{datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC", os.getloadavg()[0]
    print(f"{started}, {platform.node()} ({platform.machine()}, {os.cpu_count()} cores), load average "
          f"{load:.1f} at the start")
    rows = []
    warm_total = cold_total = 0.0
    for fmu in fmus:
        warm, warm_report = best_of(arguments.repeat, lambda: check_fmu(fmu, warm=True))
        cold, cold_report = best_of(arguments.repeat, lambda: check_fmu(fmu, warm=False))
        validate, _ = best_of(arguments.repeat, lambda: validate_fmu(str(fmu)))
        warm_total, cold_total = warm_total + warm, cold_total + cold
        same = "yes" if verdicts(warm_report) == verdicts(cold_report) else "NO"
        counts = "/".join(str(sum(c["status"] == level for c in warm_report["checks"]))
                          for level in ("pass", "fail", "warn", "skip"))
        rows.append(f"| {fmu.parent.name}/{fmu.name} | {counts} | {warm:.2f} | {cold:.2f} | {cold / warm:.1f} | "
                    f"{validate:.3f} | {same} |")
        print(rows[-1], flush=True)
    rows.append(f"| total | | {warm_total:.2f} | {cold_total:.2f} | {cold_total / warm_total:.1f} | | |")
    with open(os.devnull, "w") as quiet:
        one, _ = best_of(arguments.repeat, lambda: run_check(fmus, out=quiet, jobs=1))
        parallel, _ = best_of(arguments.repeat, lambda: run_check(fmus, out=quiet, jobs=arguments.jobs))
    references = sorted(paths.reference_fmus_dir().rglob("*.fmu"))
    commands = []
    if references:
        single = next((fmu for fmu in references if fmu.name == "BouncingBall.fmu"), references[0])
        alone, _ = best_of(arguments.repeat, lambda: command_seconds(single))
        every, _ = best_of(arguments.repeat, lambda: command_seconds(*references))
        commands = [
            f"- `orchestrate check` of one Reference FMU ({single.parent.name}/{single.name}), the whole "
            f"command: {alone:.2f} s (target <= 1 s: {'met' if alone <= 1 else 'NOT met'})",
            f"- `orchestrate check` of all {len(references)} Reference FMUs in one command: {every:.2f} s "
            f"(target <= 10 s: {'met' if every <= 10 else 'NOT met'})"]
    report = "\n".join([
        "## The checker: seconds per FMU",
        "",
        "Written by `python benchmarks/checker_speed.py --write docs/performance.md`; do not edit by hand.",
        "",
        f"Measured {started} on {machine()}; load average {load:.1f} at the start, "
        f"{os.getloadavg()[0]:.1f} at the end (1 min; the machine is shared). Each FMU checked in this "
        "process (`orchestrate.check.check_fmu`, the least of "
        f"{arguments.repeat}): warm, each check in a child forked from a warm worker that has parsed the "
        "model description once; cold, each check in an interpreter of its own; beside fmpy's "
        "`validate_fmu` (the model description alone, no behaviour). Verdicts: pass/FAIL/WARN/skip of the "
        "warm run; same: whether the cold run gave the same verdicts.",
        "",
        "| FMU | verdicts | warm s | cold s | cold / warm | fmpy validate s | same |",
        "|---|---|---:|---:|---:|---:|---|",
        *rows,
        "",
        f"All {len(fmus)} FMUs in one `run_check` (warm): {one:.2f} s one at a time, {parallel:.2f} s "
        f"{arguments.jobs} at a time.",
        "",
        *commands,
    ])
    print(report)
    if arguments.write:
        write_section(arguments.write, "checker_speed.py", report)


if __name__ == "__main__":
    main()
