"""The default scenario's speed in our master and in other engines, side by side (issue 7).

    python benchmarks/speed.py [--repeat N] [--only NAME,...]

Every configuration runs the default scenario (0 .. 600 s, h = 0.01 s, the SSP's first
parameter set) in a fresh Python process, N times (default 3); the table gives the medians
of the simulate phase's wall time and CPU time (instantiation to termination, as
``orchestrate run`` reports it, without reading the SSP), the real-time factor, the ratio of
the engine's wall time to ours (the compiled loop, same FMUs), and the process's peak
resident memory (ru_maxrss, which includes the interpreter and its imports).

Our runs keep every row (33 columns per point) in memory; "CSV" and "Parquet" rows write
the results file as well. Ecos and libcosim record nothing (no listener, no observer): they
do less than we do. The .ssp files are the ones ``orchestrate build`` writes:
build/ssp/auv_sp.ssp (Python FMUs), auv_sp_native.ssp (C, FMI 2.0), auv_sp_fmi3.ssp (C,
FMI 3.0). An engine that cannot run a variant is listed with the reason.

The machine is shared: wall times move with the load of other jobs (the load average is
printed), CPU times much less; both are medians of N runs.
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

REPOSITORY = Path(__file__).resolve().parent.parent
SSP_DIR = Path(os.environ.get("ORCHESTRATE_BUILD_DIR", REPOSITORY / "build")) / "ssp"
VARIANTS = {"python": "auv_sp.ssp", "fmi2": "auv_sp_native.ssp", "fmi3": "auv_sp_fmi3.ssp"}
LABELS = {"python": "Python FMUs (pythonfmu)", "fmi2": "native FMUs, FMI 2.0",
          "fmi3": "native FMUs, FMI 3.0"}
STOP_TIME, STEP = 600.0, 0.01
STEPS = round(STOP_TIME / STEP)
#: (engine, how it runs): one row per variant each
ENGINES = (("orchestrate", "compiled"), ("orchestrate", "python"), ("orchestrate", "compiled CSV"),
           ("orchestrate", "compiled Parquet"), ("Ecos", "Python API"), ("libcosim", "libcosimpy"),
           ("fmpy", "simulate_ssp"))


class MemoryWriter:
    """Keeps the rows in memory: the master's work without a results file."""
    columns = None

    def start(self, columns, arrays):
        import numpy as np
        self.columns, self.blocks, self._arrays = columns, [], [np.ctypeslib.as_array(a) for a in arrays]
        self._np = np

    def append_rows(self, rows):
        self.blocks.append(rows.copy())

    def append(self, time):
        self.blocks.append(self._np.concatenate([[time], *self._arrays])[None, :])

    def close(self):
        pass


# ------------------------------------------------------------------------------ one run (child)
def run_orchestrate(ssp, how):
    from orchestrate import master
    from orchestrate.plan import make_plan
    from orchestrate.results import ResultWriter
    from orchestrate.ssp_reader import open_system
    loop = "python" if how == "python" else "compiled"
    with open_system(ssp) as system, tempfile.TemporaryDirectory() as scratch:
        plan = make_plan(system)
        assert (plan.stop_time, plan.step_size) == (STOP_TIME, STEP), "not the default scenario"
        if how.endswith("CSV") or how.endswith("Parquet"):
            writer = ResultWriter(Path(scratch) / "results", "csv" if how.endswith("CSV") else "parquet")
        else:
            writer = MemoryWriter()
        started, cpu = clock.perf_counter(), clock.process_time()
        try:
            master.simulate(plan, writer, loop=loop)
        finally:
            writer.close()
        return clock.perf_counter() - started, clock.process_time() - cpu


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
    if engine == "orchestrate":
        wall, cpu = run_orchestrate(ssp, how)
    else:
        wall, cpu = {"Ecos": run_ecos, "libcosim": run_libcosim, "fmpy": run_fmpy}[engine](ssp)
    peak_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print(json.dumps({"wall": wall, "cpu": cpu, "peak_mib": peak_kib / 1024}))


# ------------------------------------------------------------------------------ the table (parent)
def measure(engine, how, variant, repeat):
    """Medians of ``repeat`` runs, or the reason it does not run."""
    runs = []
    for _ in range(repeat):
        result = subprocess.run([sys.executable, __file__, "--child", engine, how, variant],
                                capture_output=True, text=True, timeout=1800, cwd=REPOSITORY)
        if result.returncode != 0:
            lines = [line for line in (result.stderr or result.stdout).strip().splitlines() if line.strip()]
            reason = lines[-1] if lines else f"exit code {result.returncode}"
            return {"error": f"exit code {result.returncode}: {reason[:160]}"}
        runs.append(json.loads(result.stdout.strip().splitlines()[-1]))
    return {key: statistics.median(run[key] for run in runs) for key in runs[0]}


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
    header = f"{'FMUs':<24} {'engine':<30} {'wall s':>8} {'CPU s':>8} {'RTF':>8} {'x ours':>7} {'peak MiB':>9}"
    print(header)
    print("-" * len(header))
    for variant in variants:
        ours = None
        for engine, how in ENGINES:
            result = measure(engine, how, variant, arguments.repeat)
            name = f"{engine} ({how})"
            if "error" in result:
                print(f"{LABELS[variant]:<24} {name:<30} does not run: {result['error']}", flush=True)
                continue
            if ours is None:
                ours = result["wall"]
            print(f"{LABELS[variant]:<24} {name:<30} {result['wall']:8.3f} {result['cpu']:8.3f} "
                  f"{STOP_TIME / result['wall']:8.0f} {result['wall'] / ours:7.2f} "
                  f"{result['peak_mib']:9.0f}", flush=True)
    print(f"load average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
