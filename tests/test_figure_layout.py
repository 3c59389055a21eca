"""The layout of every figure the project draws: drawn on short real runs (the
native AUV systems through orchestrate.run) and on small sweep tables, each figure's texts
(tick labels, axis labels, offsets, titles, legends, colour bar labels, notes) are measured
as matplotlib draws them into the PNG, and

- none crosses the canvas edge;
- no text of one panel touches a text or the plot area of another panel;
- within a panel, no two kinds of text touch (an axis label and the tick labels of another
  axis, a legend and a title, ...);
- every axis that shows tick labels, and every colour bar, has a label ending in its unit in
  brackets or parentheses ("[-]": dimensionless, or no unit declared).

The extents are taken while each text is drawn (Text.draw), not afterwards: a 3D axis moves
its tick labels and axis label to where the current view puts them just before it draws
them, and leaves stale positions behind, so an extent asked for after the draw is wrong for
them (a tick label thousands of pixels off the canvas)."""

import math
import os
import re

import numpy as np
import pytest
from matplotlib.figure import Figure
from matplotlib.legend import Legend
from matplotlib.text import Text

import orchestrate
from auv_cosim import figures, studies
from auv_cosim.gain_conditions import PAPER_SPEEDS, fast_layer, sp_gain_conditions
from auv_core.parameters import MODEL, defaults
from auv_cosim.runs import AuvRun
from orchestrate import plotting
from orchestrate.sweep import summary_plots as sweep_plots

#: Extents may touch to within this many pixels (antialiasing, rounding of the layout).
TOLERANCE = 0.5
UNIT_AT_END = re.compile(r"(\[[^\[\]]+\]|\([^()]+\))$")


# ------------------------------------------------------------------------------ recording
class DrawnTexts:
    """What the last draw of each figure put where: {figure: [(artist, extent)]} of every
    text drawn (non-empty, visible) and every legend's box, the plot area of each 2D axes
    and the canvas size, in the pixels of the drawing (the PNG's when it is saved)."""

    def __init__(self):
        self.texts, self.areas, self.canvas = {}, {}, {}

    def install(self, monkeypatch):
        draw_figure, draw_text, draw_legend = Figure.draw, Text.draw, Legend.draw
        recorder = self

        def figure_draw(figure, renderer):
            recorder.texts[figure] = []
            draw_figure(figure, renderer)
            recorder.canvas[figure] = (renderer.width, renderer.height)
            recorder.areas[figure] = [(axes, axes.bbox.frozen()) for axes in figure.axes
                                      if axes.name != "3d" and axes.get_visible()]

        def text_draw(text, renderer):
            draw_text(text, renderer)
            figure = text.get_figure(root=True)
            if text.get_visible() and text.get_text() and figure in recorder.texts:
                recorder.texts[figure].append((text, text.get_window_extent(renderer).frozen()))

        def legend_draw(legend, renderer):
            draw_legend(legend, renderer)
            figure = legend.get_figure(root=True)
            if legend.get_visible() and figure in recorder.texts:
                recorder.texts[figure].append((legend, legend.get_window_extent(renderer).frozen()))

        monkeypatch.setattr(Figure, "draw", figure_draw)
        monkeypatch.setattr(Text, "draw", text_draw)
        monkeypatch.setattr(Legend, "draw", legend_draw)


def roles(figure):
    """{id(artist): (panel, role)} of the texts of ``figure``: the panel is the Axes (None:
    the figure's own texts); the role says which text of the panel it is."""
    found = {}
    for text in figure.texts:
        found[id(text)] = (None, "figure text")
    if figure._suptitle is not None:
        found[id(figure._suptitle)] = (None, "figure title")
    for axes in figure.axes:
        for letter in "xyz":
            axis = getattr(axes, f"{letter}axis", None)
            if axis is None:
                continue
            for tick in axis.majorTicks + axis.minorTicks:
                for label in (tick.label1, tick.label2):
                    found[id(label)] = (axes, f"{letter} tick labels")
            found[id(axis.label)] = (axes, f"{letter} label")
            found[id(axis.offsetText)] = (axes, f"{letter} offset")
        for title in (axes.title, axes._left_title, axes._right_title):
            found[id(title)] = (axes, "title")
        for text in axes.texts:
            found[id(text)] = (axes, "note")
        legend = axes.get_legend()
        if legend is not None:
            found[id(legend)] = (axes, "legend")
            for text in [*legend.get_texts(), legend.get_title()]:
                found[id(text)] = (axes, "in legend")
    return found


def describe(artist, panel, role, figure):
    where = "figure" if panel is None else f"panel {figure.axes.index(panel)} ({panel.get_title() or panel.get_ylabel()!r})"
    text = artist.get_text() if isinstance(artist, Text) else "legend"
    return f"{role} {text!r} of {where}"


def touching(a, b):
    return (min(a.x1, b.x1) - max(a.x0, b.x0) > TOLERANCE and
            min(a.y1, b.y1) - max(a.y0, b.y0) > TOLERANCE)


def layout_faults(recorded, figure):
    """Every fault of the last drawing of ``figure``: a text off the canvas, texts of two
    panels touching, a text on another panel's plot area, two kinds of text of one panel
    touching. Notes (texts in a plot area, e.g. a heat map's cells) are checked against the
    canvas and the other panels only."""
    assert figure in recorded.texts, "the figure was never drawn"
    width, height = recorded.canvas[figure]
    known = roles(figure)
    items = []
    for artist, extent in recorded.texts[figure]:
        panel, role = known.get(id(artist), (getattr(artist, "axes", None), "text"))
        if role != "in legend":  # a legend's texts are inside its box
            items.append((artist, extent, panel, role))
    faults = []
    for artist, extent, panel, role in items:
        if extent.x0 < -TOLERANCE or extent.y0 < -TOLERANCE or extent.x1 > width + TOLERANCE \
                or extent.y1 > height + TOLERANCE:
            faults.append(f"{describe(artist, panel, role, figure)} crosses the canvas edge: {extent.bounds}")
        for axes, area in recorded.areas[figure]:
            if axes is not panel and panel is not None and touching(extent, area):
                faults.append(f"{describe(artist, panel, role, figure)} lies on the plot area of panel "
                              f"{figure.axes.index(axes)}")
    for k, (artist, extent, panel, role) in enumerate(items):
        for other, other_extent, other_panel, other_role in items[k + 1:]:
            same_panel = panel is other_panel
            if same_panel and (role == other_role or "note" in (role, other_role)):
                continue
            if touching(extent, other_extent):
                faults.append(f"{describe(artist, panel, role, figure)} touches "
                              f"{describe(other, other_panel, other_role, figure)}")
    return faults


def unit_faults(figure):
    """Every axis that shows tick labels, and every colour bar, without a label that ends in
    its unit in brackets or parentheses."""
    faults = []
    for k, axes in enumerate(figure.axes):
        if not axes.get_visible():
            continue
        colour_bar = getattr(axes, "_colorbar", None) is not None
        for letter in "xyz":
            axis = getattr(axes, f"{letter}axis", None)
            if axis is None or not axis.get_visible():
                continue
            shows_ticks = any(label.get_visible() and label.get_text() for label in axis.get_ticklabels())
            if not shows_ticks:
                continue
            label = axis.get_label_text()
            if not UNIT_AT_END.search(label.strip()):
                faults.append(f"{'colour bar' if colour_bar else 'panel'} {k} "
                              f"({axes.get_title() or axes.get_ylabel()!r}): {letter} axis label {label!r} has no unit")
    return faults


def assert_laid_out(recorded, figure):
    faults = layout_faults(recorded, figure) + unit_faults(figure)
    assert not faults, "\n".join(faults)


# ------------------------------------------------------------------------------ data
@pytest.fixture
def recorded(monkeypatch):
    """The texts of every figure drawn in this test, the AUV figures all drawn here."""
    recorder = DrawnTexts()
    recorder.install(monkeypatch)
    monkeypatch.setattr(os, "cpu_count", lambda: 1)
    return recorder


@pytest.fixture(scope="module")
def auv_runs(native_ssps):
    """Each controller's default run (600 s of the default scenario: the README shows the SP
    one's path), and a minute of each with the ``saturated`` actuators (the native systems,
    through the public API)."""
    runs = {}
    for controller, ssp in (("SP", "auv_sp_native"), ("backstepping", "auv_backstepping_native")):
        for parameter_set in (None, "saturated"):
            run = orchestrate.run(native_ssps[ssp], parameter_set=parameter_set,
                                  stop_time=None if parameter_set is None else 60.0)
            assert run.ok, run.error
            runs[controller, parameter_set] = AuvRun.of(run.result)
    return runs


def drawn_figures(recorded):
    return list(recorded.texts)


# ------------------------------------------------------------------------------ the AUV figures
@pytest.mark.parametrize("case", [("SP", None), ("backstepping", None), ("SP", "saturated")],
                         ids=["SP", "backstepping", "SP-saturated"])
@pytest.mark.parametrize("name", figures.AUV_FIGURES)
def test_the_paper_figures_of_a_run_have_no_overlapping_labels_and_units_on_every_axis(
        recorded, auv_runs, tmp_path, name, case):
    drawings = dict(zip(figures.AUV_FIGURES, (figures.path_figure, figures.errors_velocities_figure,
                                              figures.torques_figure, figures.disturbances_figure)))
    drawings[name](auv_runs[case], tmp_path / name)
    [figure] = drawn_figures(recorded)
    assert_laid_out(recorded, figure)


@pytest.mark.parametrize("name", figures.AUV_FIGURES)
def test_each_paper_figure_names_its_controller_and_parameter_set(recorded, auv_runs, tmp_path, name):
    drawings = dict(zip(figures.AUV_FIGURES, (figures.path_figure, figures.errors_velocities_figure,
                                              figures.torques_figure, figures.disturbances_figure)))
    titles = {}
    for case in (("SP", None), ("backstepping", None), ("SP", "saturated")):
        drawings[name](auv_runs[case], tmp_path / name)
        titles[case] = drawn_figures(recorded)[-1].get_suptitle()
    assert titles["SP", None].startswith("singular-perturbation controller (SpController_native)")
    assert titles["backstepping", None].startswith("backstepping controller (BacksteppingController_native)")
    assert titles["SP", None].endswith("parameter set paper")
    assert titles["SP", "saturated"].endswith("parameter set paper, saturated")


def test_the_path_figure_draws_the_reference_over_the_track_and_marks_start_and_end(recorded, auv_runs, tmp_path):
    run = auv_runs["SP", None]
    figures.path_figure(run, tmp_path / "path.png")
    [figure] = drawn_figures(recorded)
    for axes in figure.axes:
        lines = {line.get_label(): line for line in axes.get_lines()}
        assert lines["reference path"].get_zorder() > lines["AUV"].get_zorder()
        assert lines["reference path"].get_linewidth() < lines["AUV"].get_linewidth()
        assert {f"start, t = 0 s", f"end, t = {run.time[-1]:g} s"} <= set(lines)
    for axes, vertical in zip(figure.axes[1:], ("y", "z")):  # the projections, x against y and z
        lines = {line.get_label(): line for line in axes.get_lines()}
        start, end = lines["start, t = 0 s"], lines[f"end, t = {run.time[-1]:g} s"]
        assert (start.get_xdata()[0], start.get_ydata()[0]) == (run["x"][0], run[vertical][0])
        assert (end.get_xdata()[0], end.get_ydata()[0]) == (run["x"][-1], run[vertical][-1])


def test_the_torques_opening_seconds_have_their_own_panel_so_the_steady_scale_shows_them_small(
        recorded, auv_runs, tmp_path):
    run = auv_runs["SP", None]
    figures.torques_figure(run, tmp_path / "torques.png")
    [figure] = drawn_figures(recorded)
    opening_q, steady_q = figure.axes[0], figure.axes[1]
    assert opening_q.get_xlim()[1] <= figures.TORQUE_TRANSIENT + 1.0
    steady = run.time >= figures.TORQUE_TRANSIENT
    # the steady panel's scale follows the steady torques (a few N m), not the opening spike
    low, high = steady_q.get_ylim()
    assert high - low < 0.2 * (run["tau_q"].max() - run["tau_q"].min())
    assert low <= run["tau_q"][steady].min() and run["tau_q"][steady].max() <= high


def test_every_figure_writes_units_in_one_style():
    assert plotting.display_unit("N.m") == "N\u00b7m"
    assert plotting.display_unit("N.m/s") == "N\u00b7m/s"
    assert plotting.display_unit("N2.m2.s") == "N\u00b2\u00b7m\u00b2\u00b7s"
    assert plotting.display_unit("s-1") == "s\u207b\u00b9"
    assert plotting.axis_label("k", "1") == "k [-]"


def test_the_controller_comparison_has_no_overlapping_labels(recorded, auv_runs, tmp_path):
    figures.controller_comparison({"SP": auv_runs["SP", None], "backstepping": auv_runs["backstepping", None]},
                                  tmp_path / "comparison.png", steady_from=200.0)
    [figure] = drawn_figures(recorded)
    assert_laid_out(recorded, figure)


def test_the_actuator_figure_has_no_overlapping_labels(recorded, auv_runs, tmp_path):
    figures.actuator_figure({"SP": auv_runs["SP", "saturated"],
                             "backstepping": auv_runs["backstepping", "saturated"]},
                            13.0, tmp_path / "actuators.png", until=40.0)
    [figure] = drawn_figures(recorded)
    assert_laid_out(recorded, figure)


def test_the_noise_study_figure_has_no_overlapping_labels(recorded, tmp_path):
    holds, seeds = (0.05, 0.2, 0.5, 2.0, 5.0), (1, 2, 3)
    rng = np.random.default_rng(3)
    summaries = {torque: studies.ratio_summary(
        {(hold, distribution, seed): (2.0 / (1 + hold)) * math.exp(0.2 * rng.standard_normal())
         for hold in holds for distribution in studies.DISTRIBUTION_NAMES for seed in seeds})
        for torque in ("tau_q", "tau_r")}
    figures.noise_study_figure(summaries, {"tau_q": 1.31, "tau_r": 0.87}, 0.5, tmp_path / "noise.png")
    [figure] = drawn_figures(recorded)
    assert_laid_out(recorded, figure)


def test_the_gain_condition_figure_has_no_overlapping_labels(recorded, tmp_path):
    k1s, k2s = (0.009375, 0.0375, 0.075, 0.3, 0.6), (0.005, 0.02, 0.04, 0.16, 0.32)
    outcomes = ("converged", "settled", "left_region")
    runs = [(k1, k2, outcomes[(i + j) % 3], 110.0 if (i + j) % 3 == 0 else None)
            for i, k1 in enumerate(k1s) for j, k2 in enumerate(k2s)]
    fast = fast_layer(defaults(MODEL), 500.0, 600.0, 1.0)
    conditions, printed = (lambda k1, k2, speeds=speeds: sp_gain_conditions(k1, k2, 0.4, 0.4, 0.0, 0.0, 1.0, -10.0, -10.0,
                                                                             fast, speeds=speeds)
                           for speeds in (None, PAPER_SPEEDS))
    figures.gain_condition_figure(runs, conditions, tmp_path / "gains.png", samples=24, printed=printed)
    [figure] = drawn_figures(recorded)
    assert_laid_out(recorded, figure)


def test_the_time_plot_has_no_overlapping_labels_and_the_variables_units(recorded, auv_runs, tmp_path):
    result = auv_runs["SP", None].result
    plotting.time_plot(result, ["plant.x", "controller.tau_q", "e_h"], tmp_path / "plot.png")
    [figure] = drawn_figures(recorded)
    assert_laid_out(recorded, figure)
    assert [axes.get_ylabel() for axes in figure.axes] == ["plant.x [m]", "controller.tau_q [N·m]",
                                                           "controller.e_h [m]"]


# ------------------------------------------------------------------------------ the sweep figures
K1, K2 = "controller.k1", "controller.k2"
SWEEP_UNITS = {K1: "rad/m", K2: "rad/m", "rms_e_v": "m", "settling_time": "s", "total_variation_tau_q": "N.m",
               "converged": "1"}
GRID_STUDY = {"parameters": {K1: {}, K2: {}}, "sampling": {"method": "grid"}}


def write_table(path, rows, units=SWEEP_UNITS):
    """A runs.parquet as the runner writes it: its rows, each metric and parameter column
    with its unit in the field metadata (orchestrate.sweep.column_units)."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    from orchestrate.sweep.column_units import unit_metadata
    types = {"status": pa.string(), "time_reached": pa.float64(), "run_index": pa.int64(), "converged": pa.bool_()}
    fields = [pa.field(name, types.get(name, pa.float64()), metadata=unit_metadata(units.get(name)))
              for name in rows[0]]
    pq.write_table(pa.Table.from_pylist(rows, schema=pa.schema(fields)), path)
    return path


def grid_rows(k1s=(0.0375, 0.075, 0.15, 0.3), k2s=(0.02, 0.04, 0.08), constant=None):
    """A k1 x k2 grid's rows: most finished, two never settled, one diverged, one left the
    region, one failed; ``total_variation_tau_q`` the same in every run if ``constant``."""
    rows = []
    unfinished = {(0.3, 0.08): ("diverged", 0.53), (0.3, 0.02): ("left_region", 2.2), (0.15, 0.08): ("failed", None)}
    for index, (k1, k2) in enumerate((k1, k2) for k2 in k2s for k1 in k1s):
        status, reached = unfinished.get((k1, k2), ("ok", 600.0))
        finished = status == "ok"
        settled = finished and (k1, k2) not in ((0.0375, 0.02), (0.0375, 0.04))
        rows.append({"run_index": index, K1: k1, K2: k2, "status": status, "time_reached": reached,
                     "rms_e_v": 0.01 * k1 / k2 if finished else None,
                     "settling_time": 100.0 + 200 * k2 if settled else None,
                     "total_variation_tau_q": (constant if constant is not None else 50 + 100 * k1) if finished else None,
                     "converged": settled if finished else None})
    return rows


def test_the_sweep_heat_maps_and_histograms_have_no_overlapping_labels_and_the_units(recorded, tmp_path):
    results = write_table(tmp_path / "runs.parquet", grid_rows())
    written = sweep_plots.summary_plots(results, GRID_STUDY, tmp_path, "k1_k2_grid on auv_sp_native")
    assert {path.name for path in written} == {"histograms.png", "heatmap_rms_e_v.png", "heatmap_settling_time.png",
                                               "heatmap_total_variation_tau_q.png", "heatmap_converged.png"}
    assert len(recorded.texts) == 5
    for figure in recorded.texts:
        assert_laid_out(recorded, figure)
    histogram = next(figure for figure in recorded.texts if len(figure.axes) > 2)
    assert [axes.get_xlabel() for axes in histogram.axes if axes.get_visible()] == \
        ["rms_e_v [m]", "settling_time [s]", "total_variation_tau_q [N\u00b7m]", "converged [-]"]
    maps = {figure.axes[0].get_title(): figure for figure in recorded.texts if figure is not histogram}
    assert maps["rms_e_v"].axes[0].get_xlabel() == "controller.k1 [rad/m]"
    assert maps["rms_e_v"].axes[0].get_ylabel() == "controller.k2 [rad/m]"
    assert maps["settling_time"].axes[1].get_ylabel() == "settling_time [s]"  # the colour bar


@pytest.mark.slow
def test_a_large_grid_and_a_long_title_still_fit(recorded, tmp_path):
    """12 x 12 cells (no values written in them), parameters of many digits, every kind of
    marking, a long study name: the texts stay apart and on the canvas."""
    k1s = tuple(0.0123456 * 1.3 ** k for k in range(12))
    k2s = tuple(1.5e-05 * 2 ** k for k in range(12))
    rows = [{**row, K1: k1s[k % 12], K2: k2s[k // 12]} for k, row in
            enumerate(grid_rows(k1s=k1s, k2s=k2s))]
    for k, status in ((5, "diverged"), (17, "left_region"), (40, "failed"), (99, "no value"), (120, "not run")):
        if status == "no value":
            rows[k]["settling_time"] = None
        else:
            rows[k] = {**rows[k], "status": status, "rms_e_v": None, "settling_time": None,
                       "total_variation_tau_q": None, "converged": None}
    rows = [row for row in rows if row["status"] != "not run"]
    results = write_table(tmp_path / "runs.parquet", rows)
    sweep_plots.summary_plots(results, GRID_STUDY, tmp_path,
                              "a study of the guidance gains over a wide grid on auv_backstepping_fmi3")
    settling = next(figure for figure in recorded.texts if figure.axes[0].get_title() == "settling_time")
    assert len(settling.legends[0].get_texts()) == 5
    for figure in recorded.texts:
        assert_laid_out(recorded, figure)


def test_a_metric_no_finished_run_has_gets_no_panel_and_no_map_but_a_note(recorded, tmp_path, capsys):
    rows = [{**row, "settling_time": None} for row in grid_rows()]
    rows[0]["rms_e_v"] = float("nan")  # NaN is no value either
    results = write_table(tmp_path / "runs.parquet", rows)
    written = sweep_plots.summary_plots(results, GRID_STUDY, tmp_path, "k1_k2_grid")
    assert "heatmap_settling_time.png" not in {path.name for path in written}
    assert "heatmap_settling_time.png not drawn: no finished run has a value of settling_time" in capsys.readouterr().err
    histogram = next(figure for figure in recorded.texts if len(figure.axes) > 2)
    labels = [axes.get_xlabel() for axes in histogram.axes if axes.get_visible()]
    assert labels == ["rms_e_v [m]", "total_variation_tau_q [N\u00b7m]", "converged [-]"]
    assert not [axes for axes in histogram.axes if axes.get_visible() and not axes.patches]  # no empty panel
    assert any("no finished run has a value of settling_time" in text.get_text() for text in histogram.texts)
    rms = histogram.axes[0]
    finished = sum(1 for row in rows if row["status"] == "ok")
    assert sum(patch.get_height() for patch in rms.patches) == finished - 1
    assert rms.get_title() == f"1 of {finished} runs without a value"
    assert_laid_out(recorded, histogram)


@pytest.mark.slow
def test_a_constant_metric_gets_a_colour_bar_of_its_one_value(recorded, tmp_path):
    results = write_table(tmp_path / "runs.parquet", grid_rows(constant=42.5))
    sweep_plots.summary_plots(results, GRID_STUDY, tmp_path, "k1_k2_grid")
    [figure] = [figure for figure in recorded.texts if figure.axes[0].get_title().startswith("total_variation_tau_q")]
    axis, bar = figure.axes
    assert axis.get_title() == "total_variation_tau_q: the same in every finished run"
    assert list(bar.get_yticks()) == [42.5] and [t.get_text() for t in bar.get_yticklabels()] == ["42.5"]
    low, high = axis.images[0].norm.vmin, axis.images[0].norm.vmax
    assert low < 42.5 < high and high - low == pytest.approx(0.85)  # a finite scale around the value
    assert_laid_out(recorded, figure)
    histogram = next(figure for figure in recorded.texts if len(figure.axes) > 2)
    constant = histogram.axes[2]
    assert [t.get_text() for t in constant.get_xticklabels()] == ["42.5"]
    assert [patch.get_height() for patch in constant.patches] == [9]  # one bar of every finished run


@pytest.mark.slow
def test_each_cell_without_a_value_has_its_marking_in_the_legend(recorded, tmp_path):
    """Finished without a value (never settled), diverged, left the region, failed, and a
    point of the grid that has no run (a sweep cut short)."""
    rows = [row for row in grid_rows() if (row[K1], row[K2]) != (0.075, 0.08)]
    table = write_table(tmp_path / "runs.parquet", rows)
    sweep_plots.summary_plots(table, GRID_STUDY, tmp_path, "k1_k2_grid")
    [figure] = [figure for figure in recorded.texts if figure.axes[0].get_title() == "settling_time"]
    axis = figure.axes[0]
    legend = [text.get_text() for text in figure.legends[0].get_texts()]
    assert legend == ["left the model's region", "diverged", "failed", "finished, no value", "not run"]
    marked = {(round(p.get_x() + 0.5), round(p.get_y() + 0.5)): p.get_label() for p in axis.patches}
    assert marked == {(0, 0): "no_value", (0, 1): "no_value", (3, 0): "left_region", (3, 2): "diverged",
                      (2, 2): "failed", (1, 2): "not_run"}
    assert_laid_out(recorded, figure)


def test_a_real_sweep_keeps_the_units_in_its_table_and_labels_its_figures_with_them(
        recorded, native_ssps, tmp_path, capsys):
    """A 2 x 2 grid of the SP controller's gains, 4 s each: the parameters' units from the
    FMU, the metrics' from the AUV application; settling_time has no value in 4 s, so its
    map is not drawn."""
    import pyarrow.parquet as pq
    from orchestrate.sweep import run_sweep
    from orchestrate.sweep.column_units import column_units
    study = tmp_path / "gains.toml"
    study.write_text('stop_time = 4.0\nstep_size = 0.01\nmetrics = ["rms_e_v", "settling_time", "converged"]\n'
                     '[sampling]\nmethod = "grid"\n[parameters]\n'
                     '"controller.k1" = { values = [0.075, 0.15], unit = "rad/m" }\n'
                     '"controller.k2" = { values = [0.04, 0.08], unit = "rad/m" }\n')
    results = run_sweep(native_ssps["auv_sp_native"], study, workers=1, output=tmp_path / "sweep",
                        show_progress=False)
    assert column_units(pq.read_schema(results)) == {K1: "rad/m", K2: "rad/m", "rms_e_v": "m",
                                                     "settling_time": "s", "converged": "1"}
    assert sorted(path.name for path in (tmp_path / "sweep").glob("*.png")) == \
        ["heatmap_converged.png", "heatmap_rms_e_v.png", "histograms.png"]
    assert "heatmap_settling_time.png not drawn" in capsys.readouterr().err
    maps = {figure.axes[0].get_title(): figure for figure in recorded.texts if len(figure.axes) == 2}
    assert maps["rms_e_v"].axes[0].get_xlabel() == "controller.k1 [rad/m]"
    assert maps["rms_e_v"].axes[1].get_ylabel() == "rms_e_v [m]"
    for figure in recorded.texts:
        assert_laid_out(recorded, figure)


def test_every_auv_metric_declares_its_unit_the_fmus_unit_where_it_is_a_signals(auv_runs):
    """The application's units, against the controller FMU's modelDescription (a run's
    Result.units): an RMS or maximum of an error, a total variation of a torque, keep the
    signal's unit; an integral of it over time multiplies it by s."""
    from auv_cosim.app import APPLICATION
    from auv_cosim.metrics import metric_names
    units = APPLICATION.metric_units()
    assert set(units) == set(metric_names())
    signal_unit = auv_runs["SP", None].result.units
    for error in ("e_v", "e_h"):
        assert units[f"rms_{error}"] == units[f"max_{error}"] == signal_unit[f"controller.{error}"] == "m"
        assert units[f"iae_{error}"] == f"{signal_unit[f'controller.{error}']}.s"
    for torque in ("tau_q", "tau_r"):
        assert units[f"total_variation_{torque}"] == signal_unit[f"controller.{torque}"] == "N.m"
    assert units["settling_time"] == "s" and units["converged"] == "1"
