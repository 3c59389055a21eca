"""Throughput of ``orchestrate sweep``: runs per second with 1 and 2 worker processes, side
by side (the goal: 2 workers >= 1.8 x one).

    python benchmarks/sweep_throughput.py [--runs 20] [--stop-time 300]

The same study (``--runs`` noise seeds of the SP system, native FMUs when they build) runs on a
LocalCluster of each size. The cluster is started before the clock starts and warmed up by
one run per worker (imports, first FMU load). Two rates: of the whole sweep (reading the
study, the runs, merging the parts, the summary plots) and of its runs phase alone (first
submit to last row written), where the workers are what counts. On a shared machine the
figures move with the other users' load (printed): a run that takes longer in a worker with
2 workers than with 1 means the cores were shared; "workers busy" says how much of the runs
phase went to co-simulating, the sweep's own overhead being the rest.

Two more columns tell the work from the waiting: the workers' CPU time per run (from their
processes, psutil) and the share of the machine's CPU time the hypervisor stole over the
runs phase (/proc/stat's "steal": this machine is a VM whose vCPUs wait while the host runs
other guests). The last line gives the speed-up two fully available cores would give at the
measured CPU cost per run.
"""

import argparse
import logging
import os
import tempfile
import time as clock
from pathlib import Path

from auv_cosim.build import build_python_fmus
from auv_cosim.native_build import build_native_fmu
from auv_cosim.systems import needed_models, write_auv_ssp
from orchestrate.errors import OrchestrateError
from orchestrate.sweep import runner as sweep

STUDY = """
description = "throughput: {runs} noise seeds"
stop_time = {stop_time}
step_size = 0.01
transient = {transient}
metrics = ["rms_e_v", "rms_e_h", "converged"]

[sampling]
method = "random"
runs = {runs}
seed = {seed}

[parameters]
"plant.noise_seed" = {{ seeds_from = {first_seed} }}
"""


def sp_system(folder, python_fmus=False):
    """The SP system's SSP with native FMUs (built here), else (or if asked) the Python ones."""
    models = needed_models("auv_sp")
    try:
        if python_fmus:
            raise OrchestrateError("the Python FMUs were asked for")
        fmus = {name: build_native_fmu(name, 2, folder) for name in models}
        kind = "native FMI 2.0"
    except OrchestrateError:
        fmus = build_python_fmus(folder, names=models)
        kind = "Python (pythonfmu)"
    return write_auv_ssp("auv_sp", fmus, folder / "auv_sp.ssp"), kind


def write_study(folder, name, runs, stop_time, first_seed):
    path = folder / f"{name}.toml"
    path.write_text(STUDY.format(runs=runs, stop_time=stop_time, transient=stop_time / 2,
                                 seed=first_seed, first_seed=first_seed), encoding="utf-8")
    return path


def machine_cpu_ticks():
    """(stolen, all) clock ticks of the machine's CPUs so far, from /proc/stat: "steal" is
    the time the hypervisor ran something else while this machine had work (None: not Linux)."""
    try:
        with open("/proc/stat") as stat:
            fields = [int(value) for value in stat.readline().split()[1:]]
    except OSError:
        return None
    return fields[7], sum(fields[:8])  # user nice system idle iowait irq softirq steal


def workers_cpu_seconds():
    """CPU time so far of this process's descendants: the cluster's nannies and workers."""
    import psutil
    total = 0.0
    for process in psutil.Process().children(recursive=True):
        try:
            times = process.cpu_times()
            total += times.user + times.system
        except psutil.Error:
            pass
    return total


def timed_runs_phase(execute, phases):
    """``execute`` (sweep.execute), its (wall time, CPU time of the workers, share of the
    machine's CPU time stolen) appended to ``phases``."""
    def timed(*arguments):
        ticks, cpu, started = machine_cpu_ticks(), workers_cpu_seconds(), clock.perf_counter()
        execute(*arguments)
        wall, cpu, now = clock.perf_counter() - started, workers_cpu_seconds() - cpu, machine_cpu_ticks()
        stolen = None if ticks is None else (now[0] - ticks[0]) / max(1, now[1] - ticks[1])
        phases.append((wall, cpu, stolen))
    return timed


def runs_per_second(ssp, folder, workers, runs, stop_time):
    """(runs/s of the whole sweep, runs/s of its runs phase, mean wall time of a run in its
    worker, the workers' CPU time per run, the share of CPU time stolen) on a cluster of
    ``workers``. A run that takes longer with more workers for the same CPU time waited for
    a core: other processes, or the hypervisor (stolen time)."""
    import pyarrow.parquet as pq
    from dask.distributed import Client, LocalCluster
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR) as cluster, \
            Client(cluster) as client:
        client.wait_for_workers(workers)
        warm_up = write_study(folder, f"warm_up_{workers}", workers, stop_time, 10_000)
        sweep.run_sweep(ssp, warm_up, scheduler=cluster.scheduler_address,
                        output=folder / f"warm_up_{workers}", show_progress=False)
        study = write_study(folder, f"measured_{workers}", runs, stop_time, 1)
        phases, execute = [], sweep.execute
        sweep.execute = timed_runs_phase(execute, phases)
        started = clock.perf_counter()
        try:
            results = sweep.run_sweep(ssp, study, scheduler=cluster.scheduler_address,
                                      output=folder / f"measured_{workers}", show_progress=False)
        finally:
            sweep.execute = execute
        whole = clock.perf_counter() - started
        run_times = pq.read_table(results, columns=["wall_time_s"])["wall_time_s"].to_pylist()
        wall, cpu, stolen = phases[-1]
        return runs / whole, runs / wall, sum(run_times) / len(run_times), cpu / runs, stolen


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=20)
    parser.add_argument("--stop-time", type=float, default=300.0, help="s, of each run")
    parser.add_argument("--python-fmus", action="store_true",
                        help="the pythonfmu FMUs (longer runs, less per-run overhead) instead of the native ones")
    arguments = parser.parse_args()
    load_before, started = os.getloadavg()[0], clock.time()
    with tempfile.TemporaryDirectory(prefix="sweep_throughput_") as scratch:
        folder = Path(scratch)
        ssp, kind = sp_system(folder, arguments.python_fmus)
        rates = {workers: runs_per_second(ssp, folder, workers, arguments.runs, arguments.stop_time)
                 for workers in (1, 2)}
    print(f"sweep throughput: {arguments.runs} runs of {arguments.stop_time:g} s (h = 0.01 s), "
          f"SP system, {kind} FMUs; {clock.strftime('%Y-%m-%d %H:%M UTC', clock.gmtime(started))}, "
          f"{os.cpu_count()} cores, load average before "
          f"{load_before:.2f}, after {os.getloadavg()[0]:.2f}")
    # workers busy: the share of the runs phase the workers spent co-simulating; below 100 %
    # is the sweep's own overhead (scheduling, rows to Parquet), whatever the machine's load.
    # CPU s per run: the workers' processes' CPU time over the runs phase, per run; the same
    # with 2 workers as with 1 means the work scaled, and a longer wall time is waiting.
    print(f"{'workers':>8} {'sweep runs/s':>13} {'speed-up':>9} {'runs phase runs/s':>18} "
          f"{'speed-up':>9} {'s per run in a worker':>22} {'workers busy':>13} "
          f"{'CPU s per run':>14} {'CPU stolen':>11}")
    for workers, (whole, runs_phase, run_time, cpu, stolen) in rates.items():
        stolen_text = "n/a" if stolen is None else f"{100 * stolen:.0f}%"
        print(f"{workers:>8} {whole:>13.3f} {whole / rates[1][0]:>8.2f}x "
              f"{runs_phase:>18.3f} {runs_phase / rates[1][1]:>8.2f}x {run_time:>22.3f} "
              f"{100 * runs_phase * run_time / workers:>12.0f}% {cpu:>14.3f} {stolen_text:>11}")
    met = rates[2][1] >= 1.8 * rates[1][1]
    print(f"goal, runs phase: 2 workers >= 1.8x one: {'met' if met else 'not met'}")
    cpu_scaling = rates[1][3] / rates[2][3]
    print(f"work per run, 2 workers against 1: {1 / cpu_scaling:.2f}x the CPU time; at that cost "
          f"two fully available cores would give {2 * cpu_scaling:.2f}x one worker's runs/s")


if __name__ == "__main__":  # the workers are spawned processes: they must not run this again
    main()
