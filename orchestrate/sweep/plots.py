"""The sweep's summary figures: histograms of every metric, heat maps of a two-parameter grid."""

import math

import numpy as np

from ..plots import pyplot, save
from .status import OUTCOME_COLUMNS, status_counts


def summary_plots(results, study, output, title):
    """histograms.png of every metric over the runs that finished; for a grid over two
    parameters, heatmap_<metric>.png on the grid (blank, with the status, where a run did
    not finish)."""
    import pyarrow.parquet as pq
    from matplotlib.ticker import MaxNLocator
    table = pq.read_table(results).to_pylist()
    metrics = [name for name in pq.read_schema(results).names
               if name not in OUTCOME_COLUMNS and name not in study["parameters"]]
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


#: How a grid cell of a run that did not finish is drawn: (face colour, hatch, label). Each
#: outcome has its own, so "left the model's region" reads apart from "diverged", "failed"
#: and an FMU's own request to terminate (orchestrate.outcomes).
UNFINISHED_STYLE = {
    "left_region": ("#f4a261", "//", "left the model's region"),
    "diverged": ("#c1121f", "xx", "diverged"),
    "failed": ("0.75", "", "failed"),
    "terminated": ("#8ecae6", "..", "an FMU asked to terminate"),
}


def grid_cells(table, names):
    """(x values, y values, {(i, j): row}) of a two-parameter grid: row i is the i-th
    smallest value of ``names[1]``, column j the j-th smallest of ``names[0]``."""
    xs = sorted({row[names[0]] for row in table})
    ys = sorted({row[names[1]] for row in table})
    return xs, ys, {(ys.index(row[names[1]]), xs.index(row[names[0]])): row for row in table}


def cell_note(row):
    """The text in the cell of a run that did not finish: its outcome and when."""
    label = row["status"].replace("_", " ")
    return label if row.get("time_reached") is None else f"{label}\nt = {row['time_reached']:.3g} s"


def heat_maps(table, names, metrics, output):
    """heatmap_<metric>.png of a two-parameter grid (see ``heat_map``), one per metric."""
    return [save(heat_map(table, names, name), output / f"heatmap_{name}.png") for name in metrics]


def heat_map(table, names, name):
    """The figure of metric ``name`` on the grid of ``names``: its value where the run
    finished ("none" where it has none, e.g. not settled), and each run that did not finish
    in the colour and hatch of its outcome, with when it stopped."""
    plt = pyplot()
    from matplotlib.patches import Patch, Rectangle
    xs, ys, cells = grid_cells(table, names)
    grid = np.full((len(ys), len(xs)), np.nan)
    for (i, j), row in cells.items():
        if row["status"] == "ok" and row[name] is not None:
            grid[i, j] = float(row[name])
    figure, axis = plt.subplots(figsize=(6.4, 5.2))
    image = axis.imshow(grid, origin="lower", aspect="auto", cmap="viridis")
    labelled = grid.size <= 100  # the values themselves, where they still fit
    shown = set()
    for (i, j), row in sorted(cells.items()):
        if row["status"] == "ok":
            if labelled:
                finite = np.isfinite(grid[i, j])
                axis.text(j, i, f"{grid[i, j]:.3g}" if finite else "none", ha="center", va="center",
                          fontsize=7, color="w" if finite else "0.4")
            continue
        status = row["status"] if row["status"] in UNFINISHED_STYLE else "failed"
        colour, hatch, _ = UNFINISHED_STYLE[status]
        axis.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, facecolor=colour, hatch=hatch,
                                 edgecolor="w", linewidth=0.5, label=status))
        if labelled:
            axis.text(j, i, cell_note(row), ha="center", va="center", fontsize=6, color="k",
                      bbox={"facecolor": "w", "alpha": 0.7, "linewidth": 0, "pad": 1})
        shown.add(status)
    if shown:
        axis.legend(handles=[Patch(facecolor=colour, hatch=hatch, edgecolor="w", label=label)
                             for status, (colour, hatch, label) in UNFINISHED_STYLE.items()
                             if status in shown],
                    loc="upper center", bbox_to_anchor=(0.5, -0.3), ncol=len(shown), fontsize=7,
                    frameon=False)
    axis.set_xticks(range(len(xs)), [f"{x:.3g}" for x in xs], rotation=45)
    axis.set_yticks(range(len(ys)), [f"{y:.3g}" for y in ys])
    axis.set_xlabel(names[0])
    axis.set_ylabel(names[1])
    axis.set_title(name)
    figure.colorbar(image, ax=axis)
    return figure
