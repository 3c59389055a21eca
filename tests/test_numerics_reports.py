"""The convergence study and the paper reproduction report end to end (short runs into
tmp_path), and docs/numerics.md's accuracy figures: at h = 0.01 s with disturbances off, the
default scheme's e_v and e_h within 3.3 mm and 0.93 mm of the monolithic reference over the
600 s (the target was 5 mm)."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import REPOSITORY
from auv_cosim.systems import build_auv_ssps
from orchestrate.cli import main
from auv_cosim.reference import reference_closed_loop
from orchestrate.numerics import observed_orders
from orchestrate.results import read_results

BENCHMARKS = REPOSITORY / "benchmarks"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def fmu_dir(project_fmus):
    return Path(project_fmus["AuvPlant"]).parent


def run_script(name, *arguments):
    completed = subprocess.run([sys.executable, str(BENCHMARKS / name), *map(str, arguments)],
                               capture_output=True, text=True, timeout=300)
    assert completed.returncode == 0, completed.stderr
    return completed.stdout


def is_png(path):
    return path.read_bytes()[:8] == PNG_SIGNATURE


@pytest.mark.slow
def test_convergence_study_runs_end_to_end_and_writes_its_tables_and_plot(fmu_dir, tmp_path):
    run_script("convergence.py", "--stop-time", 5, "--steps", "0.1,0.05", "--tolerances", "1e-3",
               "--output", tmp_path, "--fmu-dir", fmu_dir)
    text = (tmp_path / "convergence.md").read_text()
    for heading in ("## `default`", "## `jacobi`", "## `gauss-seidel`", "## Adaptive stepping"):
        assert heading in text
    assert is_png(tmp_path / "convergence.png")
    # the default scheme is first order: halving h halves the deviation. Measured 0.994, 0.998,
    # 0.994 (e_v, e_h, position; the table rounds them to 0.99, 1, 0.99): docs/numerics.md's
    # "0.99 .. 1.00", with the table's rounding (down to 0.985) as the margin
    row = next(line for line in text.splitlines() if line.startswith("| 0.05 |"))
    orders = [float(cell) for cell in row.strip("|").split("|")[3::2]]
    assert all(0.99 <= order <= 1.0 for order in orders), orders
    # re-rendering from the stored measurements gives the same tables
    again = tmp_path / "again"
    run_script("convergence.py", "--from-json", tmp_path / "convergence.json", "--output", again)
    assert (again / "convergence.md").read_text() == text


def short_study(parameter_set, metrics, parameters):
    """A study file's text: a grid of ``parameters`` (TOML lines), 5 s runs at 0.05 s."""
    return "\n".join([f'description = "test: {parameter_set}"', f'parameter_set = "{parameter_set}"',
                      "stop_time = 5.0", "step_size = 0.05", "transient = 2.0", f"metrics = {metrics!r}",
                      "[sampling]", 'method = "grid"', "[parameters]", *parameters]).replace("'", '"') + "\n"


#: The report's three studies, shrunk to a few 5 s runs (the shipped ones are 600 s grids).
SHORT_STUDIES = {
    "noise": short_study("paper", ["total_variation_tau_q", "total_variation_tau_r", "converged"], [
        '"plant.noise_slot" = { values = [0.05, 0.1, 1.0], unit = "s" }', '"plant.noise_seed" = { values = [1, 2] }']),
    "rates": short_study("saturated", ["settling_time", "converged"], [
        '"plant.max_pitch_torque_rate" = { values = [26.0, 80.0], unit = "N.m/s" }',
        '"plant.max_yaw_torque_rate" = { values = [26.0, 80.0], unit = "N.m/s" }']),
    "k1-k2": short_study("paper", ["settling_time", "converged"], [
        '"controller.k1" = { values = [0.075, 0.6], unit = "rad/m" }',
        '"controller.k2" = { values = [0.04], unit = "rad/m" }']),
    "robustness": short_study("paper", ["max_e_v", "max_e_h", "converged"], [
        '"plant.Y_v" = { values = [-300.0, -150.0], unit = "kg/s" }']),
}


@pytest.mark.slow
def test_paper_report_runs_end_to_end_with_its_claims_studies_and_actuator_section(fmu_dir, tmp_path):
    pytest.importorskip("dask.distributed", reason="the report's studies are sweeps")
    options = []
    for name, text in SHORT_STUDIES.items():
        (tmp_path / f"{name}.toml").write_text(text, encoding="utf-8")
        options += [f"--{name}-study", tmp_path / f"{name}.toml"]
    output = tmp_path / "docs"
    run_script("reproduce_paper.py", "--stop-time", 5, "--step-size", 0.05, "--transient", 2,
               "--output", output, "--fmu-dir", fmu_dir, "--workers", 2, *options)
    text = (output / "results.md").read_text()
    lines = text.splitlines()
    assert "load average (1, 5, 15 min)" in lines[2]
    # the claims table comes first, one row per claim, every verdict one of the three kinds
    header = lines.index("| # | where | claim | metric | SP | backstepping | verdict |")
    assert header < lines.index("## Scenario")
    rows = [line for line in lines[header + 2:] if line.startswith("| ")][:9]
    assert [row.split(" | ")[0] for row in rows] == [f"| {k}" for k in range(1, 10)]
    measured = json.loads((output / "reproduction" / "measurements.json").read_text())
    assert len(measured["claims"]) == 9
    for row, claim in zip(rows, measured["claims"]):
        verdict = row.rsplit(" | ", 1)[1].rstrip(" |")
        assert verdict.replace("\\|", "|") == claim["verdict"]
        assert verdict.startswith(("holds", "does not hold"))
    # the noise study: one table row per hold time of the study
    assert all(f"| {hold} |" in text for hold in ("0.05", "0.1", "1"))
    assert measured["noise_study"]["runs"] == {"SP": 6, "backstepping": 6}
    # k1 = 0.6 pitches out of the law's region at 0.55 s; the report says so, as the status
    assert measured["k1_k2"]["outcomes"] == {"left_region": 1, "ok": 1}
    assert "(0.6 rad/m, 0.55 s)" in text
    # the actuator section: each controller with each limit, the windup figure
    assert text.count("| both: the `saturated` set |") == 4  # SP, backstepping and their anti-windup variants
    # the robustness study's distribution per controller and the one-at-a-time cases
    assert measured["robustness"]["draws"]["SP"]["runs"] == 2
    assert "| sway and heave damping x 0.5 |" in text and is_png(output / "reproduction" / "robustness.png")
    # the gain conditions over the map, counted against its two runs
    assert all(sum(counts.values()) == 2 for counts in measured["gain_conditions"]["map"].values())
    assert "conditions_50_53" in measured["gain_conditions"]["map"]
    # the scenario's table marks whose each parameter is; the hand-tuned baseline is judged beside the defaults
    assert "| helix centre, radius, turning direction | (0, 0) m, 30 m, clockwise | **the project's choice** |" in text
    assert "| backstepping, `matched_convergence` | verdict |" in text
    assert is_png(output / "reproduction" / "gain_conditions.png")
    for figure in ("noise_study", "actuators", "comparison"):
        assert is_png(output / "reproduction" / f"{figure}.png") and f"reproduction/{figure}.png" in text
    # no run of the 5 s grids settles: their settling-time maps would be empty panels, so the
    # report says there is none where each would be
    for alt, figure in (("k1 x k2", output / "sweep_k1_k2_settling_time.png"),
                        ("SP", output / "reproduction" / "actuator_rates_sp.png"),
                        ("backstepping", output / "reproduction" / "actuator_rates_backstepping.png")):
        assert not figure.exists() and figure.name not in text
        assert any(line.startswith(f"*{alt}") and line.endswith("no map, since no run of the grid settled "
                                                                "within its stop time.*") for line in lines)
    for folder in ("sp", "backstepping"):
        for figure in ("path", "errors_velocities", "torques", "disturbances"):
            path = output / "reproduction" / folder / f"{figure}.png"
            assert is_png(path) and f"reproduction/{folder}/{figure}.png" in text
    assert "| metric | SP | backstepping |" in text and "noise seed" in text


def test_observed_order_between_successive_steps():
    orders = observed_orders([0.1, 0.05, 0.01, 0.005], [4e-2, 1e-2, 4e-4, None])
    assert orders[0] is None and orders[3] is None
    assert orders[1] == pytest.approx(2.0) and orders[2] == pytest.approx(2.0)
    assert observed_orders([0.1], [1.0]) == [None]
    assert math.isclose(observed_orders([0.2, 0.1], [3.0, 1.5])[1], 1.0)


#: The largest deviation from the reference of the default scheme at h = 0.01 s, disturbances
#: off, 600 s (m): measured 3.291 mm (e_v) and 0.9316 mm (e_h), as docs/numerics.md and
#: docs/convergence.md say; the bounds leave 6 % and 7 % (deterministic numbers: the margin is
#: for libm's last bits on other machines, not for chance).
DEFAULT_SCHEME_DEVIATION_BOUNDS = {"e_v": 3.5e-3, "e_h": 1.0e-3}


@pytest.mark.slow  # one 600 s run at 10 ms and the reference: about 20 s each
def test_default_scheme_at_10_ms_stays_within_the_documented_deviation_of_the_reference(fmu_dir, tmp_path):
    ssp = build_auv_ssps(["auv_sp"], fmu_dir=fmu_dir, ssp_dir=tmp_path)["auv_sp"]
    recorded = "plant.x,plant.y,plant.z,controller.e_v,controller.e_h"
    assert main(["run", str(ssp), "--parameter-set", "no_disturbance", "--step-size", "0.01",
                 "--stop-time", "600", "--no-plot", "--variables", recorded,
                 "--output", str(tmp_path / "run")]) == 0
    columns, data = read_results(tmp_path / "run" / "results.csv")
    # the reference on a 50 ms grid: every fifth row; the deviations vary over seconds
    reference = reference_closed_loop(plant_values={"disturbance_enabled": False},
                                      stop_time=600.0, output_step=0.05)
    rows = data[::5]
    assert rows[:, 0] == pytest.approx(reference["time"], abs=1e-9)
    for name, bound in DEFAULT_SCHEME_DEVIATION_BOUNDS.items():
        deviation = np.max(np.abs(rows[:, columns.index(f"controller.{name}")] - reference[name]))
        assert deviation < bound, f"{name} deviates {deviation:.4g} m from the reference (bound {bound:g} m)"


def test_a_quick_or_shortened_convergence_study_never_replaces_the_committed_report():
    import argparse
    import importlib.util
    spec = importlib.util.spec_from_file_location("convergence_benchmark", BENCHMARKS / "convergence.py")
    convergence = importlib.util.module_from_spec(spec)
    sys.path.insert(0, str(BENCHMARKS))  # the script's own helper modules, as when it runs
    try:
        spec.loader.exec_module(convergence)
    finally:
        sys.path.remove(str(BENCHMARKS))

    def folder(**given):
        options = dict(output=None, quick=False, stop_time=None, from_json=None) | given
        return Path(convergence.report_folder(argparse.Namespace(**options)))
    assert folder() == REPOSITORY / "docs"
    assert folder(quick=True) == REPOSITORY / "build" / "convergence-quick"
    assert folder(stop_time=60.0) == REPOSITORY / "build" / "convergence-quick"
    assert folder(quick=True, output="elsewhere") == Path("elsewhere")
