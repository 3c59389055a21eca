"""The sweep's heat map of a two-parameter grid (orchestrate.sweep.summary_plots): a finished
run shows its metric, and a run that did not finish shows its outcome, each of left_region,
diverged and failed in its own colour and hatch, with when it stopped."""

import numpy as np
import pytest
from matplotlib.colors import to_rgba

from orchestrate.sweep.summary_plots import EMPTY_CELL_STYLE, UNFINISHED_STYLE, grid_cells, heat_map, heat_maps

NAMES = ["controller.k1", "controller.k2"]
#: (k1, k2, status, time reached, settling time), in no particular order.
RUNS = [
    (0.3, 0.04, "left_region", 2.2, None),
    (0.075, 0.04, "ok", 600.0, 108.76),
    (0.6, 0.04, "diverged", 0.53, None),
    (0.075, 0.08, "ok", 600.0, None),          # finished, never settled
    (0.3, 0.08, "failed", None, None),
    (0.6, 0.08, "left_region", 0.6, None),
]


@pytest.fixture
def table():
    return [{"controller.k1": k1, "controller.k2": k2, "status": status, "time_reached": reached,
             "settling_time": settling} for k1, k2, status, reached, settling in RUNS]


def test_grid_cells_put_each_run_at_its_parameters_rank(table):
    xs, ys, cells = grid_cells(table, NAMES)
    assert xs == [0.075, 0.3, 0.6] and ys == [0.04, 0.08]
    assert cells[(0, 2)]["status"] == "diverged" and cells[(1, 1)]["status"] == "failed"
    assert cells[(0, 0)]["settling_time"] == 108.76


def test_each_unfinished_outcome_has_its_own_colour_and_hatch():
    styles = [(to_rgba(colour), hatch) for colour, hatch, _ in UNFINISHED_STYLE.values()]
    assert len(set(styles)) == len(styles) == 4
    assert set(UNFINISHED_STYLE) == {"left_region", "diverged", "failed", "terminated"}


def test_the_map_draws_values_where_runs_finished_and_outcomes_where_they_did_not(table):
    figure = heat_map(table, NAMES, "settling_time")
    axis = figure.axes[0]
    image = axis.images[0].get_array()
    assert image[0, 0] == 108.76
    assert np.isnan(image.filled(np.nan)[1, 0])  # ok but not settled: no colour, the word
    cells = {(round(p.get_x() + 0.5), round(p.get_y() + 0.5)): p for p in axis.patches}
    expected = {(1, 0): "left_region", (2, 0): "diverged", (1, 1): "failed", (2, 1): "left_region",
                (0, 1): "no_value"}
    assert set(cells) == set(expected)  # none over a finished run with a value
    for (j, i), status in expected.items():
        colour, hatch, _ = {**UNFINISHED_STYLE, **EMPTY_CELL_STYLE}[status]
        assert cells[(j, i)].get_facecolor() == pytest.approx(to_rgba(colour))
        assert (cells[(j, i)].get_hatch() or "") == hatch
    texts = {text.get_text() for text in axis.texts}
    assert {"109", "none", "left region\nt = 2.2 s", "diverged\nt = 0.53 s", "failed",
            "left region\nt = 0.6 s"} <= texts
    assert [t.get_text() for t in figure.legends[0].get_texts()] == \
        ["left the model's region", "diverged", "failed", "finished, no value"]


def test_heat_maps_write_one_png_per_metric(table, tmp_path):
    written = heat_maps(table, NAMES, ["settling_time"], tmp_path)
    assert written == [tmp_path / "heatmap_settling_time.png"]
    assert written[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
