"""``orchestrate sweep SSP STUDY``: a parameter study, each run one co-simulation of the SSP
in a dask.distributed worker process, its path-following metrics one row of a Parquet table.

FMUs are not thread-safe and every pythonfmu FMU of a process shares one interpreter, so a
run has a process to itself: the embedded LocalCluster has one single-threaded worker
process per core, and a worker with more threads (an existing cluster's) still runs one
co-simulation at a time (RUN_LOCK). With ``scheduler`` the runs go to that cluster; its
workers open the SSP by the path given, so they must see the same file (same machine or a
shared file system) and have this package installed.

Output folder:
    sweep.json       the study, the SSP and its SHA-256, tool versions (--resume checks them)
    parts/*.parquet  one file per finished run, written as it finishes: a killed sweep keeps them
    runs.parquet     every row, ordered by run index (parts are merged into it at the end)
    histograms.png   the metrics' histograms; heatmap_<metric>.png for a two-parameter grid
"""

import contextlib
import hashlib
import io
import json
import math
import os
import sys
import threading
import time as clock
from pathlib import Path

import numpy as np

from .errors import OrchestrateError, one_line
from .study import read_study, run_id, sample_runs, varied_parameters

RUNS_FILE = "runs.parquet"
PARTS = "parts"
DESCRIPTION_FILE = "sweep.json"
STATUSES = ("ok", "diverged", "failed")
#: Causes of master.FmuFailed that, once the run has left its start time, mean the trajectory
#: reached values the FMUs or the master refuse: the system diverged (a result about it),
#: where "failed" is a run that could not be set up or an FMU that broke (fatal).
DIVERGENCE_CAUSES = ("discard", "error", "non-finite")
#: One co-simulation at a time per process, whatever the worker's thread count.
RUN_LOCK = threading.Lock()


# ------------------------------------------------------------------------------ one run (in a worker)
class TableWriter:
    """The master's result writer keeping a run's rows in memory, for its metrics."""

    def __init__(self, rows):
        self.capacity = rows
        self.columns = None
        self.rows_written = 0

    def start(self, columns, arrays):
        self.columns = ["time", *columns]
        self._views = [np.ctypeslib.as_array(array) for array in arrays]
        self._data = np.empty((self.capacity, len(self.columns)))

    def append(self, time):
        row = self._data[self.rows_written]
        row[0] = time
        row[1:] = np.concatenate(self._views)
        self.rows_written += 1

    def append_rows(self, rows):
        """Whole rows at once (time, then the values in ``start``'s order)."""
        self._data[self.rows_written:self.rows_written + len(rows)] = rows
        self.rows_written += len(rows)

    def data(self):
        return self._data[:self.rows_written]


def run_one(ssp, experiment, parameters):
    """Co-simulate ``ssp`` with ``parameters`` ({component.variable: value}) over
    ``experiment`` (see ``experiment_of``); the row of the run: status, error, time reached,
    wall time and the metrics kept. Never raises: a failure is the row's error."""
    from . import master
    from .plan import make_plan
    from .ssp_reader import open_system

    row = {"status": "failed", "error": None, "time_reached": None, "wall_time_s": None}
    started, plan = clock.perf_counter(), None
    # the FMUs' log lines (the master prints them to stderr) would interleave across runs
    # on the sweep's terminal; the one that ends a run is in its row's error
    with RUN_LOCK, contextlib.redirect_stderr(io.StringIO()):
        try:
            with open_system(ssp) as system:
                plan = make_plan(system, experiment["parameter_set"], None, experiment["stop_time"],
                                 experiment["step_size"], output_interval=experiment["output_interval"])
                bind_parameters(plan, parameters)
                writer = TableWriter(plan.steps // plan.record_every + 2)
                row["time_reached"] = master.simulate(plan, writer)
            row.update(run_metrics(plan, writer, experiment))
            row["status"] = "ok"
        except master.FmuFailed as error:
            row["error"], row["time_reached"] = one_line(error), error.time
            if (error.cause in DIVERGENCE_CAUSES and error.time is not None
                    and error.time > plan.start_time):
                row["status"] = "diverged"
        except Exception as error:  # noqa: BLE001 (any failure of a run is its row, not the sweep's end)
            row["error"] = f"{type(error).__name__}: {one_line(error)}"
    row["wall_time_s"] = clock.perf_counter() - started
    return row


def bind_parameters(plan, parameters):
    """The run's values replace the parameter set's for the same variables."""
    overridden = {tuple(name.split(".", 1)) for name in parameters}
    plan.parameter_values = [(c, v, value) for c, v, value in plan.parameter_values
                             if (c, v.name) not in overridden]
    for name, value in parameters.items():
        component, variable = name.split(".", 1)
        plan.parameter_values.append((component, plan.components[component].variables[variable], value))


def run_metrics(plan, writer, experiment):
    """The metrics kept, from the outputs of the run (an output's value, not the input it
    feeds: they are equal, and the output exists even when not connected)."""
    from .metrics import disturbance_estimates, path_following_metrics
    data = writer.data()
    outputs = {}
    for i, column in enumerate(writer.columns[1:], start=1):
        component, _, variable = column.partition(".")
        if plan.components[component].variables[variable].causality == "output":
            outputs[variable] = data[:, i]
    outputs |= {f"disturbance_estimate_{axis}": values
                for axis, values in disturbance_estimates(outputs).items()}
    try:
        metrics = path_following_metrics(data[:, 0], outputs, experiment["transient"],
                                         experiment["settling_band"])
    except KeyError as error:
        raise OrchestrateError(f"metrics: the run has no output {error}") from None
    return {name: metrics.get(name) for name in experiment["metrics"]}


# ------------------------------------------------------------------------------ the sweep (client)
def run_sweep(ssp, study, workers=None, scheduler=None, output=None, resume=False,
              max_runs=None, show_progress=None):
    """Run the study file ``study`` on ``ssp``; returns the path of runs.parquet.

    ``workers``: processes of the embedded LocalCluster (default: one per core);
    ``scheduler``: the address of an existing cluster's scheduler instead. ``resume`` skips
    the runs the output folder already has a row for (failed ones included: a failure is a
    result). ``max_runs`` runs at most that many of the missing runs, the rest is left for
    a resume. ``show_progress``: a progress bar (default: when stderr is a terminal)."""
    if workers is not None and scheduler is not None:
        raise OrchestrateError("--workers sizes the embedded cluster; an existing cluster (--scheduler) has its own")
    if workers is not None and workers < 1:
        raise OrchestrateError(f"--workers {workers}: need at least one worker")
    ssp, study_file = Path(ssp).resolve(), Path(study)
    study = read_study(study_file)
    runs, experiment, columns, system_name = prepare(ssp, study)
    output = Path(output) if output else Path("results") / "sweeps" / f"{study['name']}_{system_name}"
    description = {"study": study, "ssp": str(ssp), "ssp_sha256": file_digest(ssp),
                   "experiment": experiment, "runs": len(runs)}
    finished = start_output(output, description, resume)
    missing = [(k, run) for k, run in enumerate(runs) if run_id(run) not in finished]
    if max_runs is not None:
        missing = missing[:max_runs]
    if missing:
        execute(ssp, experiment, missing, columns, output, workers, scheduler,
                sys.stderr.isatty() if show_progress is None else show_progress)
    results = merge_parts(output, columns)
    summary_plots(results, study, output, f"{study['name']} on {system_name}")
    return results


def prepare(ssp, study):
    """(runs, experiment, row schema, system name): the study checked against the SSP
    here, so a bad study is refused before any worker starts."""
    from .metrics import TRANSIENT, SETTLING_BAND
    from .plan import make_plan
    from .ssp_reader import open_system
    with open_system(ssp) as system:
        plan = make_plan(system, study.get("parameter_set"), None, study["stop_time"],
                         study["step_size"], output_interval=study.get("output_interval"))
        varied = varied_parameters(study, system, plan)
        system_name = system.name
    experiment = {"parameter_set": study.get("parameter_set"), "stop_time": float(study["stop_time"]),
                  "step_size": float(study["step_size"]), "output_interval": study.get("output_interval"),
                  "transient": float(study.get("transient", TRANSIENT)),
                  "settling_band": float(study.get("settling_band", SETTLING_BAND))}
    if experiment["transient"] >= experiment["stop_time"]:
        raise OrchestrateError(f"study '{study['name']}': the transient ({experiment['transient']:g} s) "
                               f"must end before the stop time ({experiment['stop_time']:g} s)")
    known = metric_names()
    experiment["metrics"] = list(study.get("metrics", known))
    unknown = [name for name in experiment["metrics"] if name not in known]
    if unknown:
        raise OrchestrateError(f"study '{study['name']}': unknown metric {', '.join(unknown)} "
                               f"(orchestrate.metrics gives {', '.join(known)})")
    return sample_runs(study, varied), experiment, row_schema(varied, experiment["metrics"]), system_name


def metric_names():
    """The names orchestrate.metrics gives, the disturbance estimate errors included (asked
    of the module, so a metric added there is available here)."""
    from .metrics import path_following_metrics
    zeros = np.zeros(2)
    columns = {name: zeros for name in ("e_v", "e_h", "tau_q", "tau_r", "d_q", "d_r",
                                        "disturbance_estimate_q", "disturbance_estimate_r")}
    return list(path_following_metrics(np.array([0.0, 1.0]), columns, transient=0.0))


def row_schema(varied, metrics):
    import pyarrow as pa
    arrow_type = {float: pa.float64(), int: pa.int64(), bool: pa.bool_()}
    fields = [("run_index", pa.int64()), ("run_id", pa.string())]
    fields += [(p.name, arrow_type[p.value_type]) for p in varied]
    fields += [("status", pa.string()), ("error", pa.string()), ("time_reached", pa.float64()),
               ("wall_time_s", pa.float64())]
    fields += [(name, pa.bool_() if name == "converged" else pa.float64()) for name in metrics]
    return pa.schema(fields)


def file_digest(path):
    digest = hashlib.sha256()
    with open(path, "rb") as file:
        for block in iter(lambda: file.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def start_output(output, description, resume):
    """Make the output folder; the run ids it already has rows for (resume), after checking
    that they are of the same study and SSP."""
    described = output / DESCRIPTION_FILE
    if described.exists() and not resume:
        raise OrchestrateError(f"{output} already holds a sweep: --resume to complete it, or another --output")
    if described.exists():
        before = json.loads(described.read_text(encoding="utf-8"))
        for key, label in (("study", "study"), ("ssp_sha256", "SSP (its FMUs or parameter sets)"),
                           ("experiment", "experiment")):
            if before.get(key) != json.loads(json.dumps(description[key])):
                raise OrchestrateError(f"cannot resume {output}: its sweep had another {label}; "
                                       f"use another --output")
        return {row["run_id"] for row in read_rows(output)}
    (output / PARTS).mkdir(parents=True, exist_ok=True)
    from .results import tool_versions
    write_atomically(described, json.dumps({**description, "tool_versions": tool_versions()},
                                           indent=2) + "\n")
    return set()


def write_atomically(path, text):
    scratch = path.with_name(path.name + ".tmp")
    scratch.write_text(text, encoding="utf-8")
    os.replace(scratch, path)


def execute(ssp, experiment, missing, schema, output, workers, scheduler, show_progress):
    """Run ``missing`` ([(run index, parameters)]) on the cluster, each row written to its
    part file as it comes back."""
    from dask.distributed import as_completed
    with cluster_client(workers, scheduler) as client:
        futures = {}
        for index, parameters in missing:
            future = client.submit(run_one, str(ssp), experiment, parameters, pure=False)
            futures[future] = (index, parameters)
        progress = progress_bar(len(missing), show_progress)
        try:
            for future in as_completed(futures):
                index, parameters = futures.pop(future)
                try:
                    outcome = future.result()
                except Exception as error:  # noqa: BLE001 (a lost worker: the run's row says so)
                    outcome = {"status": "failed", "error": f"{type(error).__name__}: {one_line(error)}",
                               "time_reached": None, "wall_time_s": None}
                write_part(output, schema, {"run_index": index, "run_id": run_id(parameters),
                                            **parameters, **outcome})
                progress.update(1)
        finally:
            progress.close()
            client.cancel(list(futures))


class cluster_client:
    """A dask Client: of the cluster at ``scheduler``, or of a LocalCluster of ``workers``
    single-threaded processes started here and stopped on leaving."""

    def __init__(self, workers, scheduler):
        self.workers, self.scheduler, self.cluster = workers, scheduler, None

    def __enter__(self):
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError:
            raise OrchestrateError("orchestrate sweep needs dask.distributed: pip install 'auv-cosim[sweep]'") from None
        if self.scheduler is not None:
            try:
                self.client = Client(self.scheduler, timeout=30)
            except OSError as error:
                raise OrchestrateError(f"no dask scheduler at {self.scheduler}: {one_line(error)}") from None
            return self.client
        import logging
        self.cluster = LocalCluster(n_workers=self.workers or os.cpu_count(), threads_per_worker=1,
                                    processes=True, host="127.0.0.1",
                                    # the scheduler's HTTP server (health, metrics) on a free port:
                                    # the default 8787 may be another engineer's cluster
                                    dashboard_address="127.0.0.1:0",
                                    silence_logs=logging.ERROR)
        self.client = Client(self.cluster)
        return self.client

    def __exit__(self, *exception):
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def progress_bar(total, show):
    from tqdm import tqdm
    return tqdm(total=total, unit="run", disable=not show, file=sys.stderr, dynamic_ncols=True)


def write_part(output, schema, row):
    """One finished run's row as its own Parquet file, in place at once (written aside,
    then renamed): a part is either whole or absent."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    target = output / PARTS / f"run-{row['run_index']:06d}-{row['run_id']}.parquet"
    scratch = target.with_name(target.name + ".tmp")
    pq.write_table(pa.Table.from_pylist([row], schema=schema), scratch)
    os.replace(scratch, target)


def read_rows(output):
    """Every row the output folder has, runs.parquet and parts, one per run id."""
    import pyarrow.parquet as pq
    tables = [pq.read_table(path) for path in sorted((output / PARTS).glob("*.parquet"))]
    if (output / RUNS_FILE).exists():
        tables.insert(0, pq.read_table(output / RUNS_FILE))
    rows = {}
    for table in tables:
        for row in table.to_pylist():
            rows.setdefault(row["run_id"], row)
    return sorted(rows.values(), key=lambda row: row["run_index"])


def merge_parts(output, schema):
    """runs.parquet from the earlier rows and the parts, then the parts removed."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    parts = sorted((output / PARTS).glob("*.parquet"))
    target = output / RUNS_FILE
    scratch = target.with_name(target.name + ".tmp")
    pq.write_table(pa.Table.from_pylist(read_rows(output), schema=schema), scratch)
    os.replace(scratch, target)
    for part in parts:
        part.unlink()
    return target


def status_counts(rows):
    """{status: how many rows have it}, for every status in STATUSES' order."""
    return {status: sum(1 for row in rows if row["status"] == status) for status in STATUSES}


# ------------------------------------------------------------------------------ plots
def summary_plots(results, study, output, title):
    """histograms.png of every metric over the runs that finished; for a grid over two
    parameters, heatmap_<metric>.png on the grid (blank, with the status, where a run did
    not finish)."""
    import pyarrow.parquet as pq
    from matplotlib.ticker import MaxNLocator
    from .plots import pyplot, save
    table = pq.read_table(results).to_pylist()
    metrics = [name for name in pq.read_schema(results).names
               if name not in ("run_index", "run_id", "status", "error", "time_reached", "wall_time_s")
               and name not in study["parameters"]]
    ok = [row for row in table if row["status"] == "ok"]
    figures = []
    if ok and metrics:
        plt = pyplot()
        columns = min(3, len(metrics))
        rows = math.ceil(len(metrics) / columns)
        figure, axes = plt.subplots(rows, columns, figsize=(4.2 * columns, 3.0 * rows), squeeze=False)
        for axis, name in zip(axes.flat, metrics):
            values = np.array([row[name] for row in ok if row[name] is not None], dtype=float)
            axis.hist(values, bins=min(30, max(5, len(values) // 3)) if name != "converged" else [-0.5, 0.5, 1.5])
            axis.set_title(name + (f" ({len(ok) - len(values)} none)" if len(values) < len(ok) else ""), fontsize=9)
            if name == "converged":
                axis.set_xticks([0, 1], ["no", "yes"])
            else:  # few ticks: the values of a tight spread have many digits
                axis.xaxis.set_major_locator(MaxNLocator(4))
        for axis in list(axes.flat)[len(metrics):]:
            axis.set_visible(False)
        figure.suptitle(f"{title}: {len(ok)} runs" + "".join(
            f", {count} {status}" for status, count in status_counts(table).items()
            if status != "ok" and count))
        figure.tight_layout()
        figures.append(save(figure, output / "histograms.png"))
    names = list(study["parameters"])
    if study.get("sampling", {}).get("method", "grid") == "grid" and len(names) == 2:
        figures += heat_maps(table, names, metrics, output)
    return figures


def heat_maps(table, names, metrics, output):
    from .plots import pyplot, save
    plt = pyplot()
    xs = sorted({row[names[0]] for row in table})
    ys = sorted({row[names[1]] for row in table})
    figures = []
    for name in metrics:
        grid = np.full((len(ys), len(xs)), np.nan)
        unfinished = []
        for row in table:
            i, j = ys.index(row[names[1]]), xs.index(row[names[0]])
            if row["status"] != "ok":
                unfinished.append((i, j, row["status"]))
            elif row[name] is not None:
                grid[i, j] = float(row[name])
        figure, axis = plt.subplots(figsize=(6, 4.8))
        image = axis.imshow(grid, origin="lower", aspect="auto", cmap="viridis")
        if grid.size <= 100:  # the values themselves, where they still fit
            for (i, j), value in np.ndenumerate(grid):
                if np.isfinite(value):
                    axis.text(j, i, f"{value:.3g}", ha="center", va="center", fontsize=7, color="w")
        for i, j, status in unfinished:
            axis.text(j, i, status, ha="center", va="center", fontsize=7, color="0.4")
        axis.set_xticks(range(len(xs)), [f"{x:.3g}" for x in xs], rotation=45)
        axis.set_yticks(range(len(ys)), [f"{y:.3g}" for y in ys])
        axis.set_xlabel(names[0])
        axis.set_ylabel(names[1])
        axis.set_title(name)
        figure.colorbar(image, ax=axis)
        figure.tight_layout()
        figures.append(save(figure, output / f"heatmap_{name}.png"))
    return figures


# ------------------------------------------------------------------------------ command line
def add_sweep_command(subparsers):
    sweep = subparsers.add_parser("sweep", help="parameter study on dask.distributed: one "
                                  "co-simulation per run, metrics to Parquet")
    sweep.add_argument("ssp", help="the .ssp archive or SSD folder (workers open it by this path)")
    sweep.add_argument("study", help="the study file (TOML, see ssp/studies/)")
    sweep.add_argument("--workers", type=int, metavar="N",
                       help="processes of the embedded local cluster (default: one per core)")
    sweep.add_argument("--scheduler", metavar="ADDRESS",
                       help="run on this dask cluster instead, e.g. tcp://10.0.0.5:8786")
    sweep.add_argument("--output", metavar="DIR",
                       help="results folder (default: results/sweeps/<study>_<system>)")
    sweep.add_argument("--resume", action="store_true",
                       help="complete the sweep in DIR: run only the runs it has no row for")
    sweep.set_defaults(command=sweep_command)
    return sweep


def sweep_command(arguments):
    import pyarrow.parquet as pq
    started = clock.perf_counter()
    results = run_sweep(arguments.ssp, arguments.study, arguments.workers, arguments.scheduler,
                        arguments.output, arguments.resume)
    rows = pq.read_table(results).to_pylist()
    wall_time = clock.perf_counter() - started
    counts = status_counts(rows)
    lines = [f"runs        {len(rows)}: " + ", ".join(f"{count} {status}" for status, count in counts.items()
                                                   if count or status == "ok") + f" ({wall_time:.1f} s)"]
    if rows and "converged" in rows[0]:
        lines.append(f"converged   {sum(1 for row in rows if row['converged'])} of {counts['ok']}")
    for row in [row for row in rows if row["status"] != "ok"][:5]:
        lines.append(f"{row['status']:<12}run {row['run_index']}: {row['error']}")
    lines.append(f"results     {results}")
    figures = sorted(results.parent.glob("*.png"))
    if figures:
        lines.append(f"figures     {', '.join(str(f) for f in figures)}")
    print("\n".join(lines))
    return 0
