"""``orchestrate sweep SSP STUDY``: a parameter study, each run one co-simulation of the SSP
in a dask.distributed worker process, its metrics (the application's, orchestrate.apps) one
row of a Parquet table.

FMUs are not thread-safe and every pythonfmu FMU of a process shares one interpreter, so a
run has a process to itself: the embedded LocalCluster has one single-threaded worker
process per core (forked where the platform can, so it starts with this process's imports
in well under a second), and a worker with more threads (an existing cluster's) still runs
one co-simulation at a time (RUN_LOCK). With ``scheduler`` the runs go to that cluster,
whose workers need this package installed and nothing else: the SSP travels to them through
the cluster (an ``Archive``: its bytes and SHA-256). The bytes are kept by the scheduler (a
dask Variable, ``ArchiveOnScheduler``), not by a worker, so they outlive every worker: a
worker that has no copy (a new one, or one started again) fetches them when its first run
comes, checks the hash, writes and extracts the archive once into its own temporary folder,
reads the SSD once, extracts each FMU once and makes the plan of the experiment once
(``WorkerSystem``); a run then only binds its parameters and co-simulates.

A worker that dies (killed, out of memory, a crashing FMU) loses only the runs it was
running: the scheduler gives each to another worker, at most ``WORKER_LOSSES_PER_RUN``
times on the embedded cluster (an existing cluster's scheduler has its own limit,
distributed.scheduler.allowed-failures), and the row records how many workers died under
it (``worker_losses``); a run that lost all its tries is a failed row. A cluster left
without any worker for ``worker_wait`` seconds ends the sweep with an error: the runs
that finished are kept, and ``--resume`` runs the rest, and the failed ones again.

Output folder:
    sweep.json       the study, the SSP and its SHA-256, tool versions (--resume checks them)
    parts/*.parquet  one file per finished run, written as it finishes: a killed sweep keeps them
    runs.parquet     every row, ordered by run index (parts are merged into it at the end)
    histograms.png   the metrics' histograms; heatmap_<metric>.png for a two-parameter grid
"""

import contextlib
import dataclasses
import hashlib
import io
import itertools
import json
import math
import multiprocessing
import os
import sys
import threading
import time as clock
import weakref
import zipfile
from pathlib import Path

from .. import api, apps
from ..extraction import ExtractionBudget, extract_archive
from ..folder_claims import claimed_folder
from ..errors import OrchestrateError, one_line, require_modules, warn
from ..fmi.values import checked_value
from ..interrupts import Interrupted
from ..fmi.variables import variable_unit
from ..master.instances import UnpackedFmus
from ..master.plan import make_plan, split_name
from ..overwrite import check_target, replacing, write_text
from ..paths import path_component
from ..plotting import import_in_background
from ..results import tool_versions
from ..results.files import checked_table
from ..scratch import make_scratch, remove_scratch
from ..ssp.reader import inspected, open_system, read_ssd
from ..ssp.schema import SSD_NAME
from .summary_plots import summary_plots
from .status import REGION_COLUMNS, TERMINATED_COLUMN, WORKER_LOSSES_COLUMN, region_columns
from .study import DEFAULT_RUN_LIMIT, metric_option_keys, read_study, run_id, sample_runs, varied_parameters
from .column_units import unit_metadata

RUNS_FILE = "runs.parquet"
#: What a sweep imports beyond the base install (pyproject.toml's extra "sweep"; yaml only
#: for a YAML study, asked for when one is read)
SWEEP_MODULES = ("dask.distributed", "pyarrow.parquet", "tqdm")
PARTS = "parts"
DESCRIPTION_FILE = "sweep.json"
#: One co-simulation at a time per process, whatever the worker's thread count.
RUN_LOCK = threading.Lock()
#: Runs submitted ahead per worker thread: enough to keep every worker busy.
IN_FLIGHT_PER_THREAD = 2
#: The archives a worker process holds ready ({SHA-256: WorkerSystem}), the latest few.
WORKER_SYSTEMS = {}
KEPT_SYSTEMS = 4
#: Held while a copy is looked up or made, and while one is dropped: a copy being made when
#: its sweep ends is dropped, not left behind.
SYSTEMS_LOCK = threading.Lock()
#: The sweeps (their ArchiveOnScheduler variables) that ended: no copy is made for them again.
ENDED_SWEEPS = set()
#: How many times a run is given to another worker after its worker died (the embedded
#: cluster's scheduler limit): a run that kills every worker it runs on cannot take them all.
WORKER_LOSSES_PER_RUN = 2
#: How long (s) a sweep waits by default for a worker when its cluster has none.
WORKER_WAIT = 60.0
#: How often (s) the client looks at the cluster while no run ends.
POLL_INTERVAL = 1.0


# ------------------------------------------------------------------------------ the archive
@dataclasses.dataclass(frozen=True)
class Archive:
    """An SSP as bytes (a folder zipped), named by its SHA-256: what the workers get."""
    name: str
    digest: str
    data: bytes

    @classmethod
    def of(cls, ssp):
        ssp = Path(ssp)
        data = ssp.read_bytes() if ssp.is_file() else zipped_folder(ssp)
        return cls(ssp.name, hashlib.sha256(data).hexdigest(), data)


@dataclasses.dataclass(frozen=True)
class ArchiveOnScheduler:
    """An Archive whose bytes the scheduler keeps (a dask Variable of this name), sent with
    each run as its name and SHA-256 only: a worker without a copy fetches the bytes
    (``fetch``), whichever worker it is and whenever it started."""
    name: str
    digest: str
    variable: str

    @classmethod
    def put(cls, client, archive):
        from dask.distributed import Variable
        variable = f"orchestrate-archive-{archive.digest[:16]}-{os.urandom(6).hex()}"  # one per sweep
        shared = cls(archive.name, archive.digest, variable)
        Variable(shared.variable, client=client).set(archive.data)
        return shared

    def fetch(self):
        """The Archive (in a worker's task: the bytes asked of the scheduler)."""
        from dask.distributed import Variable
        return Archive(self.name, self.digest, Variable(self.variable).get(timeout=120))

    def delete(self, client):
        from dask.distributed import Variable
        Variable(self.variable, client=client).delete()


def zipped_folder(folder):
    """The files under ``folder`` as the bytes of a zip archive (an SSD folder sent as an SSP)."""
    if not (folder / SSD_NAME).is_file():
        raise OrchestrateError(f"{folder}: no such SSP archive or folder with {SSD_NAME}")
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
        for path in sorted(folder.rglob("*")):
            if path.is_file():
                archive.write(path, path.relative_to(folder).as_posix())
    return buffer.getvalue()


class WorkerSystem:
    """A worker's copy of an Archive, made once: the hash checked, the archive written and
    extracted into a folder of this process's temporary folder (removed when the sweep ends,
    ``drop_worker_system``, or the copy is dropped for a newer one), its SSD read; its FMUs
    are extracted at the first run (UnpackedFmus) and each experiment's plan is made once
    (``plan`` gives a copy)."""

    def __init__(self, archive):
        if hashlib.sha256(archive.data).hexdigest() != archive.digest:
            raise OrchestrateError(f"{archive.name}: the archive this worker received does not match "
                                   f"its SHA-256 {archive.digest[:16]}...")
        self.folder = make_scratch("sweep")
        self.remove = weakref.finalize(self, remove_scratch, self.folder)  # now, or when dropped
        packed = self.folder / "archive.ssp"  # the name is for messages: a folder's may be "system"
        packed.write_bytes(archive.data)
        root, budget = self.folder / "system", ExtractionBudget()
        extract_archive(packed, root, budget, label=archive.name, kind="SSP archive")
        # checked as open_system checks an archive: the FMUs against the same budget
        self.system = inspected(read_ssd(root / SSD_NAME, root, label=archive.name), budget,
                                f"{archive.name}!")
        self.unpacked = UnpackedFmus(self.folder / "fmus")
        self.plans = {}

    def plan(self, experiment):
        """A plan of ``experiment`` whose parameter values may be rebound (bind_parameters)."""
        key = json.dumps(experiment, sort_keys=True)
        if key not in self.plans:
            self.plans[key] = make_plan(self.system, experiment["parameter_set"], None,
                                        experiment["stop_time"], experiment["step_size"],
                                        output_interval=experiment["output_interval"],
                                        start_values=experiment.get("start_values"))
        plan = self.plans[key]
        return dataclasses.replace(plan, parameter_values=list(plan.parameter_values))


def worker_system(archive):
    """This process's WorkerSystem of ``archive`` (an Archive, an ArchiveOnScheduler, fetched
    only if this process has no copy yet, or an SSP's path)."""
    sweep = archive.variable if isinstance(archive, ArchiveOnScheduler) else None
    if sweep is not None:
        with SYSTEMS_LOCK:
            check_sweep_goes_on(sweep, archive.name)
            if archive.digest in WORKER_SYSTEMS:
                return WORKER_SYSTEMS[archive.digest]
        # outside the lock: the fetch needs the worker's event loop, where drop_worker_system runs
        archive = archive.fetch()
    if not isinstance(archive, Archive):
        archive = Archive.of(archive)
    with SYSTEMS_LOCK:
        check_sweep_goes_on(sweep, archive.name)
        if archive.digest not in WORKER_SYSTEMS:
            while len(WORKER_SYSTEMS) >= KEPT_SYSTEMS:
                WORKER_SYSTEMS.pop(next(iter(WORKER_SYSTEMS)))
            WORKER_SYSTEMS[archive.digest] = WorkerSystem(archive)
        return WORKER_SYSTEMS[archive.digest]


def check_sweep_goes_on(sweep, name):
    """Refuse a run of a sweep that has ended here (a run it cancelled that started anyway)."""
    if sweep in ENDED_SWEEPS:
        raise OrchestrateError(f"{name}: the sweep that sent it has ended")


def drop_worker_system(shared):
    """Remove this process's copy of the ArchiveOnScheduler ``shared`` and its scratch
    folder, and make none again for its sweep (run on every worker when that sweep ends: a
    run it cancelled may still start here)."""
    with SYSTEMS_LOCK:
        ENDED_SWEEPS.add(shared.variable)
        copy = WORKER_SYSTEMS.pop(shared.digest, None)
    if copy is not None:
        copy.remove()


# ------------------------------------------------------------------------------ one run (in a worker)
def run_one(archive, experiment, parameters):
    """Co-simulate ``archive`` (see ``worker_system``) with ``parameters``
    ({component.variable: value}) over ``experiment`` (see ``experiment_of``); the row of
    the run: status (orchestrate.outcomes), error, time reached, wall time, the
    co-simulation's own wall time (``simulate_s``: instantiation to termination; the rest of
    ``wall_time_s`` is the run's overhead), where it left its model's region
    (``left_region``) and the metrics kept. Never raises: a failure is the row's error."""
    row = {"status": "failed", "error": None, "time_reached": None, "wall_time_s": None, "simulate_s": None}
    started = clock.perf_counter()
    # the FMUs' log lines (the master prints them to stderr) would interleave across runs
    # on the sweep's terminal; the one that ends a run is in its row's error
    with RUN_LOCK, contextlib.redirect_stderr(io.StringIO()):
        try:
            copy = worker_system(archive)
            plan = copy.plan(experiment)
            bind_parameters(plan, parameters)
            outcome = api.execute(plan, unpacked=copy.unpacked)
            row.update(status=outcome.status, time_reached=outcome.time_reached,
                       error=None if outcome.error is None else one_line(outcome.error),
                       simulate_s=outcome.wall_time, **region_columns(outcome.region))
            if outcome.terminated is not None:
                row[TERMINATED_COLUMN] = outcome.terminated.component
            if outcome.ok:
                row.update(run_metrics(outcome.result, experiment))
        except Exception as error:  # noqa: BLE001 (any failure of a run is its row, not the sweep's end)
            row["error"] = f"{type(error).__name__}: {one_line(error)}"
    row["wall_time_s"] = clock.perf_counter() - started
    return row


def bind_parameters(plan, parameters):
    """The run's values replace the parameter set's for the same variables."""
    split = {name: split_name(name, plan.components) for name in parameters}
    overridden = set(split.values())
    plan.parameter_values = [(c, v, value) for c, v, value in plan.parameter_values
                             if (c, v.name) not in overridden]
    for name, value in parameters.items():
        component, variable = split[name]
        fmu_variable = plan.components[component].variables[variable]
        checked_value(fmu_variable, value, f"run parameter '{name}'", plan.components[component].fmi_version == "3.0")
        plan.parameter_values.append((component, fmu_variable, value))


def run_metrics(result, experiment):
    """The metrics kept, computed by the system's application."""
    if not experiment["metrics"]:
        return {}
    metrics = apps.application_named(experiment["application"]).metrics(result, experiment["metric_options"])
    return {name: metrics.get(name) for name in experiment["metrics"]}


# ------------------------------------------------------------------------------ the sweep (client)
def run_sweep(ssp, study, workers=None, scheduler=None, output=None, resume=False,
              max_runs=None, show_progress=None, run_limit=DEFAULT_RUN_LIMIT, stop_time=None,
              worker_wait=WORKER_WAIT, start_values=None):
    """Run the study file ``study`` on ``ssp``; returns the path of runs.parquet.

    ``workers``: processes of the embedded LocalCluster (default: one per core);
    ``scheduler``: the address of an existing cluster's scheduler instead. ``resume`` skips
    the runs the output folder already has a row for, except failed ones, which run again
    (said on stderr). ``max_runs`` runs at most that many of the missing runs, the rest is left for
    a resume. ``worker_wait``: how long (s) to wait for a worker when the cluster has none
    before the sweep ends with an error (what finished is kept for a resume). ``stop_time`` replaces the study's (s), which says so on stderr.
    ``start_values`` ({"component.variable": value}) are set in every run after the parameter
    set, before the study's own values.
    ``show_progress``: a progress bar (default: when stderr is a terminal). A study
    of more than ``run_limit`` runs is refused before anything runs; the runs are made one
    at a time, and only a few more than the workers can take are submitted at once."""
    require_modules(SWEEP_MODULES, "orchestrate sweep", "sweep")
    if workers is not None and scheduler is not None:
        raise OrchestrateError("--workers sizes the embedded cluster; an existing cluster (--scheduler) has its own")
    if workers is not None and workers < 1:
        raise OrchestrateError(f"--workers {workers}: need at least one worker")
    ssp, study_file = Path(ssp).resolve(), Path(study)
    study = read_study(study_file)
    if stop_time is not None:
        if not (math.isfinite(stop_time) and stop_time > 0):
            raise OrchestrateError(f"--stop-time {stop_time!r} must be a finite number > 0 (s)")
        warn(f"study '{study['name']}': its stop time {study['stop_time']:g} s is replaced by --stop-time "
             f"{stop_time:g} s")
        study["stop_time_of_study"], study["stop_time"] = study["stop_time"], float(stop_time)
    if max_runs is not None and max_runs < 1:
        raise OrchestrateError(f"--max-runs {max_runs}: need at least one run")
    if not (math.isfinite(worker_wait) and worker_wait > 0):
        raise OrchestrateError(f"--worker-wait {worker_wait!r} must be a finite number > 0 (s)")
    runs, experiment, columns, system_name = prepare(ssp, study, start_values)
    runs.check(run_limit)
    if not output:
        instead = "give the results folder with --output DIR"
        output = Path("results") / "sweeps" / (f"{path_component(study['name'], 'the study name', instead)}_"
                                               f"{path_component(system_name, 'the SSD system name', instead)}")
    output = Path(output)
    description = {"study": study, "ssp": str(ssp), "ssp_sha256": file_digest(ssp),
                   "experiment": experiment, "runs": len(runs)}
    inputs = (ssp, study_file)
    with claimed_folder(output):  # one sweep at a time in a folder (orchestrate.folder_claims)
        finished = start_output(output, description, resume, inputs)
        missing = ((k, run) for k, run in enumerate(runs) if run_id(run) not in finished)
        count = len(runs) - len(finished)
        if max_runs is not None:
            missing, count = itertools.islice(missing, max_runs), min(count, max_runs)
        if count > 0:
            execute(ssp, experiment, missing, count, columns, output, workers, scheduler,
                    sys.stderr.isatty() if show_progress is None else show_progress, inputs,
                    worker_wait)
        results = merge_parts(output, columns, inputs)
        summary_plots(results, study, output, f"{study['name']} on {system_name}", inputs)
    return results


def prepare(ssp, study, start_values=None):
    """(runs, experiment, row schema, system name): the study and the start values checked
    against the SSP here, so a bad study is refused before any worker starts."""
    with open_system(ssp) as system:
        plan = make_plan(system, study.get("parameter_set"), None, study["stop_time"],
                         study["step_size"], output_interval=study.get("output_interval"),
                         start_values=start_values)
        varied = varied_parameters(study, system, plan)
        system_name = system.name
    application = apps.application_for(plan.models)
    experiment = {"parameter_set": study.get("parameter_set"), "stop_time": float(study["stop_time"]),
                  "step_size": float(study["step_size"]), "output_interval": study.get("output_interval"),
                  # only when given: an earlier sweep's experiment stays equal, so it resumes
                  **({"start_values": plan.start_values} if plan.start_values else {}),
                  "application": application.name if application else None,
                  **metric_settings(study, application)}
    units = application.metric_units() if application else {}
    return sample_runs(study, varied), experiment, row_schema(varied, experiment["metrics"], units), system_name


def metric_settings(study, application):
    """{"metrics": the names kept, "metric_options": {option: value}}: the study's choice
    among what the system's application gives, checked."""
    known = application.metric_names() if application else []
    options = application.metric_options if application else {}
    given = {key: study[key] for key in study if key in metric_option_keys()}
    foreign = [key for key in given if key not in options]
    if foreign:
        raise OrchestrateError(f"study '{study['name']}': {', '.join(foreign)} is an option of "
                               f"another application's metrics, not of this system's")
    metrics = list(study.get("metrics", known))
    unknown = [name for name in metrics if name not in known]
    if unknown:
        gives = f"its application gives {', '.join(known)}" if application else \
            "no installed application describes this system, so it has no metrics"
        raise OrchestrateError(f"study '{study['name']}': unknown metric {', '.join(unknown)} ({gives})")
    values = {key: float(given.get(key, default)) for key, (default, _) in options.items()}
    if application is not None:
        for note in application.fit_metric_options(values, given, float(study["stop_time"]), study["name"],
                                                    study.get("stop_time_of_study")):
            warn(note)
    return {"metrics": metrics, "metric_options": values}


def row_schema(varied, metrics, metric_units=None):
    """The table's columns: the outcome's, each varied parameter's (with its FMU variable's
    unit) and each metric's (with ``metric_units``' unit, the application's): see units."""
    import pyarrow as pa
    arrow_type = {float: pa.float64(), int: pa.int64(), bool: pa.bool_()}
    fields = [("run_index", pa.int64()), ("run_id", pa.string())]
    fields += [pa.field(p.name, arrow_type[p.value_type], metadata=unit_metadata(variable_unit(p.variable)))
               for p in varied]
    fields += [("status", pa.string()), ("error", pa.string()), ("time_reached", pa.float64()),
               ("wall_time_s", pa.float64()), ("simulate_s", pa.float64())]
    fields += list(zip(REGION_COLUMNS, (pa.string(), pa.float64(), pa.string())))
    fields += [(TERMINATED_COLUMN, pa.string()), (WORKER_LOSSES_COLUMN, pa.int64())]
    # a metric is a float, or a bool where its name says it is a yes/no (converged)
    fields += [pa.field(name, pa.bool_() if name == "converged" else pa.float64(),
                        metadata=unit_metadata((metric_units or {}).get(name))) for name in metrics]
    return pa.schema(fields)


def file_digest(path):
    """SHA-256 of an .ssp archive, or of an SSD folder's files (their names and contents)."""
    path = Path(path)
    digest = hashlib.sha256()
    files = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
    for file_path in files:
        if path.is_dir():
            digest.update(file_path.relative_to(path).as_posix().encode("utf-8") + b"\0")
        with open(file_path, "rb") as file:
            for block in iter(lambda: file.read(1 << 20), b""):
                digest.update(block)
    return digest.hexdigest()


def start_output(output, description, resume, inputs=()):
    """Make the output folder; the run ids it already has rows for (resume), after checking
    that they are of the same study and SSP, and that none of the files the sweep writes
    there is one of its ``inputs`` or other than a regular file (orchestrate.overwrite)."""
    described = output / DESCRIPTION_FILE
    for name in (DESCRIPTION_FILE, RUNS_FILE, "histograms.png"):
        check_target(output / name, inputs)
    if described.exists() and not resume:
        raise OrchestrateError(f"{output} already holds a sweep: --resume (resume=True) to complete it, or another "
                               "--output (output=)")
    if not described.exists() and output.is_dir() and any(output.iterdir()):
        raise OrchestrateError(f"{output} is not empty and holds no sweep ({DESCRIPTION_FILE}): give another "
                               "--output (output=)")
    if described.exists():
        try:
            before = json.loads(described.read_text(encoding="utf-8"))
            if not isinstance(before, dict):
                raise ValueError(f"a JSON {type(before).__name__}, not an object")
        except (ValueError, RecursionError) as error:  # truncated, or not ours: which study it was is unknown
            raise OrchestrateError(f"cannot resume {output}: {described} is not readable ({one_line(error)}); "
                                   "give another --output (output=)") from None
        for key, label in (("study", "study"), ("ssp_sha256", "SSP (its FMUs or parameter sets)"),
                           ("experiment", "experiment")):
            if before.get(key) != json.loads(json.dumps(description[key])):
                raise OrchestrateError(f"cannot resume {output}: its sweep had another {label}; "
                                       f"use another --output (output=)")
        rows = read_rows(output)
        failed = sum(1 for row in rows if row["status"] == "failed")
        if failed:
            warn(f"{output}: {failed} failed run{'s' if failed > 1 else ''} of {len(rows)} with a row "
                 "will run again")
        return {row["run_id"] for row in rows if row["status"] != "failed"}
    (output / PARTS).mkdir(parents=True, exist_ok=True)
    write_text(described, json.dumps({**description, "tool_versions": tool_versions()}, indent=2) + "\n",
               inputs)
    return set()


def execute(ssp, experiment, missing, count, schema, output, workers, scheduler, show_progress, inputs=(),
            worker_wait=WORKER_WAIT):
    """Run ``missing`` (an iterator of ``count`` (run index, parameters)) on the cluster,
    each row written to its part file as it comes back. Runs are submitted as others end,
    a few more than the cluster has threads at a time: a huge study is never all in memory.
    A cluster without a worker for ``worker_wait`` seconds ends it (OrchestrateError)."""
    archive = Archive.of(ssp)
    with cluster_client(workers, scheduler) as client:
        import_in_background()  # the summary plots' matplotlib, while the runs go
        shared = ArchiveOnScheduler.put(client, archive)
        futures = {}

        def submit_next():
            for index, parameters in itertools.islice(missing, 1):
                futures[client.submit(run_one, shared, experiment, parameters, pure=False)] = (index, parameters)
        threads = sum(client.nthreads().values()) or workers or os.cpu_count() or 1  # workers still starting
        for _ in range(IN_FLIGHT_PER_THREAD * threads):
            submit_next()
        progress = progress_bar(count, show_progress)
        done = 0
        try:
            without_workers_since = None
            while futures:
                finished = 0
                for future in ended_futures(futures):
                    try:
                        row = run_row(client, future)
                    except TimeoutError:  # its result died with its worker before it came: run again
                        continue
                    index, parameters = futures.pop(future)
                    write_part(output, schema, {"run_index": index, "run_id": run_id(parameters),
                                                **parameters, **row}, inputs)
                    finished += 1
                    progress.update(1)
                    submit_next()
                done += finished
                without_workers_since = None if finished else \
                    check_workers(client, without_workers_since, worker_wait, done, count)
        finally:
            progress.close()
            client.cancel(list(futures))
            # however the sweep ends (SIGINT and SIGTERM are exceptions here), the workers'
            # copies go now: a worker process ends without running its exit handlers
            with contextlib.suppress(Exception):  # a scheduler that is gone took it along
                client.run(drop_worker_system, shared)
                shared.delete(client)


def ended_futures(futures):
    """The futures of ``futures`` that have ended, waiting up to POLL_INTERVAL for one."""
    from dask.distributed import wait
    try:
        return list(wait(list(futures), timeout=POLL_INTERVAL, return_when="FIRST_COMPLETED").done)
    except TimeoutError:
        return []


def check_workers(client, without_workers_since, worker_wait, done, count):
    """Since when the cluster has had no worker (None if it has one); an OrchestrateError
    once that is ``worker_wait`` seconds ago."""
    try:
        has_workers = bool(client.nthreads())
    except OSError as error:
        raise OrchestrateError(f"lost the dask scheduler ({one_line(error)}): {done} of {count} runs "
                               "finished and are kept; --resume runs the rest") from None
    if has_workers:
        return None
    now = clock.monotonic()
    if without_workers_since is None:
        return now
    if now - without_workers_since >= worker_wait:
        raise OrchestrateError(f"the dask cluster has had no worker for {worker_wait:g} s: {done} of {count} "
                               "runs finished and are kept; --resume runs the rest once workers are back")
    return without_workers_since


def run_row(client, future):
    """The row of a run whose future ended: run_one's, or a failure where the cluster lost
    the run (its workers died on every try, the scheduler went); with how many workers
    died under it. TimeoutError if the result does not come within POLL_INTERVAL (the
    worker that held it died: the scheduler runs the run again)."""
    try:
        row = future.result(timeout=POLL_INTERVAL)
    except (TimeoutError, Interrupted):  # a signal to this process while it waits ends the sweep, not the run
        raise
    except Exception as error:  # noqa: BLE001 (run_one never raises: the cluster lost the run)
        row = {"status": "failed", "error": f"{type(error).__name__}: {one_line(error)}",
               "time_reached": None, "wall_time_s": None, "simulate_s": None}
    return {**row, WORKER_LOSSES_COLUMN: worker_losses(client, future.key)}


def worker_losses(client, key):
    """How many workers died while running the task ``key`` (the scheduler counts them to
    decide when to give up on it); None if the scheduler cannot say."""
    try:
        # a lambda travels by value: the scheduler need not have this package installed
        return client.run_on_scheduler(
            lambda dask_scheduler: getattr(dask_scheduler.tasks.get(key), "suspicious", None))
    except Interrupted:
        raise
    except Exception:  # noqa: BLE001 (a count that cannot be had is unknown, not a failure)
        return None


class cluster_client:
    """A dask Client: of the cluster at ``scheduler``, or of a LocalCluster of ``workers``
    single-threaded processes started here and stopped on leaving."""

    def __init__(self, workers, scheduler):
        self.workers, self.scheduler, self.cluster = workers, scheduler, None

    def __enter__(self):
        from dask.distributed import Client, LocalCluster  # there: require_modules(SWEEP_MODULES)
        if self.scheduler is not None:
            try:
                self.client = Client(self.scheduler, timeout=30)
            except OSError as error:
                raise OrchestrateError(f"no dask scheduler at {self.scheduler}: {one_line(error)}") from None
            return self.client
        import logging

        import dask
        # forked workers start with this process's imports (dask, numpy, fmpy, this package)
        # in a fraction of the second a spawned interpreter needs to import them again
        method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
        with dask.config.set({"distributed.worker.multiprocessing-method": method,
                              "distributed.scheduler.allowed-failures": WORKER_LOSSES_PER_RUN}):
            self.cluster = LocalCluster(n_workers=self.workers or os.cpu_count(), threads_per_worker=1,
                                        processes=True, host="127.0.0.1",
                                        # the scheduler's HTTP server (health, metrics) on a free
                                        # port: the default 8787 may be another engineer's cluster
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


def write_part(output, schema, row, inputs=()):
    """One finished run's row as its own Parquet file, in place at once (written aside,
    then renamed): a part is either whole or absent."""
    write_in_place([row], schema, output / PARTS / f"run-{row['run_index']:06d}-{row['run_id']}.parquet", inputs)


def write_in_place(rows, schema, target, inputs=()):
    """``rows`` (dicts) as the Parquet file ``target``, written aside and then renamed by
    orchestrate.overwrite's rule (never over one of the sweep's ``inputs``), so that it is
    whole or absent; its pages carry checksums, which checked_table checks."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    with replacing(target, inputs) as scratch:
        pq.write_table(pa.Table.from_pylist(rows, schema=schema), scratch, write_page_checksum=True)


def read_rows(output):
    """Every row the output folder has, runs.parquet and parts, one per run id (a part's,
    the newer, where both have one: a failed run run again). A file that cannot be read
    (truncated by a full disk, say) is moved aside with a warning: its runs have no row, so
    a resume runs them again."""
    paths = ([output / RUNS_FILE] if (output / RUNS_FILE).exists() else []) + \
        sorted((output / PARTS).glob("*.parquet"))
    tables = [table for table in map(readable_rows, paths) if table is not None]
    rows = {}
    for table in tables:
        for row in table.to_pylist():
            rows[row["run_id"]] = row
    return sorted(rows.values(), key=lambda row: row["run_index"])


def readable_rows(path):
    """The table of a runs file or part, or None (moved aside to <name>.unreadable) if it
    cannot be read."""
    try:
        return checked_table(path, path)
    except OrchestrateError as error:
        aside = path.with_name(path.name + ".unreadable")
        os.replace(path, aside)
        warn(f"{one_line(error)}: moved to {aside.name}; its runs will be run again")
        return None


def merge_parts(output, schema, inputs=()):
    """runs.parquet from the earlier rows and the parts, then the parts removed."""
    parts = sorted((output / PARTS).glob("*.parquet"))
    write_in_place(read_rows(output), schema, output / RUNS_FILE, inputs)
    for part in parts:
        part.unlink()
    return output / RUNS_FILE


def read_rows_of(results):
    """The rows of a runs.parquet, as dicts."""
    return checked_table(results, results).to_pylist()
