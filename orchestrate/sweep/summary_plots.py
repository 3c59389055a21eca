"""The sweep's summary figures: histograms of every metric, heat maps of a two-parameter grid."""

import math
import textwrap

import numpy as np

from ..errors import warn
from ..plotting import Y_LABEL_ROOM, axis_label, fixed_layout, pyplot, save
from ..results.files import checked_table
from .status import OUTCOME_COLUMNS, status_counts
from .column_units import column_units


def summary_plots(results, study, output, title, inputs=()):
    """histograms.png of every metric over the runs that finished; for a grid over two
    parameters, heatmap_<metric>.png on the grid (blank, with the status, where a run did
    not finish). Axes and colour bars carry the table's units (see units); a metric no
    finished run has a value of gets no panel and no map (said in the figure, or on stderr).
    No figure is written over one of the sweep's ``inputs`` (orchestrate.overwrite)."""
    data = checked_table(results, results)  # its schema keeps the fields' units
    schema, table = data.schema, data.to_pylist()
    units = column_units(schema)
    metrics = [name for name in schema.names
               if name not in OUTCOME_COLUMNS and name not in study["parameters"]]
    ok = [row for row in table if row["status"] == "ok"]
    figures = []
    if ok and metrics:
        figure = histograms(table, metrics, units, title)
        if figure is not None:
            figures.append(save(figure, output / "histograms.png", inputs))
    names = list(study["parameters"])
    if study.get("sampling", {}).get("method", "grid") == "grid" and len(names) == 2:
        figures += heat_maps(table, names, metrics, output, units, inputs)
    return figures


def finite_values(rows, name):
    """The finite values of column ``name`` in ``rows`` (None, NaN and infinities left out)."""
    values = np.array([float(row[name]) for row in rows if row.get(name) is not None], dtype=float)
    return values[np.isfinite(values)]


def value_span(values):
    """(low, high) for a colour scale or bins of ``values``: their range, widened around
    the value when they are all the same (a constant metric), (0, 1) when there are none."""
    if len(values) == 0:
        return 0.0, 1.0
    low, high = float(np.min(values)), float(np.max(values))
    if low == high:
        half = abs(low) * 0.01 or 0.5
        return low - half, high + half
    return low, high


def wrapped(text, width_inches, fontsize):
    """``text`` in lines that fit ``width_inches`` at ``fontsize`` points (a character
    taken as 0.62 em wide, DejaVu Sans' widest usual ones)."""
    return textwrap.fill(text, max(20, int(width_inches * 72 / (0.62 * fontsize))))


#: The height of a line of text, inches per point of its size (1.2 lines).
LINE_HEIGHT = 1.2 / 72


def histograms(table, metrics, units, title):
    """The figure of a histogram per metric over the finished runs of ``table``, or None if
    no metric has a value in any of them (said on stderr)."""
    from matplotlib.ticker import MaxNLocator
    ok = [row for row in table if row["status"] == "ok"]
    values = {name: finite_values(ok, name) for name in metrics}
    empty = [name for name in metrics if len(values[name]) == 0]
    drawn = [name for name in metrics if len(values[name])]
    if not drawn:
        warn(f"histograms.png not drawn: no finished run has a value of {', '.join(empty)}")
        return None
    columns = min(3, len(drawn))
    rows = math.ceil(len(drawn) / columns)
    width = max(4.2 * columns, 6.0)
    heading = wrapped(f"{title}: {len(ok)} runs" + "".join(
        f", {count} {status}" for status, count in status_counts(table).items() if status != "ok" and count),
        width - 0.4, 11)
    note = wrapped(f"no finished run has a value of {', '.join(empty)}: not drawn", width - 0.4, 8) if empty else ""
    top = 0.45 + (heading.count("\n") + 1) * 11 * LINE_HEIGHT  # the heading above the panels' titles
    bottom = 0.6 + (note.count("\n") + 1) * 8 * LINE_HEIGHT if note else 0.6
    hgap = 0.9
    figure, axes = pyplot().subplots(rows, columns, figsize=(width, 2.4 * rows + (rows - 1) * hgap + top + bottom),
                                     squeeze=False)
    for axis, name in zip(axes.flat, drawn):
        if name == "converged":
            axis.hist(values[name], bins=[-0.5, 0.5, 1.5])
            axis.set_xticks([0, 1], ["no", "yes"])
        elif values[name].min() == values[name].max():  # one bar, its value the one tick
            axis.hist(values[name], bins=list(value_span(values[name])))
            axis.set_xticks([values[name][0]], [f"{values[name][0]:.6g}"])
        else:  # few ticks: the values of a tight spread have many digits
            axis.hist(values[name], bins=min(30, max(5, len(values[name]) // 3)))
            axis.xaxis.set_major_locator(MaxNLocator(4))
        axis.set_xlabel(axis_label(name, units.get(name)))
        axis.set_ylabel(axis_label("runs", None))
        axis.yaxis.set_major_locator(MaxNLocator(integer=True))
        if len(values[name]) < len(ok):
            axis.set_title(f"{len(ok) - len(values[name])} of {len(ok)} runs without a value", fontsize=8)
    for axis in list(axes.flat)[len(drawn):]:
        axis.set_visible(False)
    figure.suptitle(heading, fontsize=11, y=1 - 0.1 / figure.get_figheight(), va="top")
    if note:
        figure.text(0.5, 0.1 / figure.get_figheight(), note, ha="center", va="bottom", fontsize=8)
    fixed_layout(figure, left=0.8, right=0.3, bottom=bottom, top=top, wgap=0.85, hgap=hgap)
    return figure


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


def heat_maps(table, names, metrics, output, units=None, inputs=()):
    """heatmap_<metric>.png of a two-parameter grid (see ``heat_map``), one per metric that
    some finished run has a value of (each other one said on stderr)."""
    ok = [row for row in table if row["status"] == "ok"]
    written = []
    for name in metrics:
        if len(finite_values(ok, name)) == 0:
            warn(f"heatmap_{name}.png not drawn: no finished run has a value of {name}")
            continue
        written.append(save(heat_map(table, names, name, units), output / f"heatmap_{name}.png", inputs))
    return written


#: How the other cells without a value are drawn, as UNFINISHED_STYLE, outlined in grey:
#: a run that finished without a value of the metric (e.g. one that never settled), and a
#: point of the grid no run has been made of (a sweep cut short by --max-runs).
EMPTY_CELL_STYLE = {
    "no_value": ("0.93", "..", "finished, no value"),
    "not_run": ("w", "", "not run"),
}


def cell_marking(status, labelled=False):
    """The patch keywords of a cell marked ``status`` (a key of UNFINISHED_STYLE or of
    EMPTY_CELL_STYLE), with its legend ``label`` if ``labelled``."""
    colour, hatch, label = {**UNFINISHED_STYLE, **EMPTY_CELL_STYLE}[status]
    marking = {"facecolor": colour, "hatch": hatch, "edgecolor": "0.6" if status in EMPTY_CELL_STYLE else "w"}
    return {**marking, "label": label} if labelled else marking


def cell_status(row):
    """How the cell of ``row`` (None: no run) without a value of its metric is marked."""
    if row is None:
        return "not_run"
    if row["status"] == "ok":
        return "no_value"
    return row["status"] if row["status"] in UNFINISHED_STYLE else "failed"


def heat_map(table, names, name, units=None):
    """The figure of metric ``name`` on the grid of ``names``: its value where the run
    finished ("none" where it has none, e.g. not settled, and "not run" where the grid's
    point has no run yet, as EMPTY_CELL_STYLE says), and each run that did not finish in
    the colour and hatch of its outcome, with when it stopped; a legend for each marking. A metric with the same value in every cell
    gets a colour bar of that one value. ``units``: {column: unit} (see units)."""
    plt = pyplot()
    from matplotlib.colors import Normalize
    from matplotlib.patches import Patch, Rectangle
    units = units or {}
    xs, ys, cells = grid_cells(table, names)
    grid = np.full((len(ys), len(xs)), np.nan)
    for (i, j), row in cells.items():
        if row["status"] == "ok" and row[name] is not None:
            grid[i, j] = float(row[name])
    figure, (axis, bar) = plt.subplots(1, 2, figsize=(6.4, 5.6), width_ratios=(1, 0.045))
    values = grid[np.isfinite(grid)]
    image = axis.imshow(grid, origin="lower", aspect="auto", cmap="viridis", norm=Normalize(*value_span(values)))
    labelled = grid.size <= 100  # the values themselves, where they still fit
    shown = set()
    for i, j in np.ndindex(grid.shape):
        if np.isfinite(grid[i, j]):
            if labelled:
                axis.text(j, i, f"{grid[i, j]:.3g}", ha="center", va="center", fontsize=7, color="w")
            continue
        row = cells.get((i, j))
        status = cell_status(row)
        axis.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, linewidth=0.5, label=status, **cell_marking(status)))
        if labelled and status in EMPTY_CELL_STYLE:
            axis.text(j, i, "none" if row else "not run", ha="center", va="center", fontsize=7, color="0.4")
        elif labelled:
            axis.text(j, i, cell_note(row), ha="center", va="center", fontsize=6, color="k",
                      bbox={"facecolor": "w", "alpha": 0.7, "linewidth": 0, "pad": 1})
        shown.add(status)
    if shown:  # below the axes' labels, at the foot of the figure
        figure.legend(handles=[Patch(**cell_marking(status, labelled=True))
                               for status in (*UNFINISHED_STYLE, *EMPTY_CELL_STYLE) if status in shown],
                      loc="lower center", bbox_to_anchor=(0.5, 0.1 / figure.get_figheight()), ncol=2, fontsize=7,
                      frameon=False)
    axis.set_xticks(range(len(xs)), [f"{x:.3g}" for x in xs], rotation=45)
    axis.set_yticks(range(len(ys)), [f"{y:.3g}" for y in ys])
    axis.set_xlabel(axis_label(names[0], units.get(names[0])))
    axis.set_ylabel(axis_label(names[1], units.get(names[1])))
    colour_bar = figure.colorbar(image, cax=bar, label=axis_label(name, units.get(name)))
    if len(values) and values.min() == values.max():  # one value: its tick, not a made-up scale
        colour_bar.set_ticks([values[0]], labels=[f"{values[0]:.6g}"])
        axis.set_title(f"{name}: the same in every finished run")
    else:
        axis.set_title(name)
    if not len(values):
        bar.set_visible(False)
    # the colour bar's tick labels and label take the room of a y axis's, right of it
    fixed_layout(figure, right=Y_LABEL_ROOM, bottom=1.05 + (0.4 if shown else 0.0), top=0.4, wgap=0.15)
    return figure
