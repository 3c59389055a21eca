"""The default scenario's speed in our master and in other engines, side by side.

    python benchmarks/speed.py [--repeat N] [--only NAME,...]

Every configuration runs the default scenario (0 .. 600 s, h = 0.01 s, the SSP's first
parameter set) in a fresh Python process, N times round all of them (default 3); the
table, printed at the end, gives the medians of our simulate phase's wall and CPU time
(master.simulate: instantiation to termination) and its real-time factor, then of the whole
run from the .ssp path (reading the SSP included, as an engine that sets itself up from the
path does), the ratio of that wall time to ours (the compiled loop, same FMUs), and the
process's peak resident memory (ru_maxrss, which includes the interpreter and its imports).

Our runs keep every row (33 columns per point) in memory; "CSV" and "Parquet" rows write
the results file as well. Ecos and libcosim record nothing (no listener, no observer): they
do less than we do. The .ssp files are the ones ``orchestrate build`` writes:
build/ssp/auv_sp.ssp (Python FMUs), auv_sp_native.ssp (C, FMI 2.0), auv_sp_fmi3.ssp (C,
FMI 3.0). An engine that cannot run a variant is listed with the reason.

The machine is shared: wall times move with the load of other jobs (the load average is
printed), CPU times less; both are medians of N runs. Ecos runs more than one thread, so its
CPU time can exceed its wall time.
"""

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time as clock
from pathlib import Path

from orchestrate.paths import ssp_dir

REPOSITORY = Path(__file__).resolve().parent.parent
SSP_DIR = ssp_dir()
VARIANTS = {"python": "auv_sp.ssp", "fmi2": "auv_sp_native.ssp", "fmi3": "auv_sp_fmi3.ssp"}
LABELS = {"python": "Python FMUs (pythonfmu)", "fmi2": "native FMUs, FMI 2.0",
          "fmi3": "native FMUs, FMI 3.0"}
STOP_TIME, STEP = 600.0, 0.01
STEPS = round(STOP_TIME / STEP)
#: (engine, how it runs): one row per variant each
ENGINES = (("orchestrate", "compiled"), ("orchestrate", "python"), ("orchestrate", "compiled CSV"),
           ("orchestrate", "compiled Parquet"), ("Ecos", "Python API"), ("libcosim", "libcosimpy"),
           ("fmpy", "simulate_ssp"))


# ------------------------------------------------------------------------------ one run (child)
def run_orchestrate(ssp, how):
    from orchestrate import master
    from orchestrate.master.plan import make_plan
    from orchestrate.results import MemoryWriter, file_writer
    from orchestrate.ssp.reader import open_system
    loop = "python" if how == "python" else "compiled"
    opened, opened_cpu = clock.perf_counter(), clock.process_time()
    with open_system(ssp) as system, tempfile.TemporaryDirectory() as scratch:
        plan = make_plan(system)
        assert (plan.stop_time, plan.step_size) == (STOP_TIME, STEP), "not the default scenario"
        if how.endswith("CSV") or how.endswith("Parquet"):
            writer = file_writer(Path(scratch) / "results", "csv" if how.endswith("CSV") else "parquet")
        else:
            writer = MemoryWriter()
        started, cpu = clock.perf_counter(), clock.process_time()
        try:
            master.simulate(plan, writer, loop=loop)
        finally:
            writer.close()
        simulated, simulated_cpu = clock.perf_counter(), clock.process_time()
    return (simulated - started, simulated_cpu - cpu,
            simulated - opened, simulated_cpu - opened_cpu)


def run_ecos(ssp):
    import ecospy
    started, cpu = clock.perf_counter(), clock.process_time()
    with ecospy.EcosSimulation(ssp_path=str(ssp), step_size=STEP) as simulation:
        if not simulation.init():
            raise RuntimeError("EcosSimulation.init() returned false")
        simulation.step(STEPS)
        simulation.terminate()
    return clock.perf_counter() - started, clock.process_time() - cpu


def run_libcosim(ssp):
    from libcosimpy.CosimExecution import CosimExecution
    started, cpu = clock.perf_counter(), clock.process_time()
    execution = CosimExecution.from_ssp_file(str(ssp))  # step from the osp annotation
    if not execution.simulate_until(round(STOP_TIME * 1e9)):
        raise RuntimeError("simulate_until returned false")
    return clock.perf_counter() - started, clock.process_time() - cpu


def run_fmpy(ssp):
    from fmpy.ssp.simulation import simulate_ssp
    started, cpu = clock.perf_counter(), clock.process_time()
    simulate_ssp(str(ssp), stop_time=STOP_TIME, step_size=STEP)
    return clock.perf_counter() - started, clock.process_time() - cpu


def child(engine, how, variant):
    ssp = SSP_DIR / VARIANTS[variant]
    times = {}
    if engine == "orchestrate":
        times["wall"], times["cpu"], times["ssp_wall"], times["ssp_cpu"] = run_orchestrate(ssp, how)
    else:  # an engine reads the SSP as it sets up: only the whole run is timed
        times["ssp_wall"], times["ssp_cpu"] = \
            {"Ecos": run_ecos, "libcosim": run_libcosim, "fmpy": run_fmpy}[engine](ssp)
    peak_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print(json.dumps({**times, "peak_mib": peak_kib / 1024}))


# ------------------------------------------------------------------------------ the table (parent)
def run_once(engine, how, variant):
    """The child's figures, or the reason it does not run."""
    result = subprocess.run([sys.executable, __file__, "--child", engine, how, variant],
                            capture_output=True, text=True, timeout=1800, cwd=REPOSITORY)
    if result.returncode != 0:
        lines = [line for line in (result.stderr or result.stdout).strip().splitlines() if line.strip()]
        reason = lines[-1] if lines else f"exit code {result.returncode}"
        return {"error": f"exit code {result.returncode}: {reason[:160]}"}
    return json.loads(result.stdout.strip().splitlines()[-1])


def measure(configurations, repeat):
    """{configuration: medians of ``repeat`` runs, or the reason it does not run}. The
    repetitions go round the configurations, so that a change in the machine's load over
    the minutes of the benchmark falls on all of them alike."""
    runs = {configuration: [] for configuration in configurations}
    failed = {}
    for _ in range(repeat):
        for configuration in configurations:
            if configuration not in failed:
                result = run_once(*configuration)
                if "error" in result:
                    failed[configuration] = result
                else:
                    runs[configuration].append(result)
    return {configuration: failed.get(configuration) or
            {key: statistics.median(run[key] for run in done) for key in done[0]}
            for configuration, done in runs.items()}


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--only", help="variants, comma-separated: python, fmi2, fmi3")
    parser.add_argument("--child", nargs=3, help=argparse.SUPPRESS)
    arguments = parser.parse_args()
    if arguments.child:
        child(*arguments.child)
        return
    missing = [name for name in VARIANTS.values() if not (SSP_DIR / name).is_file()]
    if missing:
        sys.exit(f"missing {', '.join(missing)} in {SSP_DIR}: run `orchestrate build` first")
    variants = arguments.only.split(",") if arguments.only else list(VARIANTS)
    print(f"default scenario: 0 .. {STOP_TIME:g} s, h = {STEP:g} s ({STEPS} steps), medians of "
          f"{arguments.repeat} runs; {clock.strftime('%Y-%m-%d %H:%M UTC', clock.gmtime())}, "
          f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at the start")
    header = (f"{'FMUs':<24} {'engine':<30} {'simulate: wall s':>16} {'CPU s':>6} {'RTF':>6}"
              f" {'from .ssp: wall s':>17} {'CPU s':>6} {'x ours':>6} {'peak MiB':>8}")
    print(header)
    print("-" * len(header))
    results = measure([(engine, how, variant) for variant in variants for engine, how in ENGINES],
                      arguments.repeat)
    for variant in variants:
        ours = None
        for engine, how in ENGINES:
            result = results[engine, how, variant]
            name = f"{engine} ({how})"
            if "error" in result:
                print(f"{LABELS[variant]:<24} {name:<30} does not run: {result['error']}", flush=True)
                continue
            if ours is None:
                ours = result["ssp_wall"]
            simulate = (f"{result['wall']:16.3f} {result['cpu']:6.3f} {STOP_TIME / result['wall']:6.0f}"
                        if "wall" in result else f"{'-':>16} {'-':>6} {'-':>6}")
            print(f"{LABELS[variant]:<24} {name:<30} {simulate} {result['ssp_wall']:17.3f} "
                  f"{result['ssp_cpu']:6.3f} {result['ssp_wall'] / ours:6.2f} "
                  f"{result['peak_mib']:8.0f}", flush=True)
    print(f"load average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
