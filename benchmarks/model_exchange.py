"""Model Exchange against co-simulation on the AUV loop (plant + SP controller, native FMI 2.0
FMUs): the all-ME system (plant and controller one ODE, CVODE) at relative tolerances
1e-6 .. 1e-10, and the co-simulation (default scheme) at communication steps 10 .. 0.5 ms,
each against the monolithic continuous-time closed loop (auv_cosim.reference at rtol 1e-10),
with the wall time of each run side by side; then, for each ME tolerance, the co-simulation
step that reaches its error (measured if among the steps run, else extrapolated from the
first order the co-simulation shows, with its wall time at the cost per step measured).

    python benchmarks/model_exchange.py [--stop-time 600] [--tolerances 1e-6,...] [--steps 0.01,...]
        [--fmu-dir build/fmu]

The default scenario: the paper's parameter set (disturbances on), the noise off, so that
the reference is deterministic. Prints the date, the machine and its load: wall times on a
shared machine are indicative.
"""

import argparse
import datetime
import math
import os
import platform
import sys
import tempfile
import time as clock
from pathlib import Path

import numpy as np

from auv_cosim.native_build import build_native_ssps
from auv_cosim.reference import reference_closed_loop
from orchestrate import master, paths
from orchestrate.master.plan import make_plan
from orchestrate.results import MemoryWriter
from orchestrate.ssp.reader import open_system

TOLERANCES = (1e-6, 1e-7, 1e-8, 1e-9, 1e-10)
#: The all-ME runs, each a column: (communication step, CVODE's largest step), s. The first is
#: the master's default at the system's step (10 communication steps), the second lets CVODE
#: take ten times longer steps, the third keeps CVODE's steps and writes the rows every 1 s
#: from a communication step of 1 s (with nothing co-simulated, the step is only the grid of
#: the rows: fewer stops of the Python loop).
CONFIGURATIONS = ((0.01, 0.1), (0.01, 1.0), (1.0, 0.1))
STEPS = (0.01, 0.005, 0.002, 0.001, 0.0005)
NOISE_OFF = {"plant.noise_enabled": False}
POSITION = ("plant.x", "plant.y", "plant.z")


def run(ssp, stop_time, step_size, **options):
    """(positions at the rows, times, wall time of master.simulate)."""
    with open_system(ssp) as system:
        plan = make_plan(system, "paper", 0.0, stop_time, step_size, start_values=NOISE_OFF,
                         output_interval=round(1.0 / step_size) * step_size, **options)
        writer = MemoryWriter(list(POSITION))
        started = clock.perf_counter()
        try:
            master.simulate(plan, writer)
        finally:
            writer.close()
        wall = clock.perf_counter() - started
    data = writer.data()
    return data[:, 1:4], data[:, 0], wall


def position_error(positions, times, reference):
    at = np.rint(times / 1.0).astype(int)
    truth = np.column_stack([reference[name][at] for name in ("x", "y", "z")])
    return float(np.sqrt(((positions - truth) ** 2).sum(axis=1)).max())


def main(arguments=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stop-time", type=float, default=600.0)
    parser.add_argument("--tolerances", default=",".join(f"{t:g}" for t in TOLERANCES))
    parser.add_argument("--steps", default=",".join(f"{h:g}" for h in STEPS))
    parser.add_argument("--fmu-dir", default=None)
    options = parser.parse_args(arguments)
    tolerances = [float(t) for t in options.tolerances.split(",")]
    steps = [float(h) for h in options.steps.split(",")]
    print(f"{datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC, {platform.node()} "
          f"({platform.machine()}, {os.cpu_count()} cores), load average {os.getloadavg()[0]:.1f} at the start")
    print(f"AUV loop (plant + SP controller, native FMI 2.0), {options.stop_time:g} s, parameter set paper, "
          "noise off; error: largest distance of the position from the continuous closed loop, at every second")
    started = clock.perf_counter()
    reference = reference_closed_loop(plant_values={"noise_enabled": False}, stop_time=options.stop_time,
                                      output_step=1.0, tolerance=1e-10)
    print(f"reference (scipy, rtol 1e-10) solved in {clock.perf_counter() - started:.1f} s\n")
    with tempfile.TemporaryDirectory(prefix="model_exchange_") as scratch:
        ssps = build_native_ssps(fmu_dir=Path(options.fmu_dir or paths.fmu_dir()), ssp_dir=Path(scratch),
                                 fmi_versions=(2,))
        print("all Model Exchange (auv_sp_native_me), CVODE, rows every 1 s; error and wall time for each "
              "communication step h and largest step of CVODE")
        print(f"  {'rtol':>8}" + "".join(f"  {f'h {h:g}, max {m:g}: error (m)':>24}  {'wall (s)':>8}"
                                         for h, m in CONFIGURATIONS))
        me = []
        for tolerance in tolerances:
            cells = []
            for step, max_step in CONFIGURATIONS:
                positions, times, wall = run(ssps["auv_sp_native_me"], options.stop_time, step,
                                             relative_tolerance=tolerance, integrator_max_step=max_step)
                cells.append((position_error(positions, times, reference), wall))
            me.append((tolerance, *cells[0]))  # the default's, for the equal-accuracy table
            print(f"  {tolerance:>8g}" + "".join(f"  {error:>24.3g}  {wall:>8.2f}" for error, wall in cells))
        print("\nco-simulation (auv_sp_native, default scheme, compiled loop)")
        print(f"  {'step (s)':>8}  {'error (m)':>10}  {'wall (s)':>8}")
        cs = []
        for step in steps:
            positions, times, wall = run(ssps["auv_sp_native"], options.stop_time, step)
            cs.append((step, position_error(positions, times, reference), wall))
            print(f"  {step:>8g}  {cs[-1][1]:>10.3g}  {wall:>8.2f}")
    # first order: error = c h; the constant and the cost per step from the finest run
    finest_step, finest_error, finest_wall = cs[-1]
    per_step = finest_wall / (options.stop_time / finest_step)
    print(f"\nequal accuracy: the co-simulation step reaching each ME error (ME as the first column; CS first "
          f"order from its finest step run, {per_step * 1e6:.2f} us per step)")
    print(f"  {'rtol':>8}  {'ME error':>10}  {'ME wall':>8}  {'CS step':>10}  {'CS wall':>9}")
    for tolerance, error, wall in me:
        measured = [(h, w) for h, e, w in cs if e <= error]
        if measured:
            h, w = max(measured)
            step_text, wall_text = f"{h:g}", f"{w:.2f}"
        else:
            h = finest_step * error / finest_error
            step_text, wall_text = f"~{h:.2g}", f"~{per_step * options.stop_time / h:.3g}"
        print(f"  {tolerance:>8g}  {error:>10.3g}  {wall:>8.2f}  {step_text:>10}  {wall_text:>9}")
    print(f"\nload average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    sys.exit(main())
