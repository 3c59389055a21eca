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

    python benchmarks/fleet_scale.py [--write docs/performance.md] [--stop-time S] [--threads N]
                                     [--repeat R] [--no-target] [--fmus native,python]
                                     [--python-sizes 1,4,16,64] [--python-stop-time S]
                                     [--python-repeat R] [N ...]

Each size runs R times (default 3) with one thread and R times with ``--threads`` (default
2) of the compiled loop, alternately, so that both meet the same load; the figures are
medians. Then the target's case: the 64-vehicle fleet over 600 s, one thread and
``--threads`` alternately R times (best and median of each), beside Ecos stepping the same
archive (once, where ecospy is installed; it steps in threads of its own) and libcosim
(once, where libcosimpy is installed).

The fleet of the Python FMUs (``--fmus python``; both by default) runs shorter (10 s) in the
Jacobi scheme two ways: every FMU in the process (sequential: a pythonfmu FMU steps in the
caller's thread, threads only taking turns at the interpreter's lock) and every FMU isolated
in a worker process (the compiled loop sends a point's doSteps before it awaits a reply:
the workers step in parallel), with the process's whole wall time and the workers' memory
too. With --write, the report (both tables) becomes the scale section of that page.
"""

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from printed import machine, write_section

SIZES = [1, 4, 16, 64, 256]
STOP_TIME = 60.0
#: the Python FMUs step some 40 x slower: a shorter run; no 256 (512 workers, some 12 GiB isolated)
PYTHON_SIZES = [1, 4, 16, 64]
PYTHON_STOP_TIME = 10.0
OUTPUT_INTERVAL = 0.1


def one_size(count, stop_time, threads, folder, fmi="2", isolate=False):
    """The phase times (s) and peak memory (MiB: the process's, and its largest worker's)
    of one run of the fleet of ``count`` with the FMUs ``fmi`` (auv_cosim.fleet.VARIANTS);
    ``isolate``: every FMU in a worker process, Jacobi (the Python FMUs' parallel run)."""
    from auv_cosim.fleet import write_fleet
    from orchestrate import api
    from orchestrate.master import loop
    from orchestrate.results import writers

    ssp = write_fleet(count, fmi, target=Path(folder) / f"fleet_{count}.ssp")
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
        started, cpu = time.perf_counter(), time.process_time()
        try:
            return run_steps(*arguments)
        finally:
            timings["simulate"] += time.perf_counter() - started - (timings["write"] - written_before)
            # the CPU of every thread of the process: its ratio to the wall time shows the
            # cores the run really had
            timings["simulate_cpu"] = time.process_time() - cpu
            timings["workers_peak_mib"] = workers_peak()  # while they are alive
    loop.run_steps = stepping
    variables = [f"plant_{i:03d}.{name}" for i in range(count) for name in ("x", "y", "z")]
    started = time.perf_counter()
    scheme = {"algorithm": "jacobi"} if fmi == "python" else {}
    with api.planned(ssp, stop_time=stop_time, output_interval=OUTPUT_INTERVAL, variables=variables,
                     **scheme) as plan:
        timings["plan"] = time.perf_counter() - started
        outcome = api.execute(plan, Path(folder) / "results", format="parquet", threads=threads,
                              isolate=isolate or None)
        steps = plan.steps
    if outcome.status != "ok":
        raise SystemExit(f"fleet of {count}: {outcome.status}: {outcome.error}")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return dict(count=count, fmus=2 * count, steps=steps, peak_mib=peak, load=os.getloadavg()[0],
                threads=outcome.statistics.get("threads", 1), **timings)


def workers_peak():
    """The sum of the peak resident memory (MiB) of this process's children (the isolated
    FMUs' workers), 0 without any."""
    children = " ".join(path.read_text() for path in Path("/proc/self/task").glob("*/children")).split()
    total = 0
    for pid in children:
        try:
            status = Path(f"/proc/{pid}/status").read_text()
        except OSError:  # gone meanwhile
            continue
        total += next((int(line.split()[1]) for line in status.splitlines() if line.startswith("VmHWM:")), 0)
    return total / 1024


def measured(count, stop_time, threads, repeat=1, fmi="2"):
    """(sequential, parallel): one_size in processes of their own, the two alternately
    ``repeat`` times; each figure the median, and "runs" the simulate times. Native FMUs:
    1 thread, then ``threads``; the Python FMUs: in the process, then every FMU isolated."""
    ways = [(1, False), (threads, False)] if fmi != "python" else [(1, False), (1, True)]
    runs = [[] for _ in ways]
    for _ in range(repeat):
        for (each, isolate), these in zip(ways, runs):
            these.append(measured_once(count, stop_time, each, fmi, isolate))
    return tuple({**{key: statistics.median(run[key] for run in these) for key in these[0]},
                  "runs": [run["simulate"] for run in these]} for these in runs)


def native_rows(sizes, stop_time, threads, repeat):
    """The table rows of the native fleet: one thread against ``threads``."""
    rows, first = [], None  # first: the smallest size's us per FMU and step
    for count in sizes:
        sequential, parallel = measured(count, stop_time, threads, repeat)
        per_step = 1e6 * sequential["simulate"] / (sequential["fmus"] * sequential["steps"])
        first = first or per_step
        values = 3 * count * (sequential["steps"] * 0.01 / OUTPUT_INTERVAL + 1)
        r = sequential
        rows.append(f"| {count} | {2 * count} | {1e3 * r['plan'] / r['fmus']:.2f} | "
                    f"{1e3 * r['instantiate'] / r['fmus']:.2f} | {r['simulate']:.3f} | {per_step:.2f} | "
                    f"{per_step / first:.2f} | {parallel['simulate']:.3f} ({parallel['threads']:g}) | "
                    f"{sequential['simulate'] / parallel['simulate']:.2f} | {1e9 * r['write'] / values:.0f} | "
                    f"{r['peak_mib']:.0f} | {max(sequential['load'], parallel['load']):.1f} |")
        print(rows[-1], flush=True)
    return rows


def python_rows(sizes, stop_time, repeat):
    """The table rows of the Python fleet: sequential in the process against isolated."""
    rows, first = [], None
    for count in sizes:
        alone, isolated = measured(count, stop_time, 1, repeat, fmi="python")
        per_step = [1e6 * r["simulate"] / (r["fmus"] * r["steps"]) for r in (alone, isolated)]
        first = first or per_step[0]
        rows.append(f"| {count} | {2 * count} | {1e3 * alone['instantiate'] / alone['fmus']:.1f} | "
                    f"{alone['simulate']:.2f} | {per_step[0]:.1f} | {per_step[0] / first:.2f} | {alone['wall']:.1f} | "
                    f"{alone['peak_mib']:.0f} | {1e3 * isolated['instantiate'] / isolated['fmus']:.1f} | "
                    f"{isolated['simulate']:.2f} | {per_step[1]:.1f} | {alone['simulate'] / isolated['simulate']:.2f} | "
                    f"{isolated['wall']:.1f} | {alone['wall'] / isolated['wall']:.2f} | "
                    f"{isolated['peak_mib']:.0f} + {isolated['workers_peak_mib']:.0f} | "
                    f"{max(alone['load'], isolated['load']):.1f} |")
        print(rows[-1], flush=True)
    return rows


def ecos_stepping(count, stop_time, folder):
    """Ecos's wall time (s) stepping the fleet of ``count`` (its own threads, as it chooses),
    or None without ecospy."""
    try:
        import ecospy
    except ImportError:
        return None
    from auv_cosim.fleet import write_fleet
    ssp = write_fleet(count, target=Path(folder) / f"fleet_{count}.ssp")
    with ecospy.EcosSimulation(ssp_path=str(ssp), step_size=0.01) as simulation:
        if not simulation.init():
            raise SystemExit("Ecos: EcosSimulation.init() returned false")
        started = time.perf_counter()
        simulation.step(round(stop_time / 0.01))
        seconds = time.perf_counter() - started
        simulation.terminate()
    return seconds


def libcosim_stepping(count, stop_time, folder):
    """libcosim's wall time (s) stepping the fleet of ``count`` (libcosimpy, its fixed-step
    algorithm at the archive's osp step, its own worker threads), or None without
    libcosimpy."""
    try:
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    except ImportError:
        return None
    from auv_cosim.fleet import write_fleet
    log_output_level(CosimLogLevel.ERROR)  # else a debug line per FMU call of its FMI Library
    ssp = write_fleet(count, target=Path(folder) / f"fleet_{count}.ssp")
    execution = CosimExecution.from_ssp_file(str(ssp))
    started = time.perf_counter()
    if not execution.simulate_until(round(stop_time * 1e9)):
        raise SystemExit("libcosim: simulate_until returned false")
    return time.perf_counter() - started


def target_case(threads, repeat):
    """The lines of the target's case: 64 vehicles, 600 s, one thread and ``threads``, Ecos and libcosim."""
    count, stop_time, load = 64, 600.0, os.getloadavg()[0]
    sequential, parallel = measured(count, stop_time, threads, repeat)
    best_one, best_more = min(sequential["runs"]), min(parallel["runs"])
    pairs = statistics.median(one / more for one, more in zip(sequential["runs"], parallel["runs"]))
    lines = [f"The target's case, {count} vehicles ({2 * count} FMUs), {stop_time:g} s at h = 0.01 s (60000 "
             f"points), recording as above: simulate with 1 thread {best_one:.2f} s, with {parallel['threads']:g} "
             f"threads (each running whole blocks for its vehicles) {best_more:.2f} s (the best of {repeat} runs each, "
             f"alternately): {best_one / best_more:.2f} x; the median of the {repeat} pairs' ratios "
             f"{pairs:.2f} x (runs: 1 thread {', '.join(f'{r:.2f}' for r in sequential['runs'])} s; "
             f"{threads} threads {', '.join(f'{r:.2f}' for r in parallel['runs'])} s)."]
    with tempfile.TemporaryDirectory() as folder:
        ecos = ecos_stepping(count, stop_time, folder)
        libcosim = libcosim_stepping(count, stop_time, folder)
    for engine, seconds in (("Ecos (ecospy, stepping in threads of its own)", ecos),
                            ("libcosim (libcosimpy, its fixed-step algorithm and worker threads)", libcosim)):
        if seconds is not None:
            lines.append(f"{engine} steps the same archive in {seconds:.2f} s, recording nothing: "
                         f"{seconds / best_more:.1f} x the parallel run, {seconds / best_one:.1f} x the sequential one.")
    lines.append(f"CPU time / wall time of the simulate phase (the cores the runs really had): 1 thread "
                 f"{sequential['simulate_cpu'] / sequential['simulate']:.2f}, {threads} threads "
                 f"{parallel['simulate_cpu'] / parallel['simulate']:.2f} (medians). "
                 f"Load average {load:.1f} before, {os.getloadavg()[0]:.1f} after.")
    return lines


def measured_once(count, stop_time, threads, fmi="2", isolate=False):
    """one_size in a process of its own; "wall" its whole wall time, start-up included."""
    command = [sys.executable, __file__, "--one", str(count), "--stop-time", str(stop_time), "--threads",
               str(threads), "--fmi", fmi, *(["--isolate"] if isolate else [])]
    started = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise SystemExit(f"fleet of {count}: {done.stderr.strip() or done.stdout.strip()}")
    return {**json.loads(done.stdout.strip().splitlines()[-1]), "wall": time.perf_counter() - started}


def size_list(text):
    """"1,4,16" as [1, 4, 16] (argparse's type: its name is in the usage error)."""
    return [int(size) for size in text.split(",")]


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("sizes", nargs="*", type=int, default=SIZES)
    parser.add_argument("--stop-time", type=float, default=STOP_TIME)
    parser.add_argument("--threads", type=int, default=2, help="the parallel runs' threads (default 2)")
    parser.add_argument("--repeat", type=int, default=3, help="runs of each size and thread count (medians)")
    parser.add_argument("--write", metavar="FILE", help="also write the report as the scale section of FILE "
                        "(docs/performance.md)")
    parser.add_argument("--no-target", action="store_true", help="leave out the target's case (64 vehicles, 600 s)")
    parser.add_argument("--fmus", default="native,python", help="the fleets measured: native, python or both "
                        "(default native,python)")
    parser.add_argument("--python-sizes", type=size_list,
                        default=PYTHON_SIZES,
                        help=f"the Python fleet's sizes (default {','.join(map(str, PYTHON_SIZES))})")
    parser.add_argument("--python-stop-time", type=float, default=PYTHON_STOP_TIME)
    parser.add_argument("--python-repeat", type=int, default=1, help="runs of each Python size and way (medians)")
    parser.add_argument("--one", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--fmi", default="2", help=argparse.SUPPRESS)
    parser.add_argument("--isolate", action="store_true", help=argparse.SUPPRESS)
    arguments = parser.parse_args()
    if arguments.one is not None:
        with tempfile.TemporaryDirectory() as folder:
            print(json.dumps(one_size(arguments.one, arguments.stop_time, arguments.threads, folder, arguments.fmi,
                                      arguments.isolate)))
        return
    started, load = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), os.getloadavg()[0]
    fleets = set(arguments.fmus.split(","))
    if not fleets or fleets - {"native", "python"}:
        parser.error(f"--fmus: {arguments.fmus!r}: give native, python or native,python")
    native = native_rows(arguments.sizes, arguments.stop_time, arguments.threads, arguments.repeat) \
        if "native" in fleets else []
    target = [] if arguments.no_target or "native" not in fleets else \
        [" ".join(target_case(arguments.threads, arguments.repeat)), ""]
    python = python_rows(arguments.python_sizes, arguments.python_stop_time, arguments.python_repeat) \
        if "python" in fleets else []
    native_part = [
        f"The native fleet (`python -m auv_cosim.fleet N`, FMI 2.0), {arguments.stop_time:g} s at h = 0.01 s, "
        f"recording x, y, z of each vehicle every {OUTPUT_INTERVAL:g} s to Parquet; each size a process of its "
        f"own, run {arguments.repeat} times with 1 thread and {arguments.repeat} times with {arguments.threads}, "
        "alternately, medians. Plan: reading the SSD and planning; instantiate: "
        "extracting, instantiating, parameters and initialization; simulate: the points, writing excluded; "
        "write: the Parquet writer's time per value.",
        "",
        "| N | FMUs | plan ms/FMU | instantiate ms/FMU | simulate s, 1 thread | us/FMU/step | x N = 1 | "
        "simulate s (threads) | speed-up | write ns/value | peak MiB | load |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
        *native,
        "",
        *target,
    ] if native else []
    python_part = [
        f"The fleet of the Python FMUs (`python -m auv_cosim.fleet N --fmi python`, pythonfmu), "
        f"{arguments.python_stop_time:g} s at h = 0.01 s (shorter than the native fleet's: its FMUs step some "
        "40 x slower), recorded as above, in the Jacobi scheme both ways: sequential, every FMU in the "
        "master's process (threads cannot help: a pythonfmu FMU's doStep holds the interpreter's one lock, "
        "so these FMUs step in the caller's thread), and isolated, every FMU in a worker process of its own "
        "(`isolate=True`), the compiled loop sending every doStep of a point before it awaits a reply, so "
        "the workers step in parallel. Each size and way a process of its own, "
        f"{arguments.python_repeat} run{'s' if arguments.python_repeat > 1 else ''} each, alternately"
        f"{', medians' if arguments.python_repeat > 1 else ''}. Process: the wall time of the whole "
        "benchmark process (start-up, archive, plan, workers' start, run); speed-up: sequential / isolated; "
        "peak MiB isolated: the master's + the sum of its workers'.",
        "",
        "| N | FMUs | instantiate ms/FMU | simulate s | us/FMU/step | x N = 1 | process s | peak MiB | "
        "isolated: instantiate ms/FMU | simulate s | us/FMU/step | simulate speed-up | process s | "
        "process speed-up | "
        "peak MiB | load |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
        *python,
        "",
    ] if python else []
    report = "\n".join([
        "## Scale: a fleet of N vehicles",
        "",
        "Written by `python benchmarks/fleet_scale.py --write docs/performance.md`; do not edit by hand.",
        "",
        f"Measured {started} on {machine()}; load average {load:.1f} at the start (1 min; the machine is "
        "shared: the last column of each table is the load when each size ended).",
        "",
        *native_part,
        *python_part,
        "Targets: simulate per FMU and step at N = 256 within 1.3 x of N = 1; peak memory linear in N; "
        "the 64-vehicle fleet 1.6 x faster with 2 threads than with 1 on a quiet machine, and at least 2 x "
        "faster than Ecos on the same archive.",
    ])
    print(report)
    if arguments.write:
        write_section(arguments.write, "fleet_scale.py", report)


if __name__ == "__main__":
    main()
