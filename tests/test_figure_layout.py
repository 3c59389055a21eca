"""The layout of every figure the project draws (issue 14): drawn on short real runs (the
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
from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure
from matplotlib.legend import Legend
from matplotlib.text import Text

import orchestrate
from auv_cosim import figures, studies
from auv_cosim.runs import AuvRun
from orchestrate import plots
from orchestrate.sweep import plots as sweep_plots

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
    """A minute of each controller on the paper's scenario, and of each with the
    ``saturated`` actuators (the native systems, through the public API)."""
    runs = {}
    for controller, ssp in (("SP", "auv_sp_native"), ("backstepping", "auv_backstepping_native")):
        for parameter_set in (None, "saturated"):
            run = orchestrate.run(native_ssps[ssp], stop_time=60.0, parameter_set=parameter_set)
            assert run.ok, run.error
            runs[controller, parameter_set] = AuvRun.of(run.result)
    return runs


def drawn_figures(recorded):
    return list(recorded.texts)


# ------------------------------------------------------------------------------ the AUV figures
@pytest.mark.parametrize("name", figures.AUV_FIGURES)
def test_the_paper_figures_of_a_run_have_no_overlapping_labels_and_units_on_every_axis(
        recorded, auv_runs, tmp_path, name):
    drawings = dict(zip(figures.AUV_FIGURES, (figures.path_figure, figures.errors_velocities_figure,
                                              figures.torques_figure, figures.disturbances_figure)))
    drawings[name](auv_runs["SP", None], tmp_path / name)
    [figure] = drawn_figures(recorded)
    assert_laid_out(recorded, figure)


def test_the_controller_comparison_has_no_overlapping_labels(recorded, auv_runs, tmp_path):
    figures.controller_comparison({"SP": auv_runs["SP", None], "backstepping": auv_runs["backstepping", None]},
                                  tmp_path / "comparison.png", steady_from=30.0)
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


def test_the_time_plot_has_no_overlapping_labels_and_the_variables_units(recorded, auv_runs, tmp_path):
    result = auv_runs["SP", None].result
    plots.time_plot(result, ["plant.x", "controller.tau_q", "e_h"], tmp_path / "plot.png")
    [figure] = drawn_figures(recorded)
    assert_laid_out(recorded, figure)
    assert [axes.get_ylabel() for axes in figure.axes] == ["plant.x [m]", "controller.tau_q [N.m]",
                                                           "controller.e_h [m]"]
