"""``orchestrate sweep``: a parameter study on dask.distributed (orchestrate.sweep)."""

import time as clock

from .. import apps
from ..errors import OrchestrateError
from ..sweep.runner import WORKER_WAIT, read_rows_of, run_sweep
from ..sweep.status import WORKER_LOSSES_COLUMN, status_counts
from .run import add_start_value_arguments, start_values_of
from ..sweep.study import DEFAULT_RUN_LIMIT


def add_arguments(sweep):
    """The arguments of ``orchestrate sweep``."""
    sweep.add_argument("ssp", help="the .ssp archive or SSD folder, or a shipped system's name (sent to the "
                                   "workers through the cluster)")
    sweep.add_argument("study", help="the study file (TOML or YAML), or a shipped study's name (orchestrate list)")
    sweep.add_argument("--workers", type=int, metavar="N",
                       help="processes of the embedded local cluster (default: one per core)")
    sweep.add_argument("--scheduler", metavar="ADDRESS",
                       help="run on this dask cluster instead, e.g. tcp://10.0.0.5:8786")
    sweep.add_argument("--output", metavar="DIR",
                       help="results folder (default: results/sweeps/<study>_<system>)")
    sweep.add_argument("--resume", action="store_true",
                       help="complete the sweep in DIR: run the runs it has no row for, and the failed ones again")
    sweep.add_argument("--max-runs", type=int, metavar="N",
                       help="run at most N of the runs the folder has no row for (--resume does the rest)")
    sweep.add_argument("--stop-time", type=float, metavar="S",
                       help="the runs' stop time instead of the study's (s)")
    sweep.add_argument("--run-limit", type=int, default=DEFAULT_RUN_LIMIT, metavar="N",
                       help=f"refuse a study of more than N runs (default {DEFAULT_RUN_LIMIT})")
    sweep.add_argument("--worker-wait", type=float, default=WORKER_WAIT, metavar="S",
                       help=f"end the sweep when the cluster has had no worker for S seconds (default "
                            f"{WORKER_WAIT:g}); --resume completes it")
    add_start_value_arguments(sweep)
    sweep.set_defaults(command=sweep_command)


def sweep_command(arguments):
    started = clock.perf_counter()
    results = run_sweep(apps.find_system(arguments.ssp), apps.find_study(arguments.study),
                        arguments.workers, arguments.scheduler,
                        arguments.output, arguments.resume, max_runs=arguments.max_runs,
                        run_limit=arguments.run_limit, stop_time=arguments.stop_time,
                        worker_wait=arguments.worker_wait,
                        start_values=start_values_of(arguments.set))
    rows = read_rows_of(results)
    wall_time = clock.perf_counter() - started
    counts = status_counts(rows)
    lines = [f"runs        {len(rows)}: " + ", ".join(f"{count} {status}" for status, count in counts.items()
                                                   if count or status == "ok") + f" ({wall_time:.1f} s)"]
    if rows and "converged" in rows[0]:
        lines.append(f"converged   {sum(1 for row in rows if row['converged'])} of {counts['ok']}")
    lines += [unfinished_line(row) for row in rows if row["status"] != "ok"][:5]
    lines.append(f"results     {results}")
    figures = sorted(results.parent.glob("*.png"))
    if figures:
        lines.append(f"figures     {', '.join(str(f) for f in figures)}")
    print("\n".join(lines))
    if counts["failed"]:
        lost = sum(1 for row in rows if row["status"] == "failed" and row.get(WORKER_LOSSES_COLUMN))
        raise OrchestrateError(f"{counts['failed']} of {len(rows)} runs failed"
                               + (f" ({lost} after losing their workers)" if lost else "")
                               + f": their errors are in {results}; --resume runs them again")
    return 0


def unfinished_line(row):
    """The summary line of a run that did not finish: where it left its model's region, or
    its error."""
    what = row["error"]
    if row.get("left_region_variable"):
        what = (f"{row['left_region_variable']} = {row['left_region_value']:.6g} is outside "
                f"{row['left_region_bound']} at t = {row['time_reached']:g} s")
    elif row.get("terminated_by"):
        what = f"FMU '{row['terminated_by']}' asked to terminate; the run ended at t = {row['time_reached']:g} s"
    return f"{row['status']:<12}run {row['run_index']}: {what}"
