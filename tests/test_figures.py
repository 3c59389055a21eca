"""Figures drawn fast and the same: long series decimated to each bucket's extrema
(orchestrate.plotting.decimated), the AUV figures drawn side by side in forked processes
(draw_in_parallel), against the same figures drawn from every sample in one process."""

import os

import numpy as np
import pytest
from PIL import Image

from auv_cosim import figures
from auv_cosim.runs import AuvRun
from orchestrate import plotting
from orchestrate.results import Result

ROWS = 60001  # the default scenario: 600 s at 10 ms


def test_decimation_keeps_each_buckets_ends_and_the_extrema_of_every_coordinate():
    rng = np.random.default_rng(5)
    t = np.arange(ROWS) * 0.01
    y = np.cumsum(rng.standard_normal(ROWS))
    z = np.sin(t) + 0.1 * rng.standard_normal(ROWS)
    keep = plotting.decimated(t, y, z, buckets=500)
    size = -(-ROWS // 500)
    assert len(keep) <= 6 * 500 and np.all(np.diff(keep) > 0)
    for start in range(0, ROWS, size):
        bucket = np.arange(start, min(start + size, ROWS))
        kept = keep[(keep >= bucket[0]) & (keep <= bucket[-1])]
        assert kept[0] == bucket[0] and kept[-1] == bucket[-1]
        for values in (y, z):
            assert values[kept].min() == values[bucket].min() and values[kept].max() == values[bucket].max()


def test_a_short_or_non_finite_series_is_drawn_whole():
    assert plotting.decimated(np.arange(3000.0), buckets=2000).tolist() == list(range(3000))
    gap = np.ones(10000)
    gap[4321] = np.nan
    assert len(plotting.decimated(np.arange(10000.0), gap, buckets=100)) == 10000


def synthetic_auv_run():
    """A plant-and-SP-controller Result of the default scenario's length: a noisy helix, noisy
    errors, torques and disturbances (what makes dense figures)."""
    rng = np.random.default_rng(11)
    t = np.arange(ROWS) * 0.01
    noise = lambda scale: scale * rng.standard_normal(ROWS)  # noqa: E731
    plant = {"x": 20 * np.cos(t / 30) + noise(0.01), "y": 20 * np.sin(t / 30) + noise(0.01),
             "z": 0.05 * t + noise(0.01), "psi": t / 30 + np.pi / 2, "v": noise(0.02), "w": noise(0.02),
             "q": noise(0.05), "r": 1 / 30 + noise(0.05), "e_v": np.exp(-t / 50) + noise(1e-3),
             "e_h": -np.exp(-t / 40) + noise(1e-3), "theta_e": noise(0.01), "psi_e": noise(0.01),
             "d_q": 3 * np.sin(t / 100) + noise(0.8), "d_r": 3 * np.cos(t / 100) + noise(0.8)}
    controller = {"tau_q": noise(2.0), "tau_r": noise(2.0), "tau_q2": -plant["d_q"] + noise(0.3),
                  "tau_r2": -plant["d_r"] + noise(0.3)}
    columns = ["time", *(f"plant.{n}" for n in plant), *(f"controller.{n}" for n in controller)]
    data = np.column_stack([t, *plant.values(), *controller.values()])
    return AuvRun.of(Result(columns, data, {"plant": "AuvPlant", "controller": "SpController"}))


def pixels(path):
    return np.asarray(Image.open(path).convert("RGB")).astype(int)


@pytest.fixture(scope="module")
def drawn_both_ways(tmp_path_factory):
    """The four figures of one run: from every sample, and decimated (and in parallel)."""
    run = synthetic_auv_run()
    folders = {kind: tmp_path_factory.mktemp(kind) for kind in ("full", "decimated")}
    everything = pytest.MonkeyPatch()
    everything.setattr(plotting, "BUCKETS", 10 ** 9)
    try:
        figures.auv_figures(run, folders["full"])
    finally:
        everything.undo()
    figures.auv_figures(run, folders["decimated"])
    return folders


@pytest.mark.parametrize("name", figures.AUV_FIGURES)
@pytest.mark.slow
def test_a_decimated_figure_differs_from_the_full_one_in_few_pixels(drawn_both_ways, name):
    """The same size, and few pixels visibly apart (by more than a quarter of the range in a
    channel; measured on this synthetic run: 0.1 .. 0.5 % for solid lines, 1.1 % with the
    dashed estimates): a line's extent in each pixel column is the same; what moves is the
    antialiasing at its edges and the phase of a dashed line's dashes over a noisy series."""
    full, decimated = (pixels(folder / name) for folder in drawn_both_ways.values())
    assert full.shape == decimated.shape
    apart = np.abs(full - decimated).max(axis=2) > 64
    assert apart.mean() < 0.015, f"{apart.mean():.2%} of the pixels differ visibly"


@pytest.mark.slow
def test_every_line_drawn_keeps_the_extrema_of_its_full_series(monkeypatch, tmp_path):
    """Each Line2D of the four figures (drawn in this process) against the series it
    decimates: the same minimum and maximum of every coordinate, its points a subset."""
    run = synthetic_auv_run()
    lines = []

    def keep_lines(figure, target):
        lines.extend(line for axes in figure.axes for line in axes.get_lines())
        return plotting.save(figure, target)
    monkeypatch.setattr(figures, "save", keep_lines)
    monkeypatch.setattr(os, "cpu_count", lambda: 1)
    figures.auv_figures(run, tmp_path)
    series = [run[name] for name in figures.AUV_VARIABLES] + [run.estimate(a)[0] for a in figures.AXES]
    series += list(figures.path_point(run))
    time_lines = [line for line in lines if len(line.get_xdata()) and line.get_xdata()[-1] == run.time[-1]]
    assert len(time_lines) == 8 + 2 + 4
    for line in time_lines:
        y = np.asarray(line.get_ydata())
        match = [s for s in series if s.min() == y.min() and s.max() == y.max() and np.isin(y, s).all()]
        assert match and len(y) < len(run.time) / 4


@pytest.mark.slow
def test_figures_drawn_in_parallel_are_those_drawn_in_one_process(drawn_both_ways, monkeypatch, tmp_path):
    monkeypatch.setattr(os, "cpu_count", lambda: 1)
    figures.auv_figures(synthetic_auv_run(), tmp_path)
    for name in figures.AUV_FIGURES:
        assert (tmp_path / name).read_bytes() == (drawn_both_ways["decimated"] / name).read_bytes()


def test_a_share_a_child_fails_to_draw_is_drawn_again_here(tmp_path, capfd):
    parent = os.getpid()

    def draw(target):
        if os.getpid() != parent:
            raise RuntimeError("this child cannot draw")
        target.write_text("drawn here")
    targets = plotting.draw_in_parallel([(draw, tmp_path / f"{k}.txt") for k in range(4)])
    assert [t.read_text() for t in targets] == ["drawn here"] * 4
    if (os.cpu_count() or 1) > 1 and hasattr(os, "fork"):
        assert "this child cannot draw" in capfd.readouterr().err
