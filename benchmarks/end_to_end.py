"""What the user waits for: the whole commands, each a process of its own, side by side.

    python benchmarks/end_to_end.py [--repeat 3] [--sweep-runs 20] [--monte-carlo RUNS]
                                    [--output docs/performance.md]

Each round runs every configuration once, in turn, as a fresh process (``orchestrate`` as
the user types it, in a scratch folder): ``orchestrate --help``; ``orchestrate run`` of the
default system (Python FMUs) with its CSV and figures, and with ``--no-plot``; the same for
the native system, and the native system with ``--format parquet --no-plot``; a sweep of
``--sweep-runs`` noise seeds of the native system (600 s each) on the embedded cluster.
Medians over the rounds (a first round, not counted, builds what is missing and writes the
bytecode: a pip-installed package has its bytecode compiled; here it is cached under the
build folder). Beside them, measured in this process in the same run: the simulate phase of
the Python FMUs and of the pythonfmu null pair (python_fmu_floor.py: two FMUs of the same
interface that compute nothing), the CSV writer per value against ``repr``, and the sweep's
fixed cost (cluster start to first result) and per-run overhead outside the co-simulation
(from its rows: wall_time_s - simulate_s). With ``--monte-carlo RUNS``, one sweep of that
many runs of ssp/studies/monte_carlo.toml on the native system, timed whole.

The table goes to ``--output`` (docs/performance.md) with the date, the machine and its load
average before and after, and to stdout; the project's targets for them are checked beside it.
"""

import argparse
import ctypes
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

import python_fmu_floor as floor
from printed import kept_sections, machine
from orchestrate.paths import build_dir, ssp_dir
from orchestrate.results import CsvWriter

REPOSITORY = Path(__file__).resolve().parent.parent
STUDIES = REPOSITORY / "ssp" / "studies"

SWEEP_STUDY = """
description = "end-to-end benchmark: {runs} noise seeds, 600 s each"
stop_time = 600.0
step_size = 0.01
transient = 200.0
metrics = ["rms_e_v", "rms_e_h", "converged"]

[sampling]
method = "random"
runs = {runs}
seed = 17

[parameters]
"plant.noise_seed" = {{ seeds_from = 1 }}
"""

#: Runs ``orchestrate sweep`` in this process, noting when the cluster is asked to start
#: and when the first row comes back (the sweep's fixed cost).
SWEEP_DRIVER = textwrap.dedent("""
    import json, sys, time
    from orchestrate.cli import main
    from orchestrate.sweep import runner
    marks = {}
    enter, write_part = runner.cluster_client.__enter__, runner.write_part
    def timed_enter(self):
        marks.setdefault("cluster_start", time.perf_counter())
        return enter(self)
    def timed_write_part(*arguments):
        marks.setdefault("first_result", time.perf_counter())
        return write_part(*arguments)
    runner.cluster_client.__enter__, runner.write_part = timed_enter, timed_write_part
    code = main(sys.argv[1:])
    print("MARKS " + json.dumps(marks))
    sys.exit(code)
""")


def orchestrate_command():
    script = Path(sys.executable).parent / "orchestrate"
    return [str(script)] if script.is_file() else [sys.executable, "-m", "orchestrate.cli"]


def environment():
    """The processes' environment: bytecode cached (under the build folder), as an installed
    package has it; nothing else changed."""
    env = dict(os.environ, PYTHONPYCACHEPREFIX=str(build_dir() / "pycache"))
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    return env


def timed(command, cwd):
    """(wall s, CPU s of the process and its children, stdout) of one process; a
    ``{fresh}`` in ``command`` is a new folder under ``cwd`` each time."""
    command = [part.replace("{fresh}", tempfile.mkdtemp(dir=cwd)) for part in command]
    before = os.times()
    started = time.perf_counter()
    completed = subprocess.run(command, cwd=cwd, env=environment(), capture_output=True, text=True,
                               timeout=1800)
    wall = time.perf_counter() - started
    after = os.times()
    if completed.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} failed ({completed.returncode}):\n{completed.stderr[-2000:]}")
    cpu = (after.children_user - before.children_user) + (after.children_system - before.children_system)
    return wall, cpu, completed.stdout


def simulate_wall(stdout):
    """The run's own co-simulation time, from its summary line ``wall time   X s``."""
    return float(re.search(r"wall time\s+([0-9.]+) s", stdout).group(1))


def configurations(scratch, sweep_runs):
    python_ssp, native_ssp = ssp_dir() / "auv_sp.ssp", ssp_dir() / "auv_sp_native.ssp"
    study = scratch / "sweep.toml"
    study.write_text(SWEEP_STUDY.format(runs=sweep_runs), encoding="utf-8")
    run = [*orchestrate_command(), "run", "--output", "{fresh}/results"]  # a results folder is not reused
    return {
        "orchestrate --help": [*orchestrate_command(), "--help"],
        "run, Python FMUs (default system): CSV + figures": [*run],
        "run, Python FMUs: CSV, --no-plot": [*run, str(python_ssp), "--no-plot"],
        "run, native FMI 2.0: CSV + figures": [*run, str(native_ssp)],
        "run, native: CSV, --no-plot": [*run, str(native_ssp), "--no-plot"],
        "run, native: Parquet, --no-plot": [*run, str(native_ssp), "--format", "parquet", "--no-plot"],
        f"sweep, native: {sweep_runs} runs of 600 s, 2 workers": [
            sys.executable, "-c", SWEEP_DRIVER, "sweep", str(native_ssp), str(study), "--output", "{fresh}/sweep"],
    }


def default_columns():
    """The results columns of the default scenario (time and every recorded variable), from its plan."""
    from orchestrate.api import planned
    with planned(ssp_dir() / "auv_sp_native.ssp") as plan:
        return 1 + sum(len(component.recorded) for component in plan.components.values())


def csv_cost(repeat, columns):
    """(us per value by the CSV writer, us per value by repr, whether every value read back
    exactly): 60001 rows x ``columns`` columns of doubles like a run's, written to a file."""
    rng = np.random.default_rng(17)
    variables = columns - 1
    rows = np.column_stack([np.arange(60001) * 0.01,
                            np.cumsum(rng.standard_normal((60001, variables)), axis=0) * 1e-3])
    with tempfile.TemporaryDirectory() as scratch:
        path = Path(scratch) / "results.csv"
        ours, theirs = [], []
        for _ in range(repeat):
            writer = CsvWriter(path)
            started = time.perf_counter()
            writer.start([f"c.v{i}" for i in range(variables)], [(ctypes.c_double * variables)()])
            writer.append_rows(rows)
            writer.close()
            ours.append(time.perf_counter() - started)
            started = time.perf_counter()
            with open(Path(scratch) / "repr.csv", "w") as file:
                file.write("".join(",".join(map(repr, row)) + "\n" for row in rows.tolist()))
            theirs.append(time.perf_counter() - started)
        back = np.loadtxt(path, delimiter=",", skiprows=1)
        exact = back.view(np.uint64).tolist() == rows.view(np.uint64).tolist()
    values = rows.size
    return 1e6 * statistics.median(ours) / values, 1e6 * statistics.median(theirs) / values, exact


def monte_carlo(runs, scratch):
    study = (STUDIES / "monte_carlo.toml").read_text(encoding="utf-8")
    study = re.sub(r"^runs = \d+", f"runs = {runs}", study, flags=re.M)
    path = scratch / "monte_carlo.toml"
    path.write_text(study, encoding="utf-8")
    wall, _, stdout = timed([sys.executable, "-c", SWEEP_DRIVER, "sweep", str(ssp_dir() / "auv_sp_native.ssp"),
                             str(path), "--output", "{fresh}/monte_carlo"], scratch)
    return wall, stdout


def main():
    options = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    options.add_argument("--repeat", type=int, default=3)
    options.add_argument("--sweep-runs", type=int, default=20)
    options.add_argument("--monte-carlo", type=int, metavar="RUNS")
    options.add_argument("--output", type=Path, default=REPOSITORY / "docs" / "performance.md")
    arguments = options.parse_args()
    started_at, load_before = time.gmtime(), os.getloadavg()
    with tempfile.TemporaryDirectory() as folder:
        scratch = Path(folder)
        commands = configurations(scratch, arguments.sweep_runs)
        for command in commands.values():  # warm-up: build what is missing, write bytecode
            timed(command, scratch)
        (scratch / "null").mkdir()
        null_system = floor.null_system(scratch / "null")
        results = {label: [] for label in commands}
        floors, pythons = [], []
        for _ in range(arguments.repeat):
            for label, command in commands.items():
                results[label].append(timed(command, scratch))
            floors.append(floor.run_time(null_system, 600.0, "jacobi")[:2])
            pythons.append(floor.run_time(ssp_dir() / "auv_sp.ssp", 600.0, "default")[:2])
        sweep = sweep_figures(next(runs for label, runs in results.items() if label.startswith("sweep")))
        csv_us, repr_us, exact = csv_cost(arguments.repeat, default_columns())
        mc = monte_carlo(arguments.monte_carlo, scratch) if arguments.monte_carlo else None
    load_after = os.getloadavg()
    report = render(arguments, results, floors, pythons, (csv_us, repr_us, exact), sweep, mc,
                    started_at, load_before, load_after)
    print(report)
    arguments.output.write_text(report + kept_sections(arguments.output), encoding="utf-8")


def median(values):
    return statistics.median(values)


def sweep_figures(runs):
    """(fixed cost s: cluster start to first result, median per-run overhead s outside the
    co-simulation, median co-simulation s of a run) over the sweep rounds."""
    fixed, rows = [], []
    for _, _, stdout in runs:
        marks = json.loads(re.search(r"^MARKS (.*)$", stdout, re.M).group(1))
        fixed.append(marks["first_result"] - marks["cluster_start"])
        results = re.search(r"^results\s+(\S+)$", stdout, re.M).group(1)
        rows += pq.read_table(results, columns=["wall_time_s", "simulate_s"]).to_pylist()
    return (median(fixed), median(r["wall_time_s"] - r["simulate_s"] for r in rows),
            median(r["simulate_s"] for r in rows))


def render(arguments, results, floors, pythons, csv, sweep, mc, started_at, load_before, load_after):
    lines = ["# Performance: the user's commands, end to end", "",
             "Written by `python benchmarks/end_to_end.py`; do not edit by hand.", "",
             f"Measured {time.strftime('%Y-%m-%d %H:%M UTC', started_at)} on {machine()}; load average "
             f"{load_before[0]:.2f} before, {load_after[0]:.2f} after (1 min; the machine is shared). "
             f"Medians of {arguments.repeat} rounds, each running every configuration once, in turn, as a "
             "fresh process (`orchestrate ...` in a scratch folder, bytecode cached as an installed "
             f"package has it). The default scenario: 600 s at h = 0.01 s, 60001 rows of {default_columns()} columns.", "",
             "| command | process wall s | process CPU s | its co-simulation s |", "|---|---:|---:|---:|"]
    walls = {}
    for label, runs in results.items():
        wall, cpu = median(r[0] for r in runs), median(r[1] for r in runs)
        walls[label] = wall
        inner = ""
        if label.startswith("run"):
            inner = f"{median(simulate_wall(r[2]) for r in runs):.2f}"
        lines.append(f"| {label} | {wall:.2f} | {cpu:.2f} | {inner} |")
    floor_wall, floor_cpu = median(f[0] for f in floors), median(f[1] for f in floors)
    python_wall, python_cpu = median(p[0] for p in pythons), median(p[1] for p in pythons)
    csv_us, repr_us, exact = csv
    fixed, overhead, per_run = sweep
    lines += ["", "In this process, the same rounds (simulate phase: `master.simulate`, rows discarded):", "",
              "| measured | value |", "|---|---:|",
              f"| Python AUV FMUs, simulate phase | {python_wall:.2f} s wall, {python_cpu:.2f} s CPU, "
              f"{1e6 * python_cpu / 60000:.1f} us per step |",
              f"| pythonfmu null pair (computes nothing), simulate phase | {floor_wall:.2f} s wall, "
              f"{floor_cpu:.2f} s CPU, {1e6 * floor_cpu / 60000:.1f} us per step |",
              f"| Python AUV FMUs / null pair (CPU) | {python_cpu / floor_cpu:.2f} x |",
              f"| CSV writer, per value ({default_columns()} columns x 60001 rows, to a file) | {1e3 * csv_us:.0f} ns "
              f"(repr: {1e3 * repr_us:.0f} ns, {repr_us / csv_us:.1f} x); every value read back "
              f"{'exactly' if exact else 'NOT exactly'} |",
              f"| sweep: cluster start to first result (fixed cost) | {fixed:.2f} s |",
              f"| sweep: per-run overhead outside the co-simulation (median of the rows) | "
              f"{1e3 * overhead:.1f} ms, beside {per_run:.3f} s of co-simulation |"]
    if mc is not None:
        lines.append(f"| Monte Carlo, {arguments.monte_carlo} runs of 600 s (monte_carlo.toml, native), "
                     f"one sweep | {mc[0]:.0f} s |")
    python_default = walls["run, Python FMUs (default system): CSV + figures"]
    python_inner = median(simulate_wall(r[2]) for r in results["run, Python FMUs (default system): CSV + figures"])
    checks = [
        ("native run with CSV and figures <= 1.5 s", walls["run, native FMI 2.0: CSV + figures"], 1.5),
        ("native run, Parquet, no figures <= 0.8 s", walls["run, native: Parquet, --no-plot"], 0.8),
        ("Python FMUs' default run <= its co-simulation + 1.5 s", python_default - python_inner, 1.5),
        ("Python FMUs' simulate phase <= 2 x the null pair (CPU)", python_cpu / floor_cpu, 2.0),
        ("CSV <= 0.15 us per value", csv_us, 0.15),
        ("sweep fixed cost <= 3 s", fixed, 3.0),
    ]
    if mc is not None:
        checks.append((f"{arguments.monte_carlo}-run Monte Carlo < 240 s", mc[0], 240.0))
    lines += ["", "Targets (the project's, for these commands on this machine):", ""]
    for label, value, bound in checks:
        lines.append(f"- {label}: {value:.2f}, {'met' if value <= bound else 'NOT met'}")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
