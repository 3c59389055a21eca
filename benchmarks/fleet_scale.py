"""The cost of a fleet against its size (not a test): planning, instantiation, stepping and
writing of the fleet system (auv_cosim.fleet) for N = 1, 4, 16, 64, 256 vehicles (2 N
FMUs), each per FMU (and per FMU and step for stepping), and the peak memory of the process.

Each size runs in a process of its own (its peak resident memory is that run's alone), the
fleet archive written first (python -m auv_cosim.fleet). The run records each vehicle's
x, y, z every 10th step into a Parquet file, as a large fleet is meant to run. The phases
are timed around the master's own functions, wrapped, so that the run is the one
``orchestrate run`` does:

- plan: reading the SSD and planning (orchestrate.api.planned);
- instantiate: extracting, instantiating, applying the parameters and initializing;
- simulate: the communication points, writing excluded;
- write: the results writer's blocks (ParquetWriter.write_block).

    python benchmarks/fleet_scale.py [--write FILE] [--stop-time S] [--threads N] [N ...]

``--threads N`` runs the points with N threads of the compiled loop (0: sequential, the
default; "auto": as orchestrate chooses). With --write, the lines printed are also written
to FILE.
"""

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPOSITORY = Path(__file__).resolve().parent.parent
SIZES = [1, 4, 16, 64, 256]
STOP_TIME = 60.0
OUTPUT_INTERVAL = 0.1


def one_size(count, stop_time, threads, folder):
    """The phase times (s) and peak memory (MiB) of one run of the fleet of ``count``."""
    from auv_cosim.fleet import write_fleet
    from orchestrate import api
    from orchestrate.master import loop
    from orchestrate.results import writers

    ssp = write_fleet(count, target=Path(folder) / f"fleet_{count}.ssp")
    timings = {"instantiate": 0.0, "simulate": 0.0, "write": 0.0}

    def timed(phase, function):
        def run(*arguments, **keywords):
            started = time.perf_counter()
            try:
                return function(*arguments, **keywords)
            finally:
                timings[phase] += time.perf_counter() - started
        return run
    for name in ("instantiate", "apply_parameters", "initialize"):
        setattr(loop, name, timed("instantiate", getattr(loop, name)))
    # the writer writes from inside the loop (a row group when one is full) and at its close
    writers.ParquetWriter.write_block = timed("write", writers.ParquetWriter.write_block)
    writers.ParquetWriter.finish = timed("write", writers.ParquetWriter.finish)
    run_steps = loop.run_steps

    def stepping(*arguments):
        written_before = timings["write"]
        started = time.perf_counter()
        try:
            return run_steps(*arguments)
        finally:
            timings["simulate"] += time.perf_counter() - started - (timings["write"] - written_before)
    loop.run_steps = stepping
    variables = [f"plant_{i:03d}.{name}" for i in range(count) for name in ("x", "y", "z")]
    started = time.perf_counter()
    with api.planned(ssp, stop_time=stop_time, output_interval=OUTPUT_INTERVAL, variables=variables) as plan:
        timings["plan"] = time.perf_counter() - started
        options = {} if threads is None else {"threads": threads}
        outcome = api.execute(plan, Path(folder) / "results", format="parquet", **options)
        steps = plan.steps
    if outcome.status != "ok":
        raise SystemExit(f"fleet of {count}: {outcome.status}: {outcome.error}")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return dict(count=count, fmus=2 * count, steps=steps, peak_mib=peak, load=os.getloadavg()[0], **timings)


def measured(count, stop_time, threads):
    """one_size in a process of its own."""
    command = [sys.executable, __file__, "--one", str(count), "--stop-time", str(stop_time)]
    if threads is not None:
        command += ["--threads", str(threads)]
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise SystemExit(f"fleet of {count}: {done.stderr.strip() or done.stdout.strip()}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("sizes", nargs="*", type=int, default=SIZES)
    parser.add_argument("--stop-time", type=float, default=STOP_TIME)
    parser.add_argument("--threads", default=None)
    parser.add_argument("--write", metavar="FILE")
    parser.add_argument("--one", type=int, help=argparse.SUPPRESS)
    arguments = parser.parse_args()
    threads = arguments.threads if arguments.threads in (None, "auto") else int(arguments.threads)
    if arguments.one is not None:
        with tempfile.TemporaryDirectory() as folder:
            print(json.dumps(one_size(arguments.one, arguments.stop_time, threads, folder)))
        return
    lines = []

    def say(line):
        print(line, flush=True)
        lines.append(line)
    say(f"fleet_scale.py: the native fleet, {arguments.stop_time:g} s at 10 ms, x, y, z of each vehicle every "
        f"{OUTPUT_INTERVAL:g} s to Parquet, threads {arguments.threads or 0}; "
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {os.cpu_count()} cores, load average "
        f"{os.getloadavg()[0]:.1f} at the start")
    say(f"{'N':>4} {'FMUs':>5} {'plan ms/FMU':>11} {'inst ms/FMU':>11} {'simulate s':>10} {'us/FMU/step':>11} "
        f"{'x N=1':>6} {'write s':>8} {'write us/value':>14} {'peak MiB':>9} {'load':>5}")
    first = None
    for count in arguments.sizes:
        r = measured(count, arguments.stop_time, threads)
        per_step = 1e6 * r["simulate"] / (r["fmus"] * r["steps"])
        first = first or per_step
        values = 3 * count * (r["steps"] * 0.01 / OUTPUT_INTERVAL + 1)
        say(f"{count:>4} {r['fmus']:>5} {1e3 * r['plan'] / r['fmus']:>11.2f} {1e3 * r['instantiate'] / r['fmus']:>11.2f} "
            f"{r['simulate']:>10.3f} {per_step:>11.3f} {per_step / first:>6.2f} {r['write']:>8.3f} "
            f"{1e6 * r['write'] / values:>14.4f} {r['peak_mib']:>9.0f} {r['load']:>5.1f}")
    if arguments.write:
        Path(arguments.write).write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    sys.path.insert(0, str(REPOSITORY / "benchmarks"))
    main()
