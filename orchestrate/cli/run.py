"""``orchestrate run``: co-simulate a system (orchestrate.api.run), write its results, its
figures (the application's) and a summary."""

import argparse
import math
import sys
import time as clock
from contextlib import ExitStack
from pathlib import Path

from .. import api, apps, interrupts, plotting
from ..folder_claims import claimed_folder
from ..errors import OrchestrateError
from ..master.isolation import DEFAULT_CALL_TIMEOUT, parsed_isolate
from ..master.model_exchange import DEFAULT_MAX_STEP_IN_STEPS, DEFAULT_RELATIVE_TOLERANCE, INTERFACES
from ..master.pacing import OVERRUN_POLICIES, Pacing
from ..master.pacing import describe as describe_pacing
from ..master.schemes import SCHEMES
from ..paths import path_component
from ..results import FORMATS, check_output_folder


def add_arguments(run):
    """The arguments of ``orchestrate run``."""
    run.add_argument("ssp", nargs="?", help="the .ssp archive or folder with SystemStructure.ssd, the name "
                     "of a shipped system (orchestrate list), or one .fmu alone (as fmpy simulate runs it); "
                     "default: the application's default system, built first if missing")
    run.add_argument("--parameter-set", metavar="NAME", help="apply only the named parameter set")
    add_start_value_arguments(run, parameter_files=True)
    run.add_argument("--input", metavar="FILE.csv",
                     help="an FMU run alone: its inputs from a CSV file (time, then input names), continuous "
                          "Real ones interpolated linearly, the others held, as fmpy sets them")
    run.add_argument("--start-time", type=float, metavar="S",
                     help="start of the run (default: the SSD's DefaultExperiment, else 0)")
    run.add_argument("--stop-time", type=float, metavar="S",
                     help="end of the run, a whole number of steps after the start (default: the SSD's "
                     "DefaultExperiment, else the FMUs')")
    run.add_argument("--step-size", type=float, metavar="S",
                     help="communication step (default: the SSD's DefaultExperiment, else the FMUs' smallest)")
    run.add_argument("--algorithm", choices=[scheme.name for scheme in SCHEMES], default="default",
                     help="coupling scheme: " + "; ".join(f"{s.name}: {s.description}" for s in SCHEMES))
    run.add_argument("--tolerance", type=float, metavar="TOL",
                     help="adaptive: local error bound, relative to 1 + |value| (default 1e-4)")
    run.add_argument("--min-step", type=float, metavar="S", help="adaptive: smallest step (default 1e-6 s)")
    run.add_argument("--max-step", type=float, metavar="S",
                     help="adaptive: largest step (default 100 x --step-size)")
    run.add_argument("--interface", choices=INTERFACES,
                     help="for an FMU that has both (and SSD components with implementation=\"any\"): "
                          "CoSimulation (the FMU steps itself; the default where it has it) or ModelExchange "
                          "(the master integrates it, every ModelExchange component of the system in one ODE)")
    run.add_argument("--relative-tolerance", type=float, metavar="TOL",
                     help=f"Model Exchange: CVODE's relative tolerance (default {DEFAULT_RELATIVE_TOLERANCE:g}; "
                          "absolute: this times each state's nominal value)")
    run.add_argument("--integrator-max-step", type=float, metavar="S",
                     help=f"Model Exchange: CVODE's largest step (default {DEFAULT_MAX_STEP_IN_STEPS} x --step-size)")
    run.add_argument("--order", metavar="A,B,...", help="gauss-seidel: stepping order (default: derived)")
    run.add_argument("--iterate-loops", action="store_true",
                     help="solve algebraic loops by fixed-point iteration: the default scheme becomes "
                          "iterate-loops; jacobi and gauss-seidel iterate the initial outputs' loops, "
                          "adaptive every point's")
    run.add_argument("--output-interval", type=float, metavar="S",
                     help="a results row every S seconds, a multiple of the step (default: every step)")
    run.add_argument("--variables", metavar="A.X,B.Y,...",
                     help="record only these component.variable names, * and ? matching any characters and one "
                          "(controller_*.e_h) (default: every connector, an input "
                          "a connection sets to its source's value unchanged as the source's column only)")
    run.add_argument("--record-all", action="store_true",
                     help="record every connector, the connected inputs beside their sources too")
    run.add_argument("--output", metavar="DIR", help="results folder (default: results/<system>)")
    run.add_argument("--overwrite", action="store_true",
                     help="replace the files an earlier run wrote into the --output folder, keeping any "
                          "other (without it, a folder that holds anything is refused; in the default "
                          "folder each run replaces the earlier run's files)")
    run.add_argument("--threads", type=positive_count, metavar="N",
                     help="threads of the compiled loop that step the FMUs of a point (1: one; default: one "
                     "per core from 16 FMUs that may step in threads, one per isolated FMU beside FMUs in process; never gauss-seidel, "
                     "pythonfmu FMUs in process, or FMUs that declare canBeInstantiatedOnlyOncePerProcess)")
    run.add_argument("--isolate", nargs="?", const="", metavar="A,B,...",
                     help="run the named components (alone: every component) each in a worker process of its "
                          "own, so that a crash, exit() or hang of its FMU fails the run cleanly (besides those "
                          "the SSP marks isolated; docs/guarantees.md)")
    run.add_argument("--call-timeout", type=float, metavar="SECONDS",
                     help=f"isolated components: the longest an FMI call may take before its worker is killed and "
                          f"the run fails (default {DEFAULT_CALL_TIMEOUT:g} s); remote components: the longest "
                          f"the server may stay silent")
    run.add_argument("--remote", action="append", default=[], metavar="NAME=HOST:PORT",
                     help="the component NAME is the FMU `orchestrate serve` serves at HOST:PORT (repeatable; "
                          "its modelDescription.xml comes from the server, checked against the SSP's archive)")
    run.add_argument("--remote-token-file", metavar="FILE",
                     help="the shared secret (the file's first line) the remote components' servers require")
    run.add_argument("--real-time", action="store_true",
                     help="pace the run to the wall clock: each communication point waits for its deadline "
                          "(start + t), the lateness of each point measured (docs/real-time.md)")
    run.add_argument("--real-time-factor", type=real_time_factor, metavar="F",
                     help="a paced run F times as fast as the wall clock (F > 0; 2: twice as fast)")
    run.add_argument("--on-overrun", choices=OVERRUN_POLICIES,
                     help="a paced run whose step ends after the next deadline: keep the schedule and count "
                          "it (keep, the default), give up the missed deadlines (skip), or fail the run (fail)")
    run.add_argument("--format", choices=FORMATS, default="csv",
                     help="results file format (default csv; parquet is smaller and faster to write)")
    run.add_argument("--no-plot", action="store_true", help="write no PNG figures")
    run.set_defaults(command=run_command)


#: A paced run's progress line is redrawn this often (s of wall time)
PACED_REDRAW_S = 0.5


def add_start_value_arguments(parser, parameter_files=False):
    """--set (and ``parameter_files``: --parameter-file), applied after the parameter sets."""
    parser.add_argument("--set", action="append", default=[], metavar="COMPONENT.VARIABLE=VALUE",
                        help="a start value, after the parameter sets (repeatable; a variable only one "
                             "component has may go without the component)")
    if parameter_files:
        parser.add_argument("--parameter-file", action="append", default=[], metavar="FILE.ssv",
                            help="an SSP parameter set file ('component.variable' names) applied after "
                                 "the parameter sets and before --set (repeatable)")


def start_values_of(settings):
    """{name: text} of --set's "NAME=VALUE" words, in order."""
    values = {}
    for setting in settings:
        name, equals, text = setting.partition("=")
        if not equals or not name.strip():
            raise OrchestrateError(f"--set {setting!r}: give COMPONENT.VARIABLE=VALUE")
        values[name.strip()] = text.strip()
    return values


def positive_count(text):
    """--threads: a whole number, 1 or more."""
    if not text.strip().isdigit() or int(text) < 1:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number of threads (1 or more)")
    return int(text)


def real_time_factor(text):
    """--real-time-factor: a finite number > 0."""
    try:
        factor = float(text)
    except ValueError:
        factor = math.nan
    if not (math.isfinite(factor) and factor > 0):
        raise argparse.ArgumentTypeError(f"'{text}' is not a real-time factor (a finite number > 0)")
    return factor


def pacing_of(arguments):
    """The Pacing of --real-time, --real-time-factor and --on-overrun, or None: unpaced."""
    if arguments.real_time_factor is None and not arguments.real_time:
        if arguments.on_overrun is not None:
            raise OrchestrateError("--on-overrun is for a paced run: give --real-time or --real-time-factor F")
        return None
    return Pacing(1.0 if arguments.real_time_factor is None else arguments.real_time_factor,
                  arguments.on_overrun or "keep")


def run_command(arguments):
    pacing = pacing_of(arguments)
    options = dict(start_values=start_values_of(arguments.set), parameter_files=arguments.parameter_file,
                   inputs=arguments.input, record_all=arguments.record_all,
                   parameter_set=arguments.parameter_set, start_time=arguments.start_time,
                   stop_time=arguments.stop_time, step_size=arguments.step_size,
                   algorithm=arguments.algorithm, iterate_loops=arguments.iterate_loops,
                   order=arguments.order.split(",") if arguments.order else None,
                   output_interval=arguments.output_interval,
                   variables=arguments.variables.split(",") if arguments.variables else None,
                   tolerance=arguments.tolerance, min_step=arguments.min_step,
                   max_step=arguments.max_step, interface=arguments.interface,
                   relative_tolerance=arguments.relative_tolerance,
                   integrator_max_step=arguments.integrator_max_step, remote=arguments.remote,
                   remote_token_file=arguments.remote_token_file)
    # the folder is claimed for the run and its figures: a second run into it is refused
    with ExitStack() as held:
        if arguments.output:  # refused before the SSP is even read
            held.enter_context(claimed_folder(arguments.output))
            check_output_folder(arguments.output, arguments.overwrite)
        with api.planned(arguments.ssp, **options) as plan:
            output = Path(arguments.output) if arguments.output else \
                Path("results") / path_component(plan.system.name, "the SSD's system name",
                                                 "give the results folder with --output DIR")
            held.enter_context(claimed_folder(output))
            if not arguments.no_plot and apps.application_for(plan.models) is not None:
                plotting.import_in_background()  # while the FMUs step
            progress = progress_bar(plan, pacing is not None) if sys.stderr.isatty() else None
            # results/<system> is orchestrate's own: each run replaces an earlier one there
            overwrite = arguments.overwrite or not arguments.output
            # from the run to its last figure SIGINT and SIGTERM only set a flag: the run stops
            # between points, the drawing between figures (orchestrate.plotting), each whole
            held.enter_context(interrupts.deferred())
            try:
                outcome = api.execute(plan, output, arguments.format, progress, overwrite=overwrite,
                                      threads=arguments.threads,
                                      isolate=None if arguments.isolate is None else parsed_isolate(arguments.isolate),
                                      call_timeout=arguments.call_timeout, pacing=pacing)
            finally:
                if progress is not None:
                    progress(None, None)
        application = apps.application_for(outcome.result.models)
        figures, note = [], figures_not_drawn(outcome, arguments.no_plot, application)
        if note is None:
            figures, note = application.figures(outcome.result, outcome.results_file.parent)
            api.record_figures(outcome, figures, interrupts.pending())
            interrupts.acknowledge()
    print_summary(outcome, figures, note, application)
    if outcome.status == "interrupted":
        raise outcome.interrupted
    if not outcome.ended_cleanly:
        raise OrchestrateError(outcome.error)
    return 0  # a terminate request is a clean end, the FMU's own


def figures_not_drawn(outcome, no_plot, application):
    """Why a run gets no figures, for its summary; None when they are to be drawn."""
    if no_plot:
        return "not drawn (--no-plot)"
    if application is None:
        return "no installed application draws figures of these FMUs (orchestrate plot draws any variable)"
    if not outcome.ended_cleanly:
        return f"not drawn: the run ended {outcome.status}"
    return None


def progress_bar(plan, paced=False):
    """A one-line progress bar on stderr, redrawn at most a hundred times a run (``paced``: every
    PACED_REDRAW_S of wall time, with the running real-time factor); call it with (None, None)
    to end the line."""
    every = max(1, plan.steps // 100)
    width = 40
    started, drawn = [], [-math.inf]

    def show(k, steps):
        if k is None:
            sys.stderr.write("\n")
            sys.stderr.flush()
            return
        if paced:
            now = clock.monotonic()
            started[:] = started or [now]
            if now - drawn[0] < PACED_REDRAW_S and k != steps:
                return
            drawn[0] = now
        elif k % every and k != steps:
            return
        done = k / steps if steps else 1.0
        bar = "#" * int(width * done)
        factor = f"  real-time factor {k * plan.step_size / (now - started[0]):.3f}" \
            if paced and now > started[0] else ""
        sys.stderr.write(f"\r[{bar:<{width}}] {100 * done:5.1f}%  "
                         f"t = {plan.start_time + k * plan.step_size:g} s{factor}")
        sys.stderr.flush()
    return show


def print_summary(outcome, figures, note, application):
    plan = outcome.plan
    reached = outcome.time_reached
    simulated = (reached if reached is not None else plan.start_time) - plan.start_time
    factor = simulated / outcome.wall_time if outcome.wall_time > 0 else math.inf
    rows = len(outcome.result.data)
    sets = plan.applied_sets
    origin = f"from {Path(plan.ssp).resolve()}" if plan.system.ssd_path is not None else \
        f"{plan.system.description}, from {Path(plan.ssp).resolve()}"
    lines = [f"system      {plan.system.name}, {origin}",
             f"run         {plan.algorithm} scheme, step {plan.step_size:g} s, {plan.start_time:g} .. "
             f"{plan.stop_time:g} s, parameter set{'s' if len(sets) > 1 else ''} "
             + (", ".join(sets) or "none (the FMUs' start values)"),
             f"status      {outcome.status}"
             + (f": {outcome.region.describe()}" if outcome.region is not None else
                f": {outcome.terminated.describe()}" if outcome.terminated is not None else
                f" at t = {reached:g} s" if not outcome.ok and reached is not None else ""),
             f"wall time   {outcome.wall_time:.3f} s, real-time factor {factor:.1f}",
             f"results     {Path(outcome.results_file).resolve() if rows else 'none written'}"]
    statistics = outcome.statistics
    if statistics and "steps_accepted" in statistics:
        lines.append(f"steps       {statistics['steps_accepted']} accepted, "
                     f"{statistics['steps_rejected']} rejected"
                     + (f", {statistics['steps_over_tolerance_at_minimum']} over tolerance at the "
                        "minimum step" if statistics['steps_over_tolerance_at_minimum'] else "")
                     + (f"; step {statistics['smallest_step']:.3g} .. {statistics['largest_step']:.3g} s"
                        if statistics['steps_accepted'] else ""))
    if plan.model_exchange is not None:
        me = plan.model_exchange
        lines.append(f"integrated  {', '.join(me.components)} (Model Exchange) by CVODE, relative tolerance "
                     f"{me.relative_tolerance:g}, steps up to {me.max_step:g} s, "
                     f"{statistics.get('events', 0)} event{'s' if statistics.get('events', 0) != 1 else ''}")
    if statistics and statistics.get("real_time"):
        lines.append(f"real time   {describe_pacing(statistics['real_time'])}")
    if figures:
        lines.append("figures     " + ", ".join(str(f) for f in figures))
    if note:
        lines.append(f"figures     none: {note}")
    if application is not None and rows:
        lines += application.summary(outcome.result)
    print("\n".join(lines))
