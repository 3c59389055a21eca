"""PNG plots of a run's results (matplotlib, Agg): the paper's four figures for an AUV
path-following system, a time plot of chosen variables for any system."""

from pathlib import Path

import numpy as np

from .errors import OrchestrateError

#: Variables an AUV path-following result must have for the paper's figures.
AUV_VARIABLES = ("x", "y", "z", "psi", "v", "w", "q", "r", "e_v", "e_h", "theta_e", "psi_e",
                 "tau_q", "tau_r", "d_q", "d_r")
#: A controller's disturbance estimate per axis: (variable, sign, label); the SP controller's
#: is -tau_2 (its ESO), the backstepping controller's d_estimate.
DISTURBANCE_ESTIMATES = {axis: ((f"tau_{axis}2", -1.0, f"-tau_{axis}2 (ESO estimate)"),
                                (f"d_{axis}_estimate", 1.0, f"d_{axis}_estimate"))
                         for axis in ("q", "r")}
AUV_FIGURES = ("path.png", "errors_velocities.png", "torques.png", "disturbances.png")


def pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def column_index(columns, name):
    """The column of ``name``: an exact "component.variable", else the first column whose
    variable part is ``name`` (a connected input repeats its output: either will do)."""
    if name in columns:
        return columns.index(name)
    for i, column in enumerate(columns):
        if column.rpartition(".")[2] == name:
            return i
    return None


def series(columns, data, name):
    i = column_index(columns, name)
    if i is None:
        raise OrchestrateError(f"results have no variable '{name}' (columns: {', '.join(columns[1:])})")
    return data[:, i]


def is_auv_result(columns):
    return all(column_index(columns, name) is not None for name in AUV_VARIABLES) and \
        all(disturbance_estimate(columns, None, axis) is not None for axis in DISTURBANCE_ESTIMATES)


def disturbance_estimate(columns, data, axis):
    """(values, label) of the controller's estimate of d_``axis``, None if it has none
    (values None when ``data`` is)."""
    for name, sign, label in DISTURBANCE_ESTIMATES[axis]:
        i = column_index(columns, name)
        if i is not None:
            return (None if data is None else sign * data[:, i]), label
    return None


def path_point(columns, data):
    """The path point each row was following, from the recorded errors: the orthogonal
    projection satisfies (x - x_p, y - y_p) = e_h (-sin psi_p, cos psi_p), psi_p = psi - psi_e,
    and z_p = z - e_v. So the reference is drawn for any path type, with no parameters."""
    get = lambda name: series(columns, data, name)  # noqa: E731
    psi_p = get("psi") - get("psi_e")
    return (get("x") + get("e_h") * np.sin(psi_p), get("y") - get("e_h") * np.cos(psi_p),
            get("z") - get("e_v"))


def auv_figures(columns, data, folder):
    """Write the paper's four figures into ``folder``; returns their paths."""
    plt = pyplot()
    folder = Path(folder)
    get = lambda name: series(columns, data, name)  # noqa: E731
    t = data[:, 0]
    x, y, z = get("x"), get("y"), get("z")
    x_p, y_p, z_p = path_point(columns, data)
    written = []

    figure = plt.figure(figsize=(13, 4.5))
    axes = figure.add_subplot(1, 3, 1, projection="3d")
    axes.plot(x_p, y_p, z_p, "k--", linewidth=1, label="reference path")
    axes.plot(x, y, z, "b", linewidth=1.2, label="AUV")
    axes.invert_zaxis()  # z is positive down
    axes.set(xlabel="x [m]", ylabel="y [m]", zlabel="z [m]", title="3D path")
    axes.legend(loc="upper left", fontsize=8)
    for position, (a, b, a_p, b_p, labels, title) in enumerate((
            (x, y, x_p, y_p, ("x [m]", "y [m]"), "horizontal projection"),
            (x, z, x_p, z_p, ("x [m]", "z [m]"), "vertical projection")), start=2):
        axes = figure.add_subplot(1, 3, position)
        axes.plot(a_p, b_p, "k--", linewidth=1, label="reference path")
        axes.plot(a, b, "b", linewidth=1.2, label="AUV")
        axes.set(xlabel=labels[0], ylabel=labels[1], title=title)
        if position == 2:
            axes.set_aspect("equal", adjustable="datalim")
        else:
            axes.invert_yaxis()
        axes.grid(True, alpha=0.3)
        axes.legend(fontsize=8)
    written.append(save(figure, folder / AUV_FIGURES[0]))

    figure, axes = plt.subplots(4, 2, figsize=(12, 10), sharex=True)
    for row, (error, unit_e, velocity, unit_v) in enumerate((
            ("e_v", "m", "v", "m/s"), ("e_h", "m", "w", "m/s"),
            ("theta_e", "rad", "q", "rad/s"), ("psi_e", "rad", "r", "rad/s"))):
        for column, (name, unit) in enumerate(((error, unit_e), (velocity, unit_v))):
            axes[row, column].plot(t, get(name), linewidth=1)
            axes[row, column].set_ylabel(f"{name} [{unit}]")
            axes[row, column].grid(True, alpha=0.3)
    axes[0, 0].set_title("path-following errors")
    axes[0, 1].set_title("velocities")
    for column in range(2):
        axes[3, column].set_xlabel("t [s]")
    written.append(save(figure, folder / AUV_FIGURES[1]))

    figure, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for row, name in enumerate(("tau_q", "tau_r")):
        axes[row].plot(t, get(name), linewidth=1)
        axes[row].set_ylabel(f"{name} [N m]")
        axes[row].grid(True, alpha=0.3)
    axes[0].set_title("control torques")
    axes[1].set_xlabel("t [s]")
    written.append(save(figure, folder / AUV_FIGURES[2]))

    figure, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for row, axis in enumerate(DISTURBANCE_ESTIMATES):
        estimate, label = disturbance_estimate(columns, data, axis)
        axes[row].plot(t, get(f"d_{axis}"), linewidth=1, label=f"d_{axis} (applied)")
        axes[row].plot(t, estimate, "--", linewidth=1, label=label)
        axes[row].set_ylabel("[N m]")
        axes[row].grid(True, alpha=0.3)
        axes[row].legend(fontsize=8)
    axes[0].set_title("disturbances and their estimates")
    axes[1].set_xlabel("t [s]")
    written.append(save(figure, folder / AUV_FIGURES[3]))
    return written


def controller_comparison(runs, target, steady_from=None):
    """One figure of several AUV runs overlaid, e.g. two controllers on the same disturbance
    realization: e_v, e_h, tau_q, tau_r and the disturbance estimates' errors against time,
    and with ``steady_from`` (s) a last row of e_v, e_h from then on, at a scale where the
    steady-state errors show. ``runs``: {label: (columns, data)}."""
    plt = pyplot()
    rows = 3 if steady_from is None else 4
    figure, axes = plt.subplots(rows, 2, figsize=(12, 2.9 * rows))
    for label, (columns, data) in runs.items():
        t = data[:, 0]
        panels = [(name, series(columns, data, name), unit)
                  for name, unit in (("e_v", "m"), ("e_h", "m"), ("tau_q", "N m"), ("tau_r", "N m"))]
        for axis in DISTURBANCE_ESTIMATES:
            estimate = disturbance_estimate(columns, data, axis)
            if estimate is not None:
                panels.append((f"estimate - d_{axis}", estimate[0] - series(columns, data, f"d_{axis}"),
                               "N m"))
        for panel, (name, values, unit) in zip(axes.flat, panels):
            panel.plot(t, values, linewidth=0.8, label=label)
            panel.set_ylabel(f"{name} [{unit}]")
        if steady_from is not None:
            steady = t >= steady_from
            for panel, name in zip(axes[3], ("e_v", "e_h")):
                panel.plot(t[steady], series(columns, data, name)[steady], linewidth=0.8, label=label)
                panel.set_ylabel(f"{name} from {steady_from:g} s [m]")
    for panel in axes.flat:
        panel.grid(True, alpha=0.3)
        panel.legend(fontsize=7)
        panel.set_xlabel("t [s]")
    return save(figure, target)


def time_plot(columns, data, names, target):
    """One time plot of ``names`` (a subplot each) written to ``target``."""
    plt = pyplot()
    values = [(name, series(columns, data, name)) for name in names]
    figure, axes = plt.subplots(len(values), 1, figsize=(9, 2.2 * len(values) + 1), sharex=True,
                                squeeze=False)
    for axis, (name, value) in zip(axes[:, 0], values):
        axis.plot(data[:, 0], value, linewidth=1)
        axis.set_ylabel(name)
        axis.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    return save(figure, target)


def save(figure, target):
    figure.tight_layout()
    figure.savefig(target, dpi=110)
    import matplotlib.pyplot as plt
    plt.close(figure)
    return Path(target)
