"""Wide inputs (not a test): how long ``orchestrate plot`` takes on a results CSV of N
columns (a header only), naming a column in full, by its bare variable name and by a name
no column has; and how long ``orchestrate check`` takes on an FMU of V variables (the C test
FMU Gain3 with V - 4 more parameters its binary does not know, so every read is refused and
the "start values kept" failure is about all of them), with that failure's length.

    python benchmarks/wide_inputs.py [--write FILE] [--columns N ...] [--variables V ...]

Defaults: 10^4, 10^5 and 10^6 columns; 5000, 20000 and 10^5 variables (the check's warm
worker parses the model description once for all its checks' processes).
"""

import os
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

REPOSITORY = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(REPOSITORY / "tests" / "fmus" / "c")]  # benchmarks use the tests' FMUs

from c_fmus import build_c_fmu  # noqa: E402

from printed import Printed  # noqa: E402


def orchestrate(*arguments):
    """(wall time s, exit code, stdout) of ``orchestrate ARGUMENTS`` in a fresh process."""
    started = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "orchestrate", *map(str, arguments)], capture_output=True,
                          text=True)
    return time.perf_counter() - started, done.returncode, done.stdout + done.stderr


def wide_fmu(folder, variables):
    gain = build_c_fmu("Gain3", folder / "gain")
    with zipfile.ZipFile(gain) as original:
        files = {name: original.read(name) for name in original.namelist()}
    extra = "".join(f'<Float64 name="p{i}" valueReference="{100 + i}" causality="parameter" '
                    f'variability="fixed" start="1"/>\n' for i in range(variables - 4))
    files["modelDescription.xml"] = files["modelDescription.xml"].replace(
        b"</ModelVariables>", extra.encode() + b"</ModelVariables>")
    target = folder / f"wide{variables}.fmu"
    with zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as archive:
        for name, data in files.items():
            archive.writestr(name, data)
    return target


def sizes(arguments, option, default):
    if option not in arguments:
        return default
    at = arguments.index(option) + 1
    chosen = []
    while at < len(arguments) and not arguments[at].startswith("--"):
        chosen.append(int(float(arguments[at])))
        at += 1
    return chosen


def main():
    printed = Printed("wide_inputs.py")
    say, arguments = printed.say, printed.arguments
    say(f"wide inputs; {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, load average "
        f"{os.getloadavg()[0]:.1f}, {os.cpu_count()} cores")
    with tempfile.TemporaryDirectory() as scratch:
        folder = Path(scratch)
        say(f"{'columns':>8} {'full name s':>12} {'bare name s':>12} {'missing name s':>15} {'error chars':>12}")
        for count in sizes(arguments, "--columns", [10**4, 10**5, 10**6]):
            table = folder / f"wide{count}.csv"
            table.write_text("time," + ",".join(f"c{i}.v{i}" for i in range(count)) + "\n")
            last = count - 1
            full, bare, (missing, code, text) = (orchestrate("plot", table, f"c{last}.v{last}")[0],
                                                 orchestrate("plot", table, f"v{last}")[0],
                                                 orchestrate("plot", table, "nothing"))
            say(f"{count:>8} {full:>12.2f} {bare:>12.2f} {missing:>15.2f} {len(text):>12}")
        say(f"{'variables':>9} {'check s':>8} {'start values kept s':>20} {'its line, chars':>16}")
        for count in sizes(arguments, "--variables", [5000, 20000, 100000]):
            fmu = wide_fmu(folder, count)
            seconds, _, text = orchestrate("check", fmu)
            line = next((line for line in text.splitlines() if "start values kept" in line), "")
            kept = line.split("[", 1)[1].split(" s]", 1)[0] if "[" in line else "-"
            say(f"{count:>9} {seconds:>8.1f} {kept:>20} {len(line):>16}")
    printed.save()


if __name__ == "__main__":
    main()
