"""Measure the master's own overhead per FMU and communication step (not a test).

The system is a ring of N copies of the C test FMU ``Failing`` (which never fails here):
each one's ``echo`` (= its input u, direct feedthrough) feeds the next one's ``u``, and the
last one's ``y`` (= t, no feedthrough) closes the ring. The FMU does next to nothing, so
the time per step is the master's: moving values, the C calls, recording a row.

    python tests/benchmark_master.py [N] [STEPS]
"""

import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE), str(HERE / "fmus" / "c")]

from c_fmus import build_failing_fmu  # noqa: E402
from conftest import parameter_bindings_xml, write_ssd  # noqa: E402

from orchestrate.master import simulate  # noqa: E402
from orchestrate.plan import make_plan  # noqa: E402
from orchestrate.results import ResultWriter  # noqa: E402
from orchestrate.ssp_reader import open_system  # noqa: E402

CONNECTORS = [("u", "input"), ("y", "output"), ("echo", "output")]


class DiscardingWriter:
    """A ResultWriter stand-in that keeps nothing: the loop without result I/O."""
    columns = None

    def start(self, columns, arrays):
        self.columns = columns

    def append(self, time):
        pass

    def close(self):
        pass


def ring(folder, count):
    fmus = {"Failing": build_failing_fmu(folder / "fmu")}
    names = [f"f{i}" for i in range(count)]
    components = {name: ("Failing", CONNECTORS) for name in names}
    connections = [(f"{a}.echo", f"{b}.u") for a, b in zip(names, names[1:])]
    connections.append((f"{names[-1]}.y", f"{names[0]}.u"))
    never = parameter_bindings_xml(inline=[("never_fail", {f"{name}.fail_time": 1e300 for name in names})])
    return write_ssd(folder / "ring", fmus, components, connections, name="ring", system_bindings=never)


def measure(system_folder, steps, writer_factory):
    with open_system(system_folder) as system:
        plan = make_plan(system, start_time=0.0, stop_time=steps * 1e-3, step_size=1e-3)
        writer = writer_factory()
        started = time.perf_counter()
        try:
            simulate(plan, writer)
        finally:
            writer.close()
        return time.perf_counter() - started, len(plan.components)


def main():
    count = int(sys.argv[1]) if len(sys.argv) > 1 else 2
    steps = int(sys.argv[2]) if len(sys.argv) > 2 else 20000
    with tempfile.TemporaryDirectory() as scratch:
        folder = ring(Path(scratch), count)
        for label, factory in (("loop only", DiscardingWriter),
                               ("with CSV rows", lambda: ResultWriter(Path(scratch) / "r.csv"))):
            wall, fmus = measure(folder, steps, factory)
            print(f"{label:<14} {fmus} FMUs x {steps} steps: {wall:.3f} s, "
                  f"{1e6 * wall / (steps * fmus):.2f} us per FMU per step (set-up included)")


if __name__ == "__main__":
    main()
