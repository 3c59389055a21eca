"""Convergence study: how far the co-simulation of the AUV system (plant + SP controller) is
from the monolithic reference (auv_cosim.reference), against the communication step, for
each coupling scheme, and adaptive stepping's error against its wall time.

    python benchmarks/convergence.py [--quick] [--stop-time S] [--steps 0.1,0.05,...]
        [--schemes default,jacobi,gauss-seidel] [--tolerances 1e-3,...]
        [--parameter-set no_disturbance|paper] [--output docs] [--name convergence]
        [--fmu-dir build/fmu]
    python benchmarks/convergence.py --from-json docs/convergence.json   # re-render only

Writes OUTPUT/NAME.md (tables), OUTPUT/NAME.png (log-log plots) and OUTPUT/NAME.json
(NAME: --name, default convergence; every measurement, so the report can be re-rendered without
re-running). The deviation of a run is the maximum over its communication points (for the
adaptive runs, its accepted steps) of |e_v - e_v_ref|, |e_h - e_h_ref| and the distance
between the positions; the reference is solved on a 1 ms grid and interpolated by cubic
spline where a run's points are off it (the adaptive ones).
"""

import argparse
import datetime
import json
import math
import os
import platform
import shlex
import sys
import tempfile
import time as clock
from pathlib import Path

import numpy as np

from auv_runs import REFERENCE_PLANT_VALUES, REPOSITORY, auv_ssps, cosimulate
from orchestrate.errors import OrchestrateError
from orchestrate.master.schemes import SCHEMES as COUPLING_SCHEMES
from orchestrate.numerics import observed_orders
from orchestrate.plotting import Y_LABEL_ROOM, fixed_layout, pyplot, save
from auv_cosim.reference import reference_closed_loop

STEP_SIZES = (0.1, 0.05, 0.02, 0.01, 0.005, 0.002, 0.001)
#: The fixed-step coupling schemes of the registry; the AUV system has no algebraic loop, so
#: a scheme that iterates loops would repeat the default one.
SCHEMES = tuple(scheme.name for scheme in COUPLING_SCHEMES if scheme.own_loop is None and not scheme.iterates_loops)
TOLERANCES = (1e-3, 1e-4, 1e-5, 1e-6)
QUICK_STOP_TIME = 60.0
#: The first step of an adaptive run (it then grows or shrinks by the error control).
ADAPTIVE_FIRST_STEP = 0.01
#: The reference's output grid: every fixed step size of the study is a multiple of it.
REFERENCE_GRID = 0.001
#: The deviation adaptive stepping must reach to pay (docs/numerics.md), in metres.
ADAPTIVE_TARGET = 1e-4
SYSTEM = "auv_sp"
QUANTITIES = ("e_v", "e_h", "position")
KEEP = ["plant.x", "plant.y", "plant.z", "controller.e_v", "controller.e_h"]


def reference_splines(parameter_set, stop_time, controller="SpController"):
    """{quantity: CubicSpline} of the reference's x, y, z, e_v, e_h; and its solve time."""
    from scipy.interpolate import CubicSpline
    started = clock.perf_counter()
    reference = reference_closed_loop(controller, plant_values=REFERENCE_PLANT_VALUES[parameter_set],
                                      stop_time=stop_time, output_step=REFERENCE_GRID)
    solve_time = clock.perf_counter() - started
    return {name: CubicSpline(reference["time"], reference[name])
            for name in ("x", "y", "z", "e_v", "e_h")}, solve_time


def deviations(auv, reference):
    """Maximum |e_v - ref|, |e_h - ref| and position distance over the run's rows."""
    time = auv.time
    e_v = np.abs(auv["e_v"] - reference["e_v"](time))
    e_h = np.abs(auv["e_h"] - reference["e_h"](time))
    position = np.sqrt(sum((auv[name] - reference[name](time)) ** 2
                           for name in ("x", "y", "z")))
    return {"e_v": float(e_v.max()), "e_h": float(e_h.max()), "position": float(position.max())}


def measure(ssp, parameter_set, stop_time, reference, **run):
    """One run's deviations, wall time and step statistics; a failed run says why."""
    try:
        auv, wall_time, statistics = cosimulate(ssp, parameter_set, stop_time, keep=KEEP, **run)
    except OrchestrateError as error:
        return {**run, "status": "failed", "error": " ".join(str(error).split())}
    return {**run, "status": "ok", "wall_time": wall_time, "rows": len(auv.time),
            **deviations(auv, reference), **statistics}


def run_study(parameter_set, stop_time, step_sizes, schemes, tolerances, fmu_dir=None, log=print):
    with tempfile.TemporaryDirectory(prefix="convergence_") as scratch:
        ssp = auv_ssps(scratch, fmu_dir)[SYSTEM]
        reference, solve_time = reference_splines(parameter_set, stop_time)
        log(f"reference solved in {solve_time:.1f} s")
        runs = []
        # the step sizes outermost, so the schemes of one step size meet the same machine load
        for step_size in step_sizes:
            for scheme in schemes:
                runs.append(measure(ssp, parameter_set, stop_time, reference,
                                    algorithm=scheme, step_size=step_size))
                log(describe(runs[-1]))
        for tolerance in tolerances:
            runs.append(measure(ssp, parameter_set, stop_time, reference, algorithm="adaptive",
                                step_size=ADAPTIVE_FIRST_STEP, tolerance=tolerance))
            log(describe(runs[-1]))
    return {"date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
            "machine": machine(), "system": SYSTEM, "parameter_set": parameter_set,
            "stop_time": stop_time, "reference_solve_time": solve_time, "runs": runs}


def machine():
    load = os.getloadavg() if hasattr(os, "getloadavg") else None
    return {"platform": platform.platform(), "python": platform.python_version(),
            "cpus": os.cpu_count(), "load_average_at_end": load and [round(x, 2) for x in load]}


def describe(run):
    label = (f"adaptive tol {run['tolerance']:g}" if run["algorithm"] == "adaptive"
             else f"{run['algorithm']} h={run['step_size']:g}")
    if run["status"] != "ok":
        return f"{label}: failed: {run['error']}"
    return (f"{label}: {run['wall_time']:.1f} s, e_v {run['e_v']:.3g}, e_h {run['e_h']:.3g}, "
            f"position {run['position']:.3g} m")


# ------------------------------------------------------------------------------ report
def fixed_runs(study, scheme):
    return [r for r in study["runs"] if r["algorithm"] == scheme]


def adaptive_runs(study):
    return [r for r in study["runs"] if r["algorithm"] == "adaptive"]


def number(value, digits=3):
    return "-" if value is None else f"{value:.{digits}g}"


def worst(run):
    return max(run[q] for q in QUANTITIES) if run["status"] == "ok" else None


def markdown(study, figure_name="convergence.png"):
    scenario = ("disturbances off (parameter set `no_disturbance`)" if study["parameter_set"] ==
                "no_disturbance" else f"parameter set `{study['parameter_set']}`")
    lines = [
        "# Convergence of the co-simulation to the monolithic reference",
        "",
        f"Measured {study['date']} by `{study.get('command', 'python benchmarks/convergence.py')}`"
        f" on {study['machine']['platform']}, {study['machine']['cpus']} CPUs, Python "
        f"{study['machine']['python']}; load average at the end "
        f"{study['machine']['load_average_at_end']}. The machine is shared: wall times are "
        "indicative (each is one run), deviations are exact and repeatable.",
        "",
        f"System `{study['system']}` (AuvPlant + SpController), {study['stop_time']:g} s, "
        f"{scenario}. The reference is the same closed loop as one ODE with the controller "
        "acting continuously (`auv_cosim.reference`, DOP853 at rtol = atol = 1e-10, solved "
        f"in {study['reference_solve_time']:.0f} s). Deviation: the maximum over the run's "
        "communication points of |e_v - e_v,ref|, |e_h - e_h,ref| and the distance between "
        "the positions (m). Order: log(E(h1)/E(h2)) / log(h1/h2) between successive steps. "
        "Wall time: `master.simulate` (instantiation to termination), rows kept in memory.",
        "",
        f"![deviation against step and against wall time]({figure_name})",
        "",
    ]
    for scheme in SCHEMES:
        runs = fixed_runs(study, scheme)
        if not runs:
            continue
        lines += [f"## `{scheme}`", "",
                  "| h [s] | wall [s] | max dev. e_v [m] | order | max dev. e_h [m] | order "
                  "| max dev. position [m] | order |",
                  "|---:|---:|---:|---:|---:|---:|---:|---:|"]
        ok = [r for r in runs if r["status"] == "ok"]
        orders = {q: dict(zip([r["step_size"] for r in ok], observed_orders(
            [r["step_size"] for r in ok], [r[q] for r in ok]))) for q in QUANTITIES}
        for r in runs:
            if r["status"] != "ok":
                lines.append(f"| {r['step_size']:g} | failed: {r['error'][:80]} ||||||")
                continue
            cells = [f"{r['step_size']:g}", f"{r['wall_time']:.1f}"]
            for q in QUANTITIES:
                cells += [f"{r[q]:.3e}", number(orders[q][r["step_size"]], 2)]
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    lines += adaptive_section(study)
    return "\n".join(lines) + "\n"


def adaptive_section(study):
    runs = adaptive_runs(study)
    if not runs:
        return []
    lines = ["## Adaptive stepping (`--algorithm adaptive`)", "",
             f"Step doubling with rollback, first step {ADAPTIVE_FIRST_STEP:g} s, the default "
             "step bounds (1e-6 s .. 100 x the first step).", "",
             "| tolerance | wall [s] | steps accepted | rejected | smallest step [s] "
             "| largest step [s] | max dev. e_v [m] | max dev. e_h [m] | max dev. position [m] |",
             "|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in runs:
        if r["status"] != "ok":
            lines.append(f"| {r['tolerance']:g} | failed: {r['error'][:80]} ||||||||")
            continue
        lines.append(f"| {r['tolerance']:g} | {r['wall_time']:.1f} | {r['steps_accepted']} | "
                     f"{r['steps_rejected']} | {number(r['smallest_step'])} | "
                     f"{number(r['largest_step'])} | {r['e_v']:.3e} | {r['e_h']:.3e} | "
                     f"{r['position']:.3e} |")
    lines += ["", target_verdict(study), ""]
    return lines


def target_verdict(study):
    """The target: adaptive reaching 1e-4 m in less wall time than fixed 1 ms."""
    fixed = [r for r in fixed_runs(study, "default") if r["status"] == "ok" and
             math.isclose(r["step_size"], 0.001)]
    reaching = [r for r in adaptive_runs(study) if r["status"] == "ok" and
                worst(r) <= ADAPTIVE_TARGET]
    if not fixed:
        return "Target (adaptive to 1e-4 m faster than fixed 1 ms): not assessed, no 1 ms run."
    fixed = fixed[0]
    head = (f"Fixed 1 ms (`default`): {fixed['wall_time']:.1f} s wall, worst deviation "
            f"{worst(fixed):.2e} m. ")
    if not reaching:
        return head + ("Target (adaptive reaching 1e-4 m in e_v, e_h and position in less wall "
                       "time than fixed 1 ms): **not met**, no tolerance tried reaches 1e-4 m.")
    best = min(reaching, key=lambda r: r["wall_time"])
    met = best["wall_time"] < fixed["wall_time"]
    return head + (f"The fastest adaptive run within 1e-4 m (tolerance {best['tolerance']:g}, "
                   f"worst deviation {worst(best):.2e} m) took {best['wall_time']:.1f} s: target "
                   f"**{'met' if met else 'not met'}** "
                   f"({best['wall_time'] / fixed['wall_time']:.2f} x the fixed 1 ms wall time).")


def plot(study, target):
    plt = pyplot()
    figure, (by_step, by_wall) = plt.subplots(1, 2, figsize=(12, 4.8))
    colors = dict(zip(SCHEMES, ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink")))
    for scheme in SCHEMES:
        runs = [r for r in fixed_runs(study, scheme) if r["status"] == "ok"]
        if not runs:
            continue
        steps = [r["step_size"] for r in runs]
        for quantity, style in zip(QUANTITIES, ("--", ":", "-")):
            by_step.loglog(steps, [r[quantity] for r in runs], style, marker="o", markersize=3,
                           color=colors[scheme], label=f"{scheme}: {quantity}")
        by_wall.loglog([r["wall_time"] for r in runs], [worst(r) for r in runs], "-o",
                       markersize=3, color=colors[scheme], label=f"fixed step, {scheme}")
    default = [r for r in fixed_runs(study, "default") if r["status"] == "ok"]
    if default:
        h = np.array([r["step_size"] for r in default])
        anchor = default[-1]["position"] / h[-1]
        by_step.loglog(h, anchor * h, color="0.6", linewidth=0.8, label="slope 1")
    adaptive = [r for r in adaptive_runs(study) if r["status"] == "ok"]
    if adaptive:
        by_wall.loglog([r["wall_time"] for r in adaptive], [worst(r) for r in adaptive], "-s",
                       color="tab:red", markersize=4, label="adaptive")
        for r in adaptive:
            by_wall.annotate(f"tol {r['tolerance']:g}", (r["wall_time"], worst(r)),
                             textcoords="offset points", xytext=(5, 3), fontsize=7)
    for r in default:
        by_wall.annotate(f"{r['step_size']:g} s", (r["wall_time"], worst(r)),
                         textcoords="offset points", xytext=(-10, -10), fontsize=7, color="tab:blue")
    by_wall.axhline(ADAPTIVE_TARGET, color="0.6", linewidth=0.8, linestyle="--")
    by_step.set(xlabel="communication step h [s]", ylabel="max deviation from reference [m]",
                title=f"deviation against step ({study['stop_time']:g} s)")
    by_wall.set(xlabel="wall time [s]", ylabel="worst of e_v, e_h, position deviation [m]",
                title="deviation against wall time")
    for axes in (by_step, by_wall):
        axes.grid(True, which="both", alpha=0.3)
    by_step.legend(fontsize=6, ncol=3)
    by_wall.legend(fontsize=7)
    fixed_layout(figure, right=0.6, top=0.35, wgap=Y_LABEL_ROOM)  # right: the annotations past the last point
    return save(figure, target)


def write_report(study, output, name="convergence"):
    output = Path(output)
    output.mkdir(parents=True, exist_ok=True)
    (output / f"{name}.json").write_text(json.dumps(study, indent=1) + "\n")
    plot(study, output / f"{name}.png")
    (output / f"{name}.md").write_text(markdown(study, f"{name}.png"))
    return [output / f"{name}.{suffix}" for suffix in ("md", "png", "json")]


def numbers(text, kind=float):
    return tuple(kind(item) for item in text.split(",") if item)


def report_folder(arguments):
    """Where the report goes: --output, else docs/ (the committed report) for a full study and
    build/convergence-quick/ for --quick or a shortened one."""
    if arguments.output:
        return arguments.output
    shortened = arguments.quick or arguments.stop_time not in (None, 600.0)
    return str(REPOSITORY / ("build/convergence-quick" if shortened else "docs"))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true",
                        help=f"a {QUICK_STOP_TIME:g} s run instead of 600 s (a few minutes)")
    parser.add_argument("--stop-time", type=float, help="default 600 (60 with --quick)")
    parser.add_argument("--steps", type=numbers, default=STEP_SIZES, metavar="H,H,...")
    parser.add_argument("--schemes", type=lambda text: numbers(text, str), default=SCHEMES,
                        metavar="A,B,...")
    parser.add_argument("--tolerances", type=numbers, default=TOLERANCES, metavar="TOL,...",
                        help="adaptive tolerances (empty string: none)")
    parser.add_argument("--parameter-set", default="no_disturbance", choices=list(REFERENCE_PLANT_VALUES))
    parser.add_argument("--output", metavar="DIR",
                        help="default docs/ for the full study; build/convergence-quick/ with --quick, "
                             "so a quick look never replaces the committed report")
    parser.add_argument("--name", default="convergence",
                        help="base name of the files written (default convergence)")
    parser.add_argument("--fmu-dir", metavar="DIR", help="the FMUs (default build/fmu, built if missing)")
    parser.add_argument("--from-json", metavar="JSON", help="re-render a stored study, run nothing")
    arguments = parser.parse_args(argv)
    if arguments.from_json:
        study = json.loads(Path(arguments.from_json).read_text())
    else:
        unknown = [s for s in arguments.schemes if s not in SCHEMES]
        if unknown:
            parser.error(f"unknown scheme {', '.join(unknown)}")
        stop_time = arguments.stop_time or (QUICK_STOP_TIME if arguments.quick else 600.0)
        study = run_study(arguments.parameter_set, stop_time, sorted(arguments.steps, reverse=True),
                          arguments.schemes, arguments.tolerances, arguments.fmu_dir,
                          log=lambda text: print(text, flush=True))
        study["command"] = shlex.join(["python", "benchmarks/convergence.py",
                                       *(sys.argv[1:] if argv is None else argv)])
    for path in write_report(study, report_folder(arguments), arguments.name):
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
