"""The ``orchestrate`` command: run, info, plot, build.

Every failure the user can act on ends with one line ``orchestrate: error: ...`` on stderr
and a non-zero exit code; nothing is written for input that fails the checks.
"""

import argparse
import math
import subprocess
import sys
import time as clock
from pathlib import Path

from .check import add_check_command
from .pack_command import add_pack_command
from .sweep import add_sweep_command
from .errors import OrchestrateError

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


def main(argv=None):
    parser = argument_parser()
    arguments = parser.parse_args(argv)
    try:
        return arguments.command(arguments)
    except (OrchestrateError, OSError) as error:  # OSError: e.g. an unwritable output folder
        print(f"orchestrate: error: {' '.join(str(error).split())}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        print("orchestrate: error: interrupted", file=sys.stderr)
        return EXIT_FAILED


def argument_parser():
    parser = argparse.ArgumentParser(prog="orchestrate", description=(
        "Co-simulate SSP systems of FMUs with fmpy (default: the AUV path-following system)."))
    commands = parser.add_subparsers(required=True, metavar="COMMAND")

    run = commands.add_parser("run", help="co-simulate a system (.ssp archive or SSD folder)")
    run.add_argument("ssp", nargs="?", help="the .ssp archive or folder with SystemStructure.ssd "
                     "(default: build/ssp/auv_sp.ssp, built first if missing)")
    run.add_argument("--parameter-set", metavar="NAME", help="apply only the named parameter set")
    run.add_argument("--start-time", type=float, metavar="S")
    run.add_argument("--stop-time", type=float, metavar="S")
    run.add_argument("--step-size", type=float, metavar="S", help="communication step")
    run.add_argument("--algorithm", choices=("default", "jacobi", "gauss-seidel", "adaptive"),
                     default="default", help="coupling scheme (default: feedthrough-ordered, "
                     "delay-free; adaptive: the default scheme with error-controlled steps)")
    run.add_argument("--tolerance", type=float, metavar="TOL",
                     help="adaptive: local error bound, relative to 1 + |value| (default 1e-4)")
    run.add_argument("--min-step", type=float, metavar="S", help="adaptive: smallest step (default 1e-6 s)")
    run.add_argument("--max-step", type=float, metavar="S",
                     help="adaptive: largest step (default 100 x --step-size)")
    run.add_argument("--order", metavar="A,B,...", help="Gauss-Seidel stepping order (default: derived)")
    run.add_argument("--iterate-loops", action="store_true",
                     help="solve algebraic loops by fixed-point iteration")
    run.add_argument("--output-interval", type=float, metavar="S",
                     help="a results row every S seconds, a multiple of the step (default: every step)")
    run.add_argument("--variables", metavar="A.X,B.Y,...",
                     help="record only these component.variable names (default: every connector)")
    run.add_argument("--output", metavar="DIR", help="results folder (default: results/<system>)")
    run.add_argument("--format", choices=("csv", "parquet"), default="csv")
    run.add_argument("--no-plot", action="store_true", help="write no PNG figures")
    run.set_defaults(command=run_command)

    info = commands.add_parser("info", help="describe an FMU or an SSP system")
    info.add_argument("path", help=".fmu, .ssp or folder with SystemStructure.ssd")
    info.set_defaults(command=info_command)

    plot = commands.add_parser("plot", help="time plot of variables of a results file")
    plot.add_argument("results", help="results.csv or results.parquet")
    plot.add_argument("variables", nargs="+", metavar="VAR", help="component.variable or variable")
    plot.add_argument("--output", metavar="PNG", help="default: <results>_<VAR>.png beside the results")
    plot.set_defaults(command=plot_command)

    build = commands.add_parser("build", help="build the project's FMUs and write build/ssp/auv_sp.ssp "
                                "and auv_backstepping.ssp; "
                                "also the native (C) FMUs and their SSPs, build/ssp/auv_sp_native.ssp, auv_sp_fmi3.ssp")
    build.set_defaults(command=build_command)

    add_check_command(commands)
    add_pack_command(commands)
    add_sweep_command(commands)
    return parser


# ------------------------------------------------------------------------------ run
def run_command(arguments):
    from . import master, results
    from .plan import make_plan
    from .plots import auv_figures, is_auv_result
    from .results import read_results
    from .ssp_reader import open_system

    ssp_path = arguments.ssp
    if ssp_path is None:
        from .ssp_pack import build_default_system
        ssp_path = build_default_system()
    order = arguments.order.split(",") if arguments.order else None
    with open_system(ssp_path) as system:
        variables = arguments.variables.split(",") if arguments.variables else None
        plan = make_plan(system, arguments.parameter_set, arguments.start_time, arguments.stop_time,
                         arguments.step_size, arguments.algorithm, arguments.iterate_loops, order,
                         arguments.output_interval, variables, arguments.tolerance,
                         arguments.min_step, arguments.max_step)
        output = Path(arguments.output or Path("results") / system.name)
        results_file = results.results_path(output, arguments.format)
        writer = results.ResultWriter(results_file, arguments.format)
        progress = progress_bar(plan) if sys.stderr.isatty() else None

        # what the sidecar says if anything but an FMU failure ends the run early
        status, message, reached = "failed", "run ended by an unexpected error or interrupt", None
        statistics = {}
        started = clock.perf_counter()
        try:
            reached = master.simulate(plan, writer, progress, statistics)
            status, message = "ok", None
        except master.FmuFailed as error:
            status, message, reached = "failed", str(error), error.time
        finally:
            writer.close()
            wall_time = clock.perf_counter() - started
            if progress is not None:
                progress(None, None)
            if writer.columns is not None:
                results.write_sidecar(results.sidecar_path(results_file), run_record(
                    plan, ssp_path, arguments, status, message, reached, wall_time, writer,
                    statistics))

    columns, data = read_results(results_file) if writer.columns is not None else ([], None)
    figures = []
    if status == "ok" and not arguments.no_plot and is_auv_result(columns):
        figures = auv_figures(columns, data, results_file.parent)
    print_summary(plan, results_file, figures, status, reached, wall_time, columns, data, statistics)
    if status != "ok":
        raise OrchestrateError(message)
    return EXIT_OK


def run_record(plan, ssp_path, arguments, status, message, reached, wall_time, writer,
               statistics=None):
    from .results import tool_versions
    return {
        "system": plan.system.name,
        "ssp": str(Path(ssp_path).resolve()),
        "parameter_set": plan.parameter_set,
        "algorithm": plan.algorithm,
        "gauss_seidel_order": plan.order or None,
        "iterate_loops": plan.iterate_loops,
        "start_time": plan.start_time,
        "stop_time": plan.stop_time,
        "step_size": plan.step_size,
        "output_interval": plan.step_size * plan.record_every,
        "format": arguments.format,
        "rows": writer.rows_written,
        "time_reached": reached,
        "wall_time_s": round(wall_time, 6),
        "status": status,
        "error": message,
        "adaptive": None if plan.adaptive is None else {
            "tolerance": plan.adaptive.tolerance, "min_step": plan.adaptive.min_step,
            "max_step": plan.adaptive.max_step, **(statistics or {})},
        "tool_versions": tool_versions(),
    }


def progress_bar(plan):
    """A one-line progress bar on stderr, redrawn at most a hundred times a run."""
    every = max(1, plan.steps // 100)
    width = 40

    def show(k, steps):
        if k is None:
            sys.stderr.write("\n")
            sys.stderr.flush()
        elif k % every == 0 or k == steps:
            done = k / steps if steps else 1.0
            bar = "#" * int(width * done)
            sys.stderr.write(f"\r[{bar:<{width}}] {100 * done:5.1f}%  "
                             f"t = {plan.start_time + k * plan.step_size:g} s")
            sys.stderr.flush()
    return show


def print_summary(plan, results_file, figures, status, reached, wall_time, columns, data,
                  statistics=None):
    simulated = (reached if reached is not None else plan.start_time) - plan.start_time
    factor = simulated / wall_time if wall_time > 0 else math.inf
    lines = [f"system      {plan.system.name} ({plan.algorithm}, step {plan.step_size:g} s, "
             f"{plan.start_time:g} .. {plan.stop_time:g} s"
             + (f", parameter set {plan.parameter_set}" if plan.parameter_set else "") + ")",
             f"status      {status}" + (f" at t = {reached:g} s" if status != "ok" and reached is not None else ""),
             f"wall time   {wall_time:.3f} s, real-time factor {factor:.1f}",
             f"results     {results_file if columns else 'none written'}"]
    if statistics and "steps_accepted" in statistics:
        lines.append(f"steps       {statistics['steps_accepted']} accepted, "
                     f"{statistics['steps_rejected']} rejected"
                     + (f", {statistics['steps_over_tolerance_at_minimum']} over tolerance at the "
                        "minimum step" if statistics['steps_over_tolerance_at_minimum'] else "")
                     + (f"; step {statistics['smallest_step']:.3g} .. {statistics['largest_step']:.3g} s"
                        if statistics['steps_accepted'] else ""))
    if figures:
        lines.append("figures     " + ", ".join(str(f) for f in figures))
    lines += auv_error_summary(columns, data)
    print("\n".join(lines))


def auv_error_summary(columns, data):
    """Final and RMS e_v, e_h for an AUV result (nothing for other systems)."""
    from .plots import column_index
    lines = []
    for name in ("e_v", "e_h"):
        i = column_index(columns, name)
        if i is not None and len(data):
            values = data[:, i]
            rms = math.sqrt(float((values ** 2).mean()))
            lines.append(f"{name:<11} final {values[-1]:+.6g} m, RMS {rms:.6g} m")
    return lines


# ------------------------------------------------------------------------------ info
def info_command(arguments):
    path = Path(arguments.path)
    if path.suffix.lower() == ".fmu":
        print(describe_fmu(path))
    else:
        print(describe_system(path))
    return EXIT_OK


def describe_fmu(path):
    from fmpy.model_description import read_model_description
    if not path.is_file():
        raise OrchestrateError(f"{path}: no such FMU")
    try:
        md = read_model_description(str(path))
    except Exception as error:  # fmpy raises plain Exceptions for bad FMUs
        raise OrchestrateError(f"{path}: not a readable FMU: {' '.join(str(error).split())}") from None
    kinds = [kind for kind, present in (("co-simulation", md.coSimulation), ("model exchange", md.modelExchange)) if present]
    lines = [f"{md.modelName}  FMI {md.fmiVersion}, {', '.join(kinds)}",
             f"  {md.description}" if md.description else None]
    if md.defaultExperiment is not None:
        d = md.defaultExperiment
        lines.append(f"default experiment  start {d.startTime}, stop {d.stopTime}, step {d.stepSize}")
    lines.append(f"{'variable':<22}{'causality':<20}{'variability':<13}{'type':<9}{'start':>12}  unit")
    for v in md.modelVariables:
        start = "" if v.start is None else str(v.start)
        lines.append(f"{v.name:<22}{v.causality:<20}{v.variability or '':<13}{v.type:<9}{start:>12}  {v.unit or ''}")
    if md.outputs:
        lines.append("output dependencies (direct feedthrough)")
        for unknown in md.outputs:
            if unknown.dependencies is None:
                depends = "all inputs (not declared)"
            else:
                depends = ", ".join(v.name for v in unknown.dependencies) or "none"
            lines.append(f"  {unknown.variable.name:<20} <- {depends}")
    return "\n".join(line for line in lines if line is not None)


def describe_system(path):
    from .ssp_reader import open_system
    with open_system(path) as system:
        lines = [f"system {system.name}" + (f": {system.description}" if system.description else "")]
        times = [f"{label} {value:g}" for label, value in (("start", system.start_time),
                 ("stop", system.stop_time), ("step", system.step_size)) if value is not None]
        if times:
            lines.append("default experiment  " + ", ".join(times))
        for component in system.components.values():
            lines.append(f"component {component.name}  ({component.source})")
            for c in component.connectors.values():
                lines.append(f"  {c.kind:<8}{c.name:<20}{c.type_name or '':<9}{c.unit or ''}")
        lines.append("connections")
        for c in system.connections:
            transform = "" if (c.factor, c.offset) == (1.0, 0.0) else f"  (x {c.factor:g} + {c.offset:g})"
            lines.append(f"  {c.start} -> {c.end}{transform}")
        lines.append("parameter sets" + ("" if system.parameter_sets else "  none (the FMUs' start values)"))
        for s in system.parameter_sets:
            bound = f"component {s.element}" if s.element else "system"
            lines.append(f"  {s.name:<20}{len(s.values):>4} values, {bound}, from {s.origin}")
    return "\n".join(lines)


# ------------------------------------------------------------------------------ plot, build
def plot_command(arguments):
    from .plots import time_plot
    from .results import read_results
    results_file = Path(arguments.results)
    columns, data = read_results(results_file)
    stem = "_".join(name.replace(".", "-") for name in arguments.variables)
    target = Path(arguments.output) if arguments.output else \
        results_file.with_name(f"{results_file.stem}_{stem}.png")
    print(time_plot(columns, data, arguments.variables, target))
    return EXIT_OK


def build_command(arguments):
    from .native_build import build_native_fmus, build_native_ssps
    from .auv_ssp import build_auv_ssps
    for path in build_auv_ssps(rebuild=True).values():
        print(path)
    for path in build_native_fmus().values():
        print(path)
    for path in build_native_ssps().values():
        print(path)
    from . import kernel
    try:  # the compiled stepping loop; without a compiler, runs use the Python loop
        print(kernel.build())
    except (OSError, subprocess.SubprocessError) as error:
        print(f"no compiled stepping loop ({error}): runs use the Python loop", file=sys.stderr)
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
