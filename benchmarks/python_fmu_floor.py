"""What a pair of pythonfmu FMUs costs when they compute nothing (not a test).

The project aims at the default scenario (600 s at h = 0.01 s: 60000 communication steps) in
<= 2 s with the Python FMUs. This script measures the floor under that figure: two pythonfmu
FMUs, ``NullPlant`` and ``NullController``, with exactly the AUV FMUs' inputs and outputs,
wired by the same twelve connections and recorded the same way, whose ``do_step`` does
nothing and whose outputs are constants. What they cost is the price of the FMI calls
through pythonfmu 0.7 (its C++ wrapper, the GIL, the Python method call) and of our master,
for any Python FMU pair of this shape, before a single equation is evaluated. Beside it, in
the same run, the project's AUV Python FMUs on the same system, and the native FMUs.

Every configuration runs the whole scenario with the compiled loop and the results kept
nowhere; REPEAT rounds, medians. The AUV systems run the default scheme. The null pair runs
Jacobi: its FMUs declare no dependencies, which pythonfmu writes as "every output depends on
every input", an algebraic loop for the default scheme. Both make the same FMI calls per
step: two fmi2GetReal for the connections, two fmi2SetReal, two fmi2GetReal for the
recorded columns and two fmi2DoStep.

    python benchmarks/python_fmu_floor.py [REPEAT] [STOP_TIME]
"""

import os
import statistics
import sys
import tempfile
import textwrap
import time
from pathlib import Path

REPOSITORY = Path(__file__).resolve().parent.parent
TESTS = REPOSITORY / "tests"
sys.path[:0] = [str(TESTS)]  # benchmarks use the tests' SSD writer, not the reverse

from conftest import write_ssd  # noqa: E402

from orchestrate.fmi.pythonfmu_build import build_python_fmu  # noqa: E402
from orchestrate.master import simulate  # noqa: E402
from orchestrate.master.plan import make_plan  # noqa: E402
from orchestrate.paths import ssp_dir  # noqa: E402
from orchestrate.results import DiscardingWriter  # noqa: E402
from orchestrate.ssp.reader import open_system  # noqa: E402

STEP = 0.01
STATE = ("x", "y", "z", "theta", "psi", "u", "v", "w", "q", "r")
PLANT_OUTPUTS = STATE + ("d_q", "d_r")
CONTROLLER_OUTPUTS = ("tau_q", "tau_r", "e_v", "e_h", "theta_e", "psi_e", "tau_q2", "tau_r2")
INTERFACES = {  # FMU: (inputs, outputs)
    "NullPlant": (("tau_q", "tau_r"), PLANT_OUTPUTS),
    "NullController": (STATE, CONTROLLER_OUTPUTS),
}
SYSTEMS = {"Python AUV FMUs": "auv_sp.ssp", "native AUV FMUs (FMI 2.0)": "auv_sp_native.ssp"}
NULL_PAIR = "pythonfmu null pair (computes nothing)"

NULL_SCRIPT = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class {name}(Fmi2Slave):
    """Computes nothing: constant outputs, a do_step that returns at once."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name in {inputs!r}:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.input))
        for name in {outputs!r}:
            setattr(self, name, 1.0)
            self.register_variable(Real(name, causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        return True
'''


def null_system(folder):
    fmus = {}
    for name, (inputs, outputs) in INTERFACES.items():
        script = folder / f"{name}.py"
        script.write_text(textwrap.dedent(NULL_SCRIPT.format(name=name, inputs=inputs, outputs=outputs)))
        fmus[name] = build_python_fmu(script, folder / "fmu")
    components = {
        element: (fmu, [(c, "input", None) for c in INTERFACES[fmu][0]]
                  + [(c, "output", None) for c in INTERFACES[fmu][1]])
        for element, fmu in (("plant", "NullPlant"), ("controller", "NullController"))}
    connections = [(f"plant.{name}", f"controller.{name}") for name in STATE]
    connections += [("controller.tau_q", "plant.tau_q"), ("controller.tau_r", "plant.tau_r")]
    return write_ssd(folder / "null", fmus, components, connections, name="null")


def run_time(system_path, stop_time, algorithm):
    """(wall, CPU) seconds of master.simulate over [0, stop_time], and the recorded columns."""
    with open_system(system_path) as system:
        plan = make_plan(system, start_time=0.0, stop_time=stop_time, step_size=STEP,
                         algorithm=algorithm)
        writer = DiscardingWriter()
        started, cpu = time.perf_counter(), time.process_time()
        simulate(plan, writer, loop="compiled")
        return time.perf_counter() - started, time.process_time() - cpu, len(writer.columns) - 1


def main():
    repeat = int(sys.argv[1]) if len(sys.argv) > 1 else 3
    stop_time = float(sys.argv[2]) if len(sys.argv) > 2 else 600.0
    steps = round(stop_time / STEP)
    with tempfile.TemporaryDirectory() as scratch:
        configurations = {NULL_PAIR: null_system(Path(scratch))}
        for label, name in SYSTEMS.items():
            if (ssp_dir() / name).exists():
                configurations[label] = ssp_dir() / name
            else:
                print(f"{label}: {ssp_dir() / name} missing, run `orchestrate build`")
        times = {label: [] for label in configurations}
        for _ in range(repeat):
            for label, path in configurations.items():
                algorithm = "jacobi" if label == NULL_PAIR else "default"
                times[label].append(run_time(path, stop_time, algorithm))
    print(f"0 .. {stop_time:g} s at h = {STEP} s ({steps} steps), compiled loop, results "
          f"discarded; medians of {repeat}; {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, "
          f"load average {os.getloadavg()[0]:.1f}")
    print(f"{'configuration':<40} {'wall s':>8} {'CPU s':>8} {'us/step':>8} {'columns':>8}")
    for label, runs in times.items():
        wall = statistics.median(run[0] for run in runs)
        cpu = statistics.median(run[1] for run in runs)
        print(f"{label:<40} {wall:8.2f} {cpu:8.2f} {1e6 * cpu / steps:8.1f} {runs[0][2]:8d}")


if __name__ == "__main__":
    main()
