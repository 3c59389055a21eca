"""The paper's figures of an AUV run (matplotlib, Agg): the path, the errors and velocities,
the torques, and the disturbances with the controller's estimates; and a comparison of
several runs overlaid."""

from functools import partial
from pathlib import Path

import numpy as np

from orchestrate.plotting import (DIMENSIONLESS, Y_LABEL_ROOM, axis_label, display_unit, draw_in_parallel, drawn,
                                  fixed_layout, pyplot, save)

#: Outputs an AUV run must have for the paper's four figures.
AUV_VARIABLES = ("x", "y", "z", "psi", "v", "w", "q", "r", "e_v", "e_h", "theta_e", "psi_e",
                 "tau_q", "tau_r", "d_q", "d_r")
AXES = ("q", "r")
AUV_FIGURES = ("path.png", "errors_velocities.png", "torques.png", "disturbances.png")
#: The gap between two columns of panels, inches: the right one's y tick labels and y label.
COLUMN_GAP = Y_LABEL_ROOM + 0.1


def path_point(run):
    """The path point each row was following, from the recorded errors: the orthogonal
    projection satisfies (x - x_p, y - y_p) = e_h (-sin psi_p, cos psi_p), psi_p = psi - psi_e,
    and z_p = z - e_v. So the reference is drawn for any path type, with no parameters."""
    psi_p = run["psi"] - run["psi_e"]
    return (run["x"] + run["e_h"] * np.sin(psi_p), run["y"] - run["e_h"] * np.cos(psi_p),
            run["z"] - run["e_v"])


def auv_figures(run, folder):
    """Write the paper's four figures of ``run`` (an AuvRun) into ``folder``, drawn side by
    side on the machine's cores (orchestrate.plotting.draw_in_parallel); their paths. Every
    curve is drawn decimated (orchestrate.plotting.drawn: each coordinate's extrema kept)."""
    folder = Path(folder)
    drawings = dict(zip(AUV_FIGURES, (path_figure, errors_velocities_figure, torques_figure, disturbances_figure)))
    # dealt out in turn to the processes: in this order two processes get shares of about
    # the same cost (the 8-panel figure and the torques; the 3D path and the disturbances)
    order = ("errors_velocities.png", "path.png", "torques.png", "disturbances.png")
    drawn = set(draw_in_parallel([(partial(drawings[name], run), folder / name) for name in order]))
    return [folder / name for name in AUV_FIGURES if folder / name in drawn]  # all, unless a signal came


#: The torques' opening seconds get a panel of their own: the initial errors command torques
#: some ten times the steady ones, which would flatten the rest at a shared scale.
TORQUE_TRANSIENT = 10.0
#: Room above the panels for a figure's title line (controller and parameter set), inches.
TITLE_ROOM = 0.3


def title(run):
    """Which run a figure shows: the controller (its registry label and FMU) and the
    parameter sets applied, so figures of two runs are never mistaken for each other."""
    model = run.controller_model
    sets = ", ".join(run.result.parameter_sets) or "none"
    return f"{model.label or model.name} ({run.result.models[run.controller]}), parameter set {sets}"


def output_label(run, name):
    """``name [unit]`` with the unit the FMU declares for that output."""
    return axis_label(name, run.unit(name))


def titled(figure, run):
    figure.suptitle(title(run), fontsize=11, y=1.0 - 0.08 / figure.get_size_inches()[1], va="top")


def path_figure(run, target):
    """The 3D path with its horizontal and vertical projections: the AUV's track, the
    reference path drawn over it (thinner, so it shows where the two coincide), the start
    and the end marked."""
    plt = pyplot()
    x, y, z = run["x"], run["y"], run["z"]
    x_p, y_p, z_p = path_point(run)
    t = run.time
    figure = plt.figure(figsize=(13, 4.8))
    # a fixed grid, the 3D panel the wider (its cube is drawn inside its box)
    grid = figure.add_gridspec(1, 3, width_ratios=(1.1, 1, 1), left=0.0, right=0.985, bottom=0.12,
                               top=0.86, wspace=0.3)
    ends = (f"start, t = {t[0]:g} s", f"end, t = {t[-1]:g} s")

    def draw(axes, auv, reference):
        axes.plot(*auv, color="tab:blue", linewidth=2.0, label="AUV", zorder=2)
        axes.plot(*reference, color="k", linestyle="--", linewidth=0.8, label="reference path", zorder=3)
        axes.plot(*[[c[0]] for c in auv], "o", color="tab:green", markersize=6, label=ends[0], zorder=4)
        axes.plot(*[[c[-1]] for c in auv], "s", color="tab:red", markersize=6, label=ends[1], zorder=4)

    axes = figure.add_subplot(grid[0, 0], projection="3d")
    draw(axes, drawn(x, y, z), drawn(x_p, y_p, z_p))
    axes.invert_zaxis()  # z is positive down
    axes.set(xlabel=output_label(run, "x"), ylabel=output_label(run, "y"), zlabel=output_label(run, "z"),
             title="3D path")
    axes.xaxis.labelpad = axes.yaxis.labelpad = 7  # clear of the tick labels at the cube's corner
    axes.legend(loc="upper left", fontsize=7)
    for position, (a, b, a_p, b_p, names, panel_title) in enumerate((
            (x, y, x_p, y_p, ("x", "y"), "horizontal projection"),
            (x, z, x_p, z_p, ("x", "z"), "vertical projection")), start=2):
        axes = figure.add_subplot(grid[0, position - 1])
        draw(axes, drawn(a, b), drawn(a_p, b_p))
        axes.set(xlabel=output_label(run, names[0]), ylabel=output_label(run, names[1]), title=panel_title)
        if position == 2:
            axes.set_aspect("equal", adjustable="datalim")
        else:
            axes.invert_yaxis()
        axes.grid(True, alpha=0.3)
        axes.legend(fontsize=7)
    titled(figure, run)
    return save(figure, target)


def errors_velocities_figure(run, target):
    """e_v, e_h, theta_e, psi_e beside v, w, q, r."""
    t = run.time
    figure, axes = pyplot().subplots(4, 2, figsize=(12, 10.3), sharex=True)
    for row, (error, velocity) in enumerate((("e_v", "v"), ("e_h", "w"), ("theta_e", "q"), ("psi_e", "r"))):
        for column, name in enumerate((error, velocity)):
            axes[row, column].plot(*drawn(t, run[name]), linewidth=1)
            axes[row, column].set_ylabel(output_label(run, name))
            axes[row, column].grid(True, alpha=0.3)
    axes[0, 0].set_title("path-following errors")
    axes[0, 1].set_title("velocities")
    for column in range(2):
        axes[3, column].set_xlabel("t [s]")
    fixed_layout(figure, right=0.2, top=0.35 + TITLE_ROOM, wgap=COLUMN_GAP, hgap=0.2)
    titled(figure, run)
    return save(figure, target)


def torques_figure(run, target):
    """tau_q, tau_r: the first TORQUE_TRANSIENT seconds in a narrow panel of their own, the
    rest beside it at the scale of the steady torques (where their smoothness shows)."""
    t = run.time
    split = min(TORQUE_TRANSIENT, 0.25 * (t[-1] - t[0])) + t[0]
    opening, rest = t <= split, t >= split
    figure, axes = pyplot().subplots(2, 2, figsize=(10, 6.3), width_ratios=(1, 3))
    for row, name in enumerate(("tau_q", "tau_r")):
        values = run[name]
        for column, shown in enumerate((opening, rest)):
            axes[row, column].plot(*drawn(t[shown], values[shown]), linewidth=1)
            axes[row, column].grid(True, alpha=0.3)
            axes[row, column].set_ylabel(output_label(run, name))
    axes[0, 0].set_title(f"first {split - t[0]:g} s", fontsize=10)
    axes[0, 1].set_title(f"from {split:g} s on", fontsize=10)
    for column in range(2):
        axes[1, column].set_xlabel("t [s]")
        axes[0, column].sharex(axes[1, column])
        axes[0, column].tick_params(labelbottom=False)
    fixed_layout(figure, right=0.2, top=0.35 + TITLE_ROOM, wgap=COLUMN_GAP, hgap=0.2)
    titled(figure, run)
    return save(figure, target)


def disturbances_figure(run, target):
    """d_q, d_r against the controller's estimates, where it declares them."""
    t = run.time
    controller = run.controller_model.label or run.controller_model.name
    figure, axes = pyplot().subplots(2, 1, figsize=(9, 6.3), sharex=True)
    for row, axis in enumerate(AXES):
        axes[row].plot(*drawn(t, run[f"d_{axis}"]), linewidth=1, label=f"d_{axis}, applied by the plant")
        estimate = run.estimate(axis)
        if estimate is not None:
            axes[row].plot(*drawn(t, estimate[0]), "--", linewidth=1, label=f"the {controller}'s estimate")
        axes[row].set_ylabel(output_label(run, f"d_{axis}"))
        axes[row].grid(True, alpha=0.3)
        axes[row].legend(fontsize=8)
    axes[0].set_title("disturbances" + (" and the controller's estimates"
                                        if run.controller_model.estimates else
                                        f" (the {controller} declares no estimate)"), fontsize=10)
    axes[1].set_xlabel("t [s]")
    fixed_layout(figure, right=0.2, top=0.35 + TITLE_ROOM, hgap=0.2)
    titled(figure, run)
    return save(figure, target)


def controller_comparison(runs, target, steady_from=None):
    """One figure of several AUV runs overlaid, e.g. two controllers on the same disturbance
    realization: e_v, e_h, tau_q, tau_r and the disturbance estimates' errors against time,
    and with ``steady_from`` (s) a last row of e_v, e_h from then on, at a scale where the
    steady-state errors show. ``runs``: {label: AuvRun}."""
    plt = pyplot()
    rows = 3 if steady_from is None else 4
    figure, axes = plt.subplots(rows, 2, figsize=(12, 2.9 * rows))
    for label, run in runs.items():
        t = run.time
        panels = [(name, run[name], run.unit(name)) for name in ("e_v", "e_h", "tau_q", "tau_r")]
        for axis in AXES:
            estimate = run.estimate(axis)
            if estimate is not None:
                panels.append((f"estimate - d_{axis}", estimate[0] - run[f"d_{axis}"], run.unit(f"d_{axis}")))
        for panel, (name, values, unit) in zip(axes.flat, panels):
            panel.plot(t, values, linewidth=0.8, label=label)
            panel.set_ylabel(axis_label(name, unit))
        if steady_from is not None:
            steady = t >= steady_from
            for panel, name in zip(axes[3], ("e_v", "e_h")):
                panel.plot(t[steady], run[name][steady], linewidth=0.8, label=label)
                panel.set_ylabel(f"{name} from {steady_from:g} s [m]")
    for panel in axes.flat:
        panel.grid(True, alpha=0.3)
        panel.legend(fontsize=7)
        panel.set_xlabel("t [s]")
    fixed_layout(figure, right=0.2, top=0.2, wgap=COLUMN_GAP, hgap=0.6)
    return save(figure, target)


def actuator_figure(runs, limit, target, until=None):
    """Windup made visible: for each AUV run of ``runs`` ({label: AuvRun}, a column each),
    the commanded torques (the controller's tau_q, tau_r) against the applied ones (the
    plant's tau_q_applied, tau_r_applied) with the limit +/- ``limit`` (N m), on a symmetric
    log scale (commands of thousands of N m beside a 13 N m actuator), and e_v, e_h; the
    first ``until`` s (default all)."""
    plt = pyplot()
    figure, axes = plt.subplots(3, len(runs), figsize=(6.2 * len(runs), 9), sharex=True, squeeze=False)
    for column, (label, run) in enumerate(runs.items()):
        t = run.time
        shown = slice(None) if until is None else t <= until
        for row, axis in enumerate(AXES):
            panel = axes[row, column]
            panel.plot(t[shown], run[f"tau_{axis}"][shown], linewidth=0.8, label=f"tau_{axis} commanded")
            panel.plot(t[shown], run[f"tau_{axis}_applied"][shown], linewidth=1.0, label=f"tau_{axis} applied")
            for sign in (-1, 1):
                panel.axhline(sign * limit, color="k", linestyle=":", linewidth=0.8)
            panel.set_yscale("symlog", linthresh=limit)
            panel.set_ylabel(output_label(run, f"tau_{axis}"))
            panel.legend(fontsize=7, loc="upper right")
        for name in ("e_v", "e_h"):
            axes[2, column].plot(t[shown], run[name][shown], linewidth=1, label=name)
        axes[2, column].set_ylabel("error [m]")
        axes[2, column].set_xlabel("t [s]")
        axes[2, column].legend(fontsize=7)
        axes[0, column].set_title(f"{label}: commanded and applied (limit ±{limit:g} {display_unit('N.m')})", fontsize=10)
        for panel in axes[:, column]:
            panel.grid(True, alpha=0.3)
    fixed_layout(figure, right=0.2, top=0.35, wgap=COLUMN_GAP, hgap=0.2)
    return save(figure, target)


def noise_study_figure(summaries, no_noise, paper_slot, target):
    """The smoothness ratio against the noise's hold time: for each torque of ``summaries``
    ({torque: studies.ratio_summary}), SP / backstepping total variation, the median over the
    seeds (line) and their range (band) for each distribution, the ratio 1 (the verdict
    flips), the ratio without noise (``no_noise``: {torque: ratio}) and the default hold
    ``paper_slot`` (s)."""
    plt = pyplot()
    figure, axes = plt.subplots(1, len(summaries), figsize=(6.2 * len(summaries), 4.4), squeeze=False)
    for panel, (torque, summary) in zip(axes[0], summaries.items()):
        for distribution, series in summary.items():
            line, = panel.plot(series["holds"], series["median"], marker="o", markersize=3,
                               label=f"{distribution} noise, median over seeds")
            panel.fill_between(series["holds"], series["min"], series["max"], color=line.get_color(), alpha=0.2)
        panel.axhline(1.0, color="k", linewidth=0.8)
        panel.axhline(no_noise[torque], color="0.4", linestyle="--", linewidth=0.9,
                      label=f"without noise ({no_noise[torque]:.2f})")
        panel.axvline(paper_slot, color="0.4", linestyle=":", linewidth=0.9, label=f"default hold, {paper_slot:g} s")
        panel.set_xscale("log")
        panel.set_xlabel("noise hold time (slot) [s]")
        panel.set_ylabel(f"total variation of {torque}, SP / backstepping [{DIMENSIONLESS}]")
        panel.set_title(f"{torque}: above 1 the SP torque is the rougher one", fontsize=10)
        panel.grid(True, alpha=0.3, which="both")
        panel.legend(fontsize=7)
    fixed_layout(figure, right=0.2, top=0.35, wgap=COLUMN_GAP)
    return save(figure, target)


#: How each run of a gain map is drawn: (marker, colour, legend label), by outcome.
MAP_OUTCOMES = {"converged": ("o", "tab:green", "run converged (in the band after the transient)"),
                "settled": ("D", "tab:olive", "run settled, after the transient's end"),
                "ok": ("s", "tab:orange", "run ended, not settled"),
                "left_region": ("x", "tab:red", "run left the law's region"),
                "diverged": ("v", "k", "run diverged or failed")}


def gain_condition_figure(runs, conditions, target, samples=120, printed=None):
    """The runs of a k1 x k2 map against the paper's gain conditions. ``runs``: [(k1, k2,
    outcome, settling time or None)], outcome a key of MAP_OUTCOMES; ``conditions(k1, k2)``:
    a gain_conditions.GainConditions; ``printed(k1, k2)``: the same over the paper's printed
    speed ranges, or None. Shaded where [50]-[51] hold, darker where [50]-[53] do; a dashed
    line around where [50]-[53] hold over the printed speeds; hatched where |k e| < pi/2
    holds at the start but not over the analysis' bounds; the runs as markers, with their
    settling time."""
    plt = pyplot()
    figure, panel = plt.subplots(figsize=(7.4, 5.6))
    k1s = [run[0] for run in runs]
    k2s = [run[1] for run in runs]
    grid_k1 = np.geomspace(min(k1s) / 1.5, max(k1s) * 1.5, samples)
    grid_k2 = np.geomspace(min(k2s) / 1.5, max(k2s) * 1.5, samples)
    found = [[conditions(a, b) for a in grid_k1] for b in grid_k2]
    held = {name: np.array([[getattr(c, name) for c in row] for row in found], dtype=float)
            for name in ("conditions_50_51", "conditions_50_53", "quarter_turn_at_start", "quarter_turn_over_the_bounds")}
    panel.contourf(grid_k1, grid_k2, held["conditions_50_51"], levels=[0.5, 1.5], colors=["tab:blue"], alpha=0.18)
    panel.contourf(grid_k1, grid_k2, held["conditions_50_53"], levels=[0.5, 1.5], colors=["tab:blue"], alpha=0.3)
    panel.contourf(grid_k1, grid_k2, held["quarter_turn_at_start"] - held["quarter_turn_over_the_bounds"],
                   levels=[0.5, 1.5], colors="none", hatches=["//"])
    panel.contour(grid_k1, grid_k2, held["quarter_turn_at_start"], levels=[0.5], colors="k", linewidths=1.0)
    handles = [plt.Rectangle((0, 0), 1, 1, color="tab:blue", alpha=0.18, label="[50]-[51] hold"),
               plt.Rectangle((0, 0), 1, 1, color="tab:blue", alpha=0.45, label="[50]-[53] hold"),
               plt.Rectangle((0, 0), 1, 1, fill=False, hatch="//", label="|k e| < pi/2 at the start only, not over the bounds"),
               plt.Line2D([], [], color="k", linewidth=1.0, label="|k1 e_v(0)| or |k2 e_h(0)| = pi/2")]
    if printed is not None:
        over_printed = np.array([[printed(a, b).conditions_50_53 for a in grid_k1] for b in grid_k2], dtype=float)
        if over_printed.any():
            panel.contour(grid_k1, grid_k2, over_printed, levels=[0.5], colors="tab:purple", linewidths=1.2,
                          linestyles="--")
        handles.append(plt.Line2D([], [], color="tab:purple", linewidth=1.2, linestyle="--",
                                  label="[50]-[53], the paper's U_1, U_2 ranges"))
    for outcome, (marker, colour, label) in MAP_OUTCOMES.items():
        chosen = [run for run in runs if run[2] == outcome]
        if chosen:
            handles.append(panel.scatter([r[0] for r in chosen], [r[1] for r in chosen], marker=marker,
                                         color=colour, s=36, label=label, zorder=3))
        for k1, k2, _, settling in chosen:
            if settling is not None:
                panel.annotate(f"{settling:.0f} s", (k1, k2), textcoords="offset points", xytext=(4, 4), fontsize=6)
    panel.set_xscale("log")
    panel.set_yscale("log")
    panel.set_xlabel("k1 [rad/m]")
    panel.set_ylabel("k2 [rad/m]")
    panel.set_title("SP controller: the paper's gain conditions against the runs", fontsize=10)
    panel.legend(handles=handles, fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    fixed_layout(figure, right=3.2, top=0.35)
    return save(figure, target)


def steady_error_figure(distributions, band, target):
    """The distribution of the steady error over a robustness study: for each controller of
    ``distributions`` ({label: studies.steady_error_distribution}) the share of its runs with
    a steady error at most x (an empirical distribution function, log x), and the band (m)."""
    plt = pyplot()
    figure, panel = plt.subplots(figsize=(7.0, 4.4))
    for label, found in distributions.items():
        errors = found["errors"]
        if errors:
            shares = np.arange(1, len(errors) + 1) / found["runs"]
            panel.step(errors, shares, where="post", label=f"{label} ({found['in_band']} of {found['runs']} in the band)")
    panel.axvline(band, color="k", linestyle=":", linewidth=0.9, label=f"band {band:g} m")
    panel.set_xscale("log")
    panel.set_ylim(0.0, 1.02)
    panel.set_xlabel("largest |e_v|, |e_h| after the transient [m]")
    panel.set_ylabel(f"share of the runs [{DIMENSIONLESS}]")
    panel.set_title("independent +/-20 % errors of the plant's hydrodynamic coefficients", fontsize=10)
    panel.grid(True, alpha=0.3, which="both")
    panel.legend(fontsize=7, loc="lower right")
    fixed_layout(figure, right=0.25, top=0.35)
    return save(figure, target)
