"""Planning time against system size (not a test): how long reading an SSD of N components
and planning it take (orchestrate.ssp.reader.open_system, orchestrate.master.plan.make_plan),
for N = 10, 100, 1000, 10000 (or the N given).

The system is a chain of N copies of the C test FMU ``Failing`` (every one the same FMU
file, as a large system of many instances of few models is): each one's ``echo`` (direct
feedthrough of its input ``u``) feeds the next one's ``u``, so the feedthrough graph is one
path of 2N - 1 edges, and one more connection closes it into a ring: an algebraic loop of
2N variables, planned with --iterate-loops. Each size is planned with the default scheme
(which, iterating loops, is the iterate-loops scheme) and with Gauss-Seidel (whose order is
derived from the connections). Medians of REPEAT runs, in one process; the target is 1000
components in under 2 s.

    python benchmarks/planning.py [--write FILE] [REPEAT] [N ...]

With --write, the lines printed are also written to FILE (docs/measurements/planning.txt).
"""

import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

REPOSITORY = Path(__file__).resolve().parent.parent
TESTS = REPOSITORY / "tests"
sys.path[:0] = [str(TESTS), str(TESTS / "fmus" / "c")]  # benchmarks use the tests' FMUs, not the reverse

from c_fmus import build_failing_fmu  # noqa: E402
from conftest import write_ssd  # noqa: E402

from printed import Printed  # noqa: E402

from orchestrate.master.plan import make_plan  # noqa: E402
from orchestrate.ssp.reader import open_system  # noqa: E402

CONNECTORS = [("u", "input"), ("y", "output"), ("echo", "output")]


def ring(folder, fmus, count):
    names = [f"f{i}" for i in range(count)]
    connections = [(f"{a}.echo", f"{b}.u") for a, b in zip(names, names[1:] + names[:1])]
    return write_ssd(folder / f"ring{count}", fmus, {name: ("Failing", CONNECTORS) for name in names},
                     connections, name="ring")


def timed(folder, algorithm):
    """(read s, plan s, links, the scheme planned) of one opening and planning of ``folder``."""
    started = time.perf_counter()
    with open_system(folder) as system:
        read = time.perf_counter()
        plan = make_plan(system, start_time=0.0, stop_time=1.0, step_size=0.1, algorithm=algorithm,
                         iterate_loops=True)
        planned = time.perf_counter()
    return read - started, planned - read, len(plan.links), plan.scheme.name


def main():
    printed = Printed("planning.py")
    say, arguments = printed.say, printed.arguments
    repeat = int(arguments[0]) if arguments else 3
    sizes = [int(n) for n in arguments[1:]] or [10, 100, 1000, 10000]
    say(f"planning: a ring of N copies of one C FMU, medians of {repeat}; "
          f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, load average "
          f"{os.getloadavg()[0]:.1f}, {os.cpu_count()} cores")
    say(f"{'N':>6} {'connections':>11} {'scheme':<13} {'read s':>8} {'plan s':>8} {'total s':>8} "
          f"{'total us per component':>23}")
    with tempfile.TemporaryDirectory() as scratch:
        folder = Path(scratch)
        fmus = {"Failing": build_failing_fmu(folder / "fmu")}
        for count in sizes:
            system = ring(folder, fmus, count)
            for algorithm in ("default", "gauss-seidel"):
                runs = [timed(system, algorithm) for _ in range(repeat)]
                read = statistics.median(r[0] for r in runs)
                plan = statistics.median(r[1] for r in runs)
                say(f"{count:>6} {runs[0][2]:>11} {runs[0][3]:<13} {read:>8.3f} {plan:>8.3f} "
                    f"{read + plan:>8.3f} {1e6 * (read + plan) / count:>23.0f}")
    printed.save()


if __name__ == "__main__":
    main()
