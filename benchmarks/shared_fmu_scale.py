"""Systems of N components that share one FMU, planned and run (not a test): for N = 10, 100,
1000, 10000 (or the N given), the time to open the .ssp, to plan it and to run it, and how
many FMU folders the run extracted (each distinct archive once, so 1 for every N).

The system is a chain of N copies of the C test FMU ``Failing`` (one FMU file in the
archive), each one's ``echo`` (direct feedthrough of its input) feeding the next one's
``u``, packed as an .ssp and run for 10 steps of 0.1 s with the default scheme, no results
file. Extracted once per component, 1000 components would need 1000 times the FMU's
entries, past the limit of 10000 archive entries; the target is that 1000 run.

    python benchmarks/shared_fmu_scale.py [--write FILE] [N ...]
"""

import os
import sys
import tempfile
import time
from pathlib import Path

REPOSITORY = Path(__file__).resolve().parent.parent
TESTS = REPOSITORY / "tests"
sys.path[:0] = [str(TESTS), str(TESTS / "fmus" / "c")]  # benchmarks use the tests' FMUs, not the reverse

from c_fmus import build_failing_fmu  # noqa: E402
from conftest import pack_folder, write_ssd  # noqa: E402

from printed import Printed  # noqa: E402

from orchestrate import api  # noqa: E402
from orchestrate.errors import OrchestrateError, one_line  # noqa: E402
from orchestrate.master import instances  # noqa: E402

CONNECTORS = [("u", "input"), ("y", "output"), ("echo", "output")]


def chain(folder, fmus, count):
    names = [f"c{i}" for i in range(count)]
    connections = [(f"{a}.echo", f"{b}.u") for a, b in zip(names, names[1:])]
    system = write_ssd(folder / f"chain{count}", fmus, {name: ("Failing", CONNECTORS) for name in names},
                       connections, name="chain", experiment=(0.0, 1.0, 0.1))
    return pack_folder(system, folder / f"chain{count}.ssp")


def counting_extractions():
    """A list that gets one entry per FMU folder extracted (instances.extract_fmu counted)."""
    extracted, extract = [], instances.extract_fmu

    def counted(component, folder, budget=None):
        extracted.append(folder)
        return extract(component, folder, budget)
    instances.extract_fmu = counted
    return extracted


def main():
    printed = Printed("shared_fmu_scale.py")
    say = printed.say
    sizes = [int(n) for n in printed.arguments] or [10, 100, 1000, 10000]
    say(f"shared FMU: a chain of N components of one C FMU in an .ssp, 10 steps; "
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, load average {os.getloadavg()[0]:.1f}, "
        f"{os.cpu_count()} cores")
    say(f"{'N':>6} {'open+plan s':>12} {'run s':>8} {'extracted':>10} {'rows':>5}  status")
    extracted = counting_extractions()
    with tempfile.TemporaryDirectory() as scratch:
        folder = Path(scratch)
        fmus = {"Failing": build_failing_fmu(folder / "fmu")}
        for count in sizes:
            ssp = chain(folder, fmus, count)
            extracted.clear()
            started = time.perf_counter()
            try:
                with api.planned(ssp) as plan:
                    planned = time.perf_counter()
                    run = api.execute(plan)
                ran = time.perf_counter()
                status, rows = run.status, len(run.result.data)
            except OrchestrateError as error:
                planned = ran = time.perf_counter()
                status, rows = f"refused: {one_line(error)}", 0
            say(f"{count:>6} {planned - started:>12.3f} {ran - planned:>8.3f} {len(extracted):>10} {rows:>5}  "
                f"{status}")
    printed.save()


if __name__ == "__main__":
    main()
