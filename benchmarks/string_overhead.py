"""Measure what String values cost the master per FMU and communication step (not a test),
beside master_overhead.py's ring of Real values.

The system is a chain of N copies of the C test FMU ``Texts`` (tests/fmus/c): the first one's
``text`` (its prefix and the time in steps, a new text every step) feeds the second one's
``text_in``, each one's ``echo`` (= its text_in) feeds the next one's ``text_in``. Each FMU
records three texts and an Integer (text, text_in, echo, length), and every String move is a
copy out of the FMU that gives it and into the one that takes it. Measured as in
master_overhead.py: the difference of a run of STEPS and one of STEPS / 10, per FMU and extra
step, medians of REPEAT pairs, for each loop and results writer.

    python benchmarks/string_overhead.py [N] [STEPS] [REPEAT]
"""

import os
import sys
import tempfile
import time
from pathlib import Path

REPOSITORY = Path(__file__).resolve().parent.parent
TESTS = REPOSITORY / "tests"
sys.path[:0] = [str(TESTS), str(TESTS / "fmus" / "c"), str(Path(__file__).resolve().parent)]

from c_fmus import build_c_fmu  # noqa: E402
from conftest import write_ssd  # noqa: E402
from master_overhead import print_costs, settings  # noqa: E402

CONNECTORS = [("text", "output", None, "String"), ("text_in", "input", None, "String"),
              ("echo", "output", None, "String"), ("length", "output", None, "Integer")]


def chain(folder, count):
    fmus = {"Texts": build_c_fmu("Texts", folder / "fmu")}
    names = [f"t{i}" for i in range(count)]
    connections = [(f"{names[0]}.text", f"{names[1]}.text_in")] if count > 1 else []
    connections += [(f"{a}.echo", f"{b}.text_in") for a, b in zip(names[1:], names[2:])]
    return write_ssd(folder / "chain", fmus, {name: ("Texts", CONNECTORS) for name in names}, connections,
                     name="texts")


def main():
    count, steps, repeat, loops = settings()
    print(f"String overhead: a chain of {count} Texts FMUs (3 texts and an Integer recorded each, a String "
          f"move between neighbours), {steps} steps, medians of {repeat}; "
          f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, load average {os.getloadavg()[0]:.1f}")
    with tempfile.TemporaryDirectory() as scratch:
        print_costs(chain(Path(scratch), count), Path(scratch), steps, repeat, loops)

if __name__ == "__main__":
    main()
