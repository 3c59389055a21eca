"""What serving a component from another process over TCP costs (``orchestrate serve``,
orchestrate.master.isolation.remote), beside the same FMU isolated in a worker of this
machine's master (a socket pair) and in process: the round trip of one step of the AUV plant
(its two torques set, its doStep, its outputs got: one exchange), timed call by call, median
and 99th percentile; and the whole default system's co-simulation wall time per step with
the plant in each of the three places.

    python benchmarks/remote.py [--steps N] [--rounds N] [--write docs/performance.md]

The server runs on this machine, over the loopback: what a network adds is the network's.
With --write the report becomes the remote section of that page.
"""

import argparse
import ctypes
import os
import signal
import statistics
import subprocess
import sys
import time
import zipfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import orchestrate  # noqa: E402
from orchestrate.api import planned  # noqa: E402
from orchestrate.fmi.driver import raw_function  # noqa: E402
from orchestrate.master.instances import UnpackedFmus, instantiate, release  # noqa: E402
from orchestrate.master.isolation import Isolation  # noqa: E402
from orchestrate.scratch import scratch_folder  # noqa: E402
from printed import machine, write_section  # noqa: E402

SYSTEM, STEP = "auv_sp_native", 0.01
PLACES = ("in process", "isolated (worker, socket pair)", "served (orchestrate serve, TCP loopback)")


def plant_archive(ssp, folder):
    with zipfile.ZipFile(ssp) as archive:
        member = next(name for name in archive.namelist() if name.startswith("resources/AuvPlant"))
        target = Path(folder) / Path(member).name
        target.write_bytes(archive.read(member))
    return target


def start_server(fmu):
    """``orchestrate serve`` on a free loopback port, in its own process group: (process, address)."""
    server = subprocess.Popen([sys.executable, "-m", "orchestrate", "serve", str(fmu)], stdout=subprocess.PIPE,
                              text=True, start_new_session=True)
    for line in server.stdout:
        if " serving on " in line:
            return server, line.split(" serving on ")[1].split()[0]
    raise SystemExit("the server did not start")


def step_round_trips(place, address, steps):
    """Nanoseconds of each step of the plant alone (set both torques, doStep, get every output)."""
    remote = {"plant": address} if place == PLACES[2] else None
    with planned(SYSTEM, stop_time=steps * STEP, remote=remote) as plan, \
            scratch_folder("remote-bench") as scratch:
        component = plan.components["plant"]
        isolation = Isolation(frozenset({"plant"}) if place != PLACES[0] else frozenset())
        instance = instantiate(component, UnpackedFmus(scratch), isolation)
        try:
            fmu = instance.fmu
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
            fmu.exitInitializationMode()
            variables = component.variables
            inputs = [variables[name].valueReference for name in ("tau_q", "tau_r")]
            outputs = [v.valueReference for v in component.model_description.modelVariables
                       if v.causality == "output"]
            in_vr, out_vr = (ctypes.c_uint * 2)(*inputs), (ctypes.c_uint * len(outputs))(*outputs)
            in_values, out_values = (ctypes.c_double * 2)(0.1, -0.1), (ctypes.c_double * len(outputs))()
            set_real, get_real = raw_function(fmu, "fmi2SetReal"), raw_function(fmu, "fmi2GetReal")
            do_step, handle = raw_function(fmu, "fmi2DoStep"), instance.component
            n_out, h = ctypes.c_size_t(len(outputs)), ctypes.c_double(STEP)
            times = []
            clock = time.perf_counter_ns
            for k in range(steps):
                began = clock()
                set_real(handle, in_vr, ctypes.c_size_t(2), in_values)
                do_step(handle, ctypes.c_double(k * STEP), h, 1)
                get_real(handle, out_vr, n_out, out_values)
                times.append(clock() - began)
            return times
        finally:
            release(instance)


def system_wall_time(place, address, stop_time):
    outcome = orchestrate.run(SYSTEM, stop_time=stop_time, isolate=["plant"] if place == PLACES[1] else None,
                              remote={"plant": address} if place == PLACES[2] else None)
    if outcome.status != "ok":
        raise SystemExit(f"{place}: {outcome.status}: {outcome.error}")
    return outcome.wall_time


def percentile(values, fraction):
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(fraction * len(ordered)))]


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--steps", type=int, default=20000, help="steps of the plant alone per place and round")
    parser.add_argument("--stop-time", type=float, default=200.0, help="the system runs' stop time (s)")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--write", metavar="FILE", help="also write the report as the remote section of FILE")
    arguments = parser.parse_args()
    started, load_before = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), os.getloadavg()[0]
    ssp = orchestrate.run(SYSTEM, stop_time=0.1).ssp
    with scratch_folder("remote-bench-fmu") as folder:
        server, address = start_server(plant_archive(ssp, folder))
        try:
            for place in PLACES:  # compiled and warm before anything is timed
                step_round_trips(place, address, 100)
            trips = {place: [] for place in PLACES}
            walls = {place: [] for place in PLACES}
            for round_number in range(arguments.rounds):
                for place in PLACES:
                    trips[place] += step_round_trips(place, address, arguments.steps)
                    walls[place].append(system_wall_time(place, address, arguments.stop_time))
                print(f"round {round_number + 1} done, load {os.getloadavg()[0]:.2f}", flush=True)
        finally:
            os.killpg(server.pid, signal.SIGKILL)
            server.wait()
    load_after = os.getloadavg()[0]
    points = round(arguments.stop_time / STEP)
    lines = [
        "## A component served over TCP (orchestrate serve)",
        "",
        "Written by `python benchmarks/remote.py --write docs/performance.md`; do not edit by hand.",
        "",
        f"Measured {started} on {machine()}; load average {load_before:.2f} before, {load_after:.2f} after (1 "
        f"min; the machine is shared, and each exchange waits for another process to be scheduled). The AUV "
        f"plant (native, FMI 2.0) alone: one step's round trip, its two torques set, its doStep and its "
        f"outputs got (one exchange for the isolated and the served plant), timed call by call from Python "
        f"through ctypes, {arguments.rounds} x {arguments.steps} steps per place. Then the default system "
        f"({SYSTEM}, default scheme, {points} points) with the plant in each place: the co-simulation's wall "
        f"time per point, median of {arguments.rounds} runs. The server is on this machine (loopback).",
        "",
        "| the plant | step round trip median us | p99 us | system us per point |",
        "|---|---:|---:|---:|",
    ]
    for place in PLACES:
        median = statistics.median(trips[place]) / 1000
        p99 = percentile(trips[place], 0.99) / 1000
        wall = 1e6 * statistics.median(walls[place]) / points
        lines.append(f"| {place} | {median:.1f} | {p99:.1f} | {wall:.1f} |")
    report = "\n".join(lines)
    print(report)
    if arguments.write:
        write_section(arguments.write, "remote.py", report)


if __name__ == "__main__":
    main()
