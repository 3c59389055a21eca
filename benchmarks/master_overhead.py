"""Measure the master's own overhead per FMU and communication step (not a test).

The system is a ring of N copies of the C test FMU ``Failing`` (which never fails here):
each one's ``echo`` (= its input u, direct feedthrough) feeds the next one's ``u``, and the
last one's ``y`` (= t, no feedthrough) closes the ring. The FMU does next to nothing, so
the time per step is the master's: moving values, the C calls, recording a row (3 values
per FMU). Each configuration runs twice, with STEPS and with STEPS / 10 steps; the
difference of the two, divided by the extra steps and the FMUs, is the cost per FMU and
step without instantiation and set-up. Medians of REPEAT such pairs.

    python benchmarks/master_overhead.py [N] [STEPS] [REPEAT]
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
from conftest import parameter_bindings_xml, write_ssd  # noqa: E402

from orchestrate.master import kernel  # noqa: E402
from orchestrate.master import simulate  # noqa: E402
from orchestrate.master.plan import make_plan  # noqa: E402
from orchestrate.results import DiscardingWriter, file_writer  # noqa: E402
from orchestrate.ssp.reader import open_system  # noqa: E402

CONNECTORS = [("u", "input"), ("y", "output"), ("echo", "output")]


def ring(folder, count):
    fmus = {"Failing": build_failing_fmu(folder / "fmu")}
    names = [f"f{i}" for i in range(count)]
    components = {name: ("Failing", CONNECTORS) for name in names}
    connections = [(f"{a}.echo", f"{b}.u") for a, b in zip(names, names[1:])]
    connections.append((f"{names[-1]}.y", f"{names[0]}.u"))
    never = parameter_bindings_xml(inline=[("never_fail", {f"{name}.fail_time": 1e300 for name in names})])
    return write_ssd(folder / "ring", fmus, components, connections, name="ring", system_bindings=never)


def run_time(system_folder, steps, writer_factory, loop):
    """(wall time, CPU time) of one run, and the number of FMUs."""
    with open_system(system_folder) as system:
        plan = make_plan(system, start_time=0.0, stop_time=steps * 1e-3, step_size=1e-3)
        writer = writer_factory()
        started, cpu = time.perf_counter(), time.process_time()
        try:
            simulate(plan, writer, loop=loop)
        finally:
            writer.close()
        return (time.perf_counter() - started, time.process_time() - cpu), len(plan.components)


def per_fmu_step(system_folder, steps, writer_factory, loop, repeat):
    """Medians over ``repeat`` of (T(steps) - T(steps / 10)) / (0.9 steps FMUs), in us, for
    the wall and the CPU time."""
    costs = []
    for _ in range(repeat):
        long_run, fmus = run_time(system_folder, steps, writer_factory, loop)
        short_run, _ = run_time(system_folder, steps // 10, writer_factory, loop)
        costs.append([1e6 * (a - b) / ((steps - steps // 10) * fmus) for a, b in zip(long_run, short_run)])
    return [statistics.median(column) for column in zip(*costs)], fmus


def main():
    count, steps, repeat, loops = settings()
    print(f"master overhead: a ring of {count} trivial C FMUs, {steps} steps, medians of {repeat}; "
          f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, load average {os.getloadavg()[0]:.1f}")
    with tempfile.TemporaryDirectory() as scratch:
        print_costs(ring(Path(scratch), count), Path(scratch), steps, repeat, loops)


def settings():
    """(N, STEPS, REPEAT) from the command line, and the loops there are to measure."""
    count = int(sys.argv[1]) if len(sys.argv) > 1 else 2
    steps = int(sys.argv[2]) if len(sys.argv) > 2 else 20000
    repeat = int(sys.argv[3]) if len(sys.argv) > 3 else 5
    if not kernel.available():
        print(f"compiled loop not measured: {kernel.unavailable_reason()}")
    return count, steps, repeat, ["python"] + (["compiled"] if kernel.available() else [])


def print_costs(system_folder, scratch, steps, repeat, loops):
    """A line per loop and results writer: the cost per FMU and step (per_fmu_step)."""
    print(f"{'loop':<10} {'results':<14} {'us per FMU per step (wall)':>27} {'(CPU)':>7}")
    for loop in loops:
        for label, factory in (("discarded", DiscardingWriter),
                               ("CSV file", lambda: file_writer(scratch / "r.csv")),
                               ("Parquet file", lambda: file_writer(scratch / "r.parquet", "parquet"))):
            (wall, cpu), _ = per_fmu_step(system_folder, steps, factory, loop, repeat)
            print(f"{loop:<10} {label:<14} {wall:27.2f} {cpu:7.2f}", flush=True)


if __name__ == "__main__":
    main()
