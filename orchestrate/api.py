"""The Python API: run a system and get its results back, as ``orchestrate run`` does.

    import orchestrate
    run = orchestrate.run("build/ssp/auv_sp.ssp", stop_time=60.0)
    run.result["plant.x"], run.result.units["plant.x"], run.status

``run`` checks everything before any FMU is instantiated (OrchestrateError), co-simulates,
and returns a ``Run`` whether the co-simulation finished, an FMU stopped it (``status``
"left_region", "diverged" or "failed" as orchestrate.outcomes says, ``error`` the message,
the rows up to then in ``result``), an FMU asked to terminate (``status`` "terminated",
``terminated`` which FMU and when, the rows up to that point in ``result``) or SIGINT or
SIGTERM did (``status`` "interrupted",
``signal_number`` which: see orchestrate.interrupts; a script decides whether to go on,
``orchestrate run`` exits with 130 or 143). With
``output`` it also streams the rows to ``output``/results.csv (or .parquet) and writes the
JSON sidecar beside it (first with status "running", again at the end); ``output`` must be
absent or empty unless ``overwrite`` replaces an earlier run's files there (only those:
results.json lists them, ``files``; anything else in the folder is kept).
"""

import time as clock
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from . import apps, interrupts
from .folder_claims import claimed_folder
from .errors import OrchestrateError, one_line
from .fmi.termination import TerminateRequested
from .master import SCHEMES, FmuFailed, last_words, make_plan, simulate
from .master.isolation import chosen as isolation_of
from .master.pacing import Overrun, Pacing
from .outcomes import failure_outcome
from .overwrite import check_folder_free_of_inputs
from .results import (MemoryWriter, Result, RunFolder, TeeWriter, check_output_folder, results_path,
                      sidecar_path, tool_versions, write_sidecar)
from .ssp.reader import open_system


@dataclass
class Run:
    """What a run gives: its ``result`` (orchestrate.results.Result), ``status`` (one of
    orchestrate.outcomes.STATUSES: "ok", "left_region", "diverged", "failed",
    "interrupted", "terminated"), ``error`` (the message, or None), ``region`` (for
    "left_region", the outcomes.RegionExit: which variable left which bound when; else None),
    ``terminated`` (for "terminated", the orchestrate.fmi.termination.TerminateRequested:
    which FMU asked in the step from which time, where the run ended), ``time_reached``
    (s), ``wall_time`` (s of the co-simulation), ``statistics`` (the adaptive steps'
    counts; ``threads``: how many stepped the compiled loop's points), where it came from (``ssp``, ``plan``), the files written (``results_file``,
    ``sidecar``: None without ``output``) and, if interrupted, the ``signal_number``."""
    result: Result
    status: str
    error: str
    time_reached: float
    wall_time: float
    ssp: Path
    plan: object
    statistics: dict = field(default_factory=dict)
    results_file: Path = None
    sidecar: Path = None
    region: object = None
    signal_number: int = None
    terminated: object = None
    rows_stored: int = None      # the rows the results file holds (None without ``output``)
    figures: list = None         # the figures drawn beside the results (record_figures)
    interrupted: object = None   # the interrupts.Interrupted that ended it, if one did
    results_record: dict = None  # what the sidecar records of the results file (its writer's record)

    @property
    def ok(self):
        return self.status == "ok"

    @property
    def ended_cleanly(self):
        """Whether the run reached its stop time or ended where an FMU asked it to."""
        return self.status in ("ok", "terminated")


def coupling_schemes():
    """{name: what it does} of every coupling scheme, the ``algorithm`` a run takes."""
    return {scheme.name: scheme.description for scheme in SCHEMES}


def default_system():
    """The default system's SSP (the installed application's, built first if needed)."""
    ssp = apps.default_system()
    if ssp is None:
        raise OrchestrateError("no SSP given, and no installed application has a default system")
    return ssp


def run(ssp=None, *, output=None, format="csv", progress=None, loop="auto", overwrite=False, threads=None,
        isolate=None, call_timeout=None, real_time_factor=None, on_overrun="keep", **options):
    """Co-simulate the SSP ``ssp`` (an .ssp archive or a folder with SystemStructure.ssd;
    default: ``default_system()``): ``planned`` and ``execute`` in one. ``options`` are
    those of ``planned`` (the options of ``orchestrate run``); ``isolate`` and
    ``call_timeout``, those of ``execute``. ``real_time_factor`` F: a paced run, each
    communication point held to the wall clock, F simulated seconds a second,
    ``on_overrun`` "keep", "skip" or "fail" (docs/real-time.md); the run's
    ``statistics["real_time"]`` says how well it kept time."""
    pacing = None if real_time_factor is None else Pacing(real_time_factor, on_overrun)
    with claimed_folder(output) if output is not None else nullcontext():
        if output is not None:  # refused before anything is extracted
            check_output_folder(output, overwrite)
        with planned(ssp, **options) as plan:
            return execute(plan, output, format, progress, loop, overwrite, threads=threads, isolate=isolate,
                           call_timeout=call_timeout, pacing=pacing)


@contextmanager
def planned(ssp=None, *, parameter_set=None, start_time=None, stop_time=None, step_size=None,
            algorithm="default", iterate_loops=False, order=None, output_interval=None,
            variables=None, tolerance=None, min_step=None, max_step=None, start_values=None,
            parameter_files=(), inputs=None, record_all=False, interface=None, relative_tolerance=None,
            integrator_max_step=None, remote=None, remote_token_file=None):
    """The checked Plan of a run of ``ssp``, valid inside the ``with`` (an archive's FMUs
    are extracted for as long). Times default to the SSD's DefaultExperiment, then to the
    FMUs'; ``variables``: the "component.variable" names to record (default: every
    connector, a connected input that equals its source's value only as its source's
    column unless ``record_all``); ``start_values`` ({"component.variable": value}, as fmpy's simulate_fmu
    takes them) and ``parameter_files`` (.ssv files) are applied after the parameter sets;
    ``inputs`` (a CSV file, or a structured array as fmpy's ``input=``): an FMU run alone
    gets its inputs from it (orchestrate.master.inputs); ``remote`` ({component: "HOST:PORT"})
    the components served by ``orchestrate serve`` there, presenting the token of
    ``remote_token_file``; the rest as ``orchestrate run --help`` says."""
    ssp = apps.find_system(ssp) if ssp is not None else default_system()
    with open_system(ssp) as system:
        plan = make_plan(system, parameter_set, start_time, stop_time, step_size, algorithm,
                         iterate_loops, order, output_interval, variables, tolerance, min_step,
                         max_step, start_values, parameter_files, inputs, record_all, interface,
                         relative_tolerance, integrator_max_step, remote, remote_token_file)
        plan.ssp = ssp
        yield plan


def execute(plan, output=None, format="csv", progress=None, loop="auto", overwrite=False,
            unpacked=None, threads=None, isolate=None, call_timeout=None, pacing=None):
    """Run ``plan`` (from ``planned``); a Run. With ``output`` (a folder: absent or empty,
    or with ``overwrite`` an earlier run's, whose files are replaced, the others kept) the rows are also
    streamed to its results.csv or .parquet (``format``), after a sidecar that says
    "running", written again when the run ends; ``progress(k, steps)`` is called at every
    communication point. The first error is the one reported: a failing cleanup after it
    (closing the file, the sidecar on a full disk) does not replace it. ``unpacked``
    (master.instances.UnpackedFmus): FMUs extracted once for many runs (a sweep's worker).
    ``output`` is claimed for the run (orchestrate.folder_claims): a second run into it is refused.
    ``threads``: the threads of the compiled loop that step the FMUs of a point (1: one; None:
    one per idle core for a system large enough; docs/command-line.md, "Threads", says
    which FMUs never step in threads). ``isolate``: the components that run in worker
    processes of their own besides those the SSD marks (True: all; a name or a list of
    names), each FMI call of theirs limited to ``call_timeout`` seconds (default
    master.isolation.DEFAULT_CALL_TIMEOUT); their workers' output goes to
    ``<component>.worker.log`` in ``output`` (docs/guarantees.md). ``pacing``
    (master.pacing.Pacing): a paced run (see ``run``)."""
    isolation = isolation_of(plan, isolate, call_timeout)
    if pacing is not None:
        pacing.check(plan)
    if output is None:
        return execute_claimed(plan, None, format, progress, loop, overwrite, unpacked, threads, isolation, pacing)
    with claimed_folder(output):
        check_output_folder(output, overwrite)
        if overwrite:  # the folder is replaced whole: never with the run's own SSP in it
            check_folder_free_of_inputs(output, [plan.ssp])
        return execute_claimed(plan, output, format, progress, loop, overwrite, unpacked, threads,
                               replace(isolation, log_folder=output), pacing)


def execute_claimed(plan, output, format, progress, loop, overwrite, unpacked, threads=None, isolation=None,
                    pacing=None):
    """``execute`` once ``output`` (if any) is claimed and checked; ``isolation``: a
    master.isolation.Isolation; ``pacing``: a master.pacing.Pacing."""
    memory = MemoryWriter()
    results_file = results_path(output, format) if output is not None else None

    def describe(columns):  # the sidecar of the run before its first row
        empty = Result.of_plan(plan, columns, np.empty((0, len(columns))))
        record = run_record(Run(empty, "running", None, None, 0.0, plan.ssp, plan, {}, results_file), format)
        # what it says if an FMU ends the process (last_words fills in the FMU, call and time)
        last_words.expect_sidecar(sidecar_path(results_file), record, results_file)
        return record
    folder = None if output is None else RunFolder(output, format, describe, replace=overwrite)
    writer = memory if folder is None else TeeWriter(folder, memory)
    if folder is not None:
        folder.results.on_rows_in_file = last_words.note_rows
    status, error, reached, statistics = "failed", None, None, {}
    region, signal_number, terminated, stopped = None, None, None, None
    started = clock.perf_counter()
    # SIGINT and SIGTERM only set a flag while FMUs run; the loop stops at the next point
    with interrupts.deferred():
        try:
            reached = simulate(plan, writer, progress, statistics, loop, unpacked, threads, isolation, pacing)
            status = "ok"
        except interrupts.Interrupted as interrupted:
            interrupts.acknowledge()
            status, error, reached = "interrupted", str(interrupted), interrupted.time
            signal_number, stopped = interrupted.signal_number, interrupted
        except TerminateRequested as request:
            status, reached, terminated = "terminated", request.ended, request
        except FmuFailed as failure:
            error, reached = str(failure), failure.time
            status, region = failure_outcome(failure, plan.start_time, plan.models)
        except Overrun as overrun:
            error, reached = str(overrun), overrun.time
        except OSError as failure:  # writing the results: the folder, the disk
            error = f"cannot write the results to {output}: {os_error_text(failure)}"
        except BaseException:
            quietly(writer.close)
            raise
        try:
            writer.close()
        except OSError as failure:
            if error is None:
                status, error = "failed", f"cannot write the results to {output}: {os_error_text(failure)}"
        if status in ("ok", "terminated") and interrupts.pending() is not None:
            # came as the rows were being closed: they are all there, the command still stops
            signal_number = interrupts.pending()
            stopped = interrupts.Interrupted(signal_number, reached, during="writing the results")
            status, error = "interrupted", str(stopped)
            interrupts.acknowledge()
        wall_time = clock.perf_counter() - started
        result = Result.of_plan(plan, writer.columns, memory.data(), writer.types, memory.texts()) \
            if writer.columns is not None else Result(["time"], memory.data())
        outcome = Run(result, status, error, reached, wall_time, plan.ssp, plan, statistics, results_file,
                      region=region, signal_number=signal_number, terminated=terminated, interrupted=stopped)
        if results_file is not None and writer.columns is not None:
            outcome.sidecar = sidecar_path(results_file)
            outcome.rows_stored = folder.rows_stored  # on a full disk, fewer than the run made
            outcome.results_record = folder.results.record()
            try:
                write_sidecar(outcome.sidecar, run_record(outcome, format))
            except OSError as failure:
                if outcome.error is None:
                    outcome.status = "failed"
                    outcome.error = f"cannot write {outcome.sidecar}: {os_error_text(failure)}"
    return outcome


def os_error_text(error):
    """An OSError as "strerror: file" or "strerror" (its own text when it has no errno)."""
    if error.strerror and error.filename:
        return f"{error.strerror}: {error.filename}"
    return error.strerror or one_line(error)


def quietly(cleanup):
    """Run ``cleanup`` while another exception is on its way: its own failure must not hide it."""
    try:
        cleanup()
    except Exception:  # noqa: BLE001 (the exception under way is the one to report)
        pass


def record_figures(outcome, figures, signal_number=None):
    """Say in ``outcome`` and its sidecar which ``figures`` were drawn beside its results,
    and, with ``signal_number``, that a signal stopped the drawing (status "interrupted";
    the rows are all there)."""
    outcome.figures = [Path(figure).name for figure in figures]
    if signal_number is not None:
        outcome.status, outcome.signal_number = "interrupted", signal_number
        outcome.interrupted = interrupts.Interrupted(signal_number, during="drawing the figures")
        outcome.error = str(outcome.interrupted)
    if outcome.sidecar is not None:
        write_sidecar(outcome.sidecar, run_record(outcome, outcome.results_file.suffix[1:]))


def written_files(outcome):
    """The names of the files a run wrote into its folder: results file, sidecar, figures."""
    if outcome.results_file is None:
        return []
    return [outcome.results_file.name, sidecar_path(outcome.results_file).name, *(outcome.figures or [])]


def run_record(outcome, format_name):
    """The JSON sidecar of a run: what ran, how, how it ended, what the columns are, the
    rows its results file holds and, once it ended, ``results_file``: the file's name, rows
    and (CSV) the CRC-32 of each write, which its readers check (neither while it runs: a
    killed run's file is read as it is), and the figures drawn beside it."""
    plan = outcome.plan
    return {
        "system": plan.system.name,
        "ssp": str(Path(outcome.ssp).resolve()),
        "parameter_set": plan.parameter_set,
        "parameter_sets_applied": plan.applied_sets,
        "parameter_files": plan.parameter_files,
        "start_values": plan.start_values,
        "inputs": None if plan.inputs is None else plan.inputs.source,
        "algorithm": plan.algorithm,
        "gauss_seidel_order": plan.order or None,
        "iterate_loops": plan.iterate_loops,
        "start_time": plan.start_time,
        "stop_time": plan.stop_time,
        "step_size": plan.step_size,
        "output_interval": plan.step_size * plan.record_every,
        "format": format_name,
        "rows": outcome.rows_stored,
        "results_file": outcome.results_record,
        "time_reached": outcome.time_reached,
        "wall_time_s": round(outcome.wall_time, 6),
        "status": outcome.status,
        "error": outcome.error,
        "left_region": None if outcome.region is None else outcome.region.record(),
        "terminated": None if outcome.terminated is None else outcome.terminated.record(),
        "real_time": outcome.statistics.get("real_time"),
        "adaptive": None if plan.adaptive is None else {
            "tolerance": plan.adaptive.tolerance, "min_step": plan.adaptive.min_step,
            "max_step": plan.adaptive.max_step, **outcome.statistics},
        "model_exchange": None if plan.model_exchange is None else {
            "components": plan.model_exchange.components,
            "relative_tolerance": plan.model_exchange.relative_tolerance,
            "max_step": plan.model_exchange.max_step,
            "events": outcome.statistics.get("events"), "event_times": outcome.statistics.get("event_times")},
        "models": outcome.result.models,
        "units": outcome.result.units,
        "causalities": outcome.result.causalities,
        "figures": outcome.figures,
        "files": written_files(outcome),
        "tool_versions": tool_versions(),
    }
