"""Fuzzing counts of the FMU state deserializers (docs/fmus.md): mutated valid states
(bit flips, truncation and extension, hostile and plausible field values, broken record heads
and headers, broken JSON structure and identity) handed to every native FMU (FMI 2.0 and 3.0,
under AddressSanitizer and UndefinedBehaviorSanitizer, and a share under valgrind) and every
Python FMU, each run in chunks of processes of their own.

    python benchmarks/fuzz_fmu_state.py [--native 200000] [--python 30000] [--valgrind 2000]
                                        [--chunks 10] [--seed 1] [--fmu-dir DIR]

Prints, per FMU and checker, the states tried, refused, accepted (each accepted one stepped,
read and serialized again) and the crashes (chunks whose process did not run to its end: a
signal, a sanitizer's or valgrind's report, a doStep that did not return, an fmi2Fatal), then
the totals per mutation kind; with the date, the machine and its load. Exit status 1 if
anything crashed. The machinery is tests/state_fuzz, which the tests run with fewer states.
"""

import argparse
import datetime
import os
import platform
import sys
import tempfile
from pathlib import Path

from auv_cosim.build import build_python_fmus
from auv_cosim.native_build import build_native_fmus

REPOSITORY = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPOSITORY / "tests" / "state_fuzz"))
from state_fuzz import (build_native_fuzzer, run_native_fuzzer, run_python_fuzzer,  # noqa: E402
                        sanitizers_available)

COUNTS = ("tried", "refused", "accepted", "stepped")


def chunked(run_chunk, total, chunks, seed):
    """Run ``total`` states in ``chunks`` processes; (summed counts by kind, crashes, seconds)."""
    by_kind, crashes, seconds = {}, 0, 0.0
    for chunk in range(chunks):
        count = total // chunks + (1 if chunk < total % chunks else 0)
        run = run_chunk(count, seed * 1000 + chunk)
        seconds += run.seconds
        if run.crashed:
            crashes += 1
            print(f"    crash in chunk {chunk} (seed {seed * 1000 + chunk}): {run.stderr.strip()[-600:]}")
            continue
        for kind, numbers in run.counts.items():
            summed = by_kind.setdefault(kind, dict.fromkeys(COUNTS, 0))
            for key in COUNTS:
                summed[key] += numbers[key]
    return by_kind, crashes, seconds


def row(name, checker, by_kind, crashes, seconds):
    total = by_kind.get("total", dict.fromkeys(COUNTS, 0))
    print(f"{name:<30} {checker:<12} {total['tried']:>9} {total['refused']:>9} {total['stepped']:>17} "
          f"{crashes:>8} {seconds:>8.1f}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--native", type=int, default=200_000, help="states per native FMU (sanitizers)")
    parser.add_argument("--python", type=int, default=30_000, help="states per Python FMU")
    parser.add_argument("--valgrind", type=int, default=2_000, help="states per native FMU under valgrind")
    parser.add_argument("--chunks", type=int, default=10, help="processes per FMU and checker")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--fmu-dir", type=Path, default=None, help="built FMUs (default: build them)")
    options = parser.parse_args()
    started = datetime.datetime.now(datetime.timezone.utc)
    print(f"fuzz_fmu_state: {started:%Y-%m-%d %H:%M UTC}, {platform.node()}, {platform.platform()}, "
          f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at the start")
    kinds, crashed = {}, 0
    with tempfile.TemporaryDirectory(prefix="fuzz_fmu_state_") as scratch:
        scratch = Path(scratch)
        if options.fmu_dir:
            fmus = {path.stem: path for path in options.fmu_dir.glob("*.fmu")}
        else:
            fmus = {**build_native_fmus(scratch / "fmu"),
                    **{name: Path(path) for name, path in build_python_fmus(dest_dir=scratch / "fmu").items()}}
        native = {name: path for name, path in sorted(fmus.items()) if name.endswith(("_native", "_fmi3"))}
        python = {name: path for name, path in sorted(fmus.items()) if name not in native}
        if not sanitizers_available(scratch):
            sys.exit("AddressSanitizer's runtime is needed (libasan8; `make setup-test` installs it)")
        print(f"{'FMU':<30} {'checker':<12} {'tried':>9} {'refused':>9} {'accepted+stepped':>17} "
              f"{'crashes':>8} {'seconds':>8}")
        runs = []
        for name, path in native.items():
            program = build_native_fuzzer(path, scratch)
            runs.append((name, "ASan+UBSan", lambda n, s, p=program: run_native_fuzzer(p, n, s), options.native))
        for name, path in python.items():
            runs.append((f"{name} (Python)", "process", lambda n, s, p=path: run_python_fuzzer(p, n, s),
                         options.python))
        for name, path in native.items():
            program = build_native_fuzzer(path, scratch, sanitize=False)
            runs.append((name, "valgrind", lambda n, s, p=program: run_native_fuzzer(p, n, s, valgrind=True,
                                                                                     watchdog=60),
                         options.valgrind))
        for name, checker, run_chunk, total in runs:
            if total <= 0:
                continue
            by_kind, crashes, seconds = chunked(run_chunk, total, options.chunks, options.seed)
            row(name, checker, by_kind, crashes, seconds)
            crashed += crashes
            for kind, numbers in by_kind.items():
                if kind != "total":
                    summed = kinds.setdefault(kind, dict.fromkeys(COUNTS, 0))
                    for key in COUNTS:
                        summed[key] += numbers[key]
    print("\nper mutation kind, all FMUs and checkers:")
    for kind, numbers in kinds.items():
        print(f"  {kind:<22} tried {numbers['tried']:>9}, refused {numbers['refused']:>9}, "
              f"accepted and stepped {numbers['stepped']:>9}")
    finished = datetime.datetime.now(datetime.timezone.utc)
    print(f"\n{crashed} crashes; {(finished - started).total_seconds():.0f} s; load average "
          f"{os.getloadavg()[0]:.2f} at the end")
    return 1 if crashed else 0


if __name__ == "__main__":
    sys.exit(main())
