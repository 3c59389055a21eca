"""A controller added through the registry alone: one declaration and its FMU class give a
Python FMU, an AUV system with the plant, a closed-loop run with the paper's figures and
the summary, the sweep's metrics, and a native build that says the model has no C twin."""

import json
import os
from pathlib import Path

import numpy as np
import pytest

from auv_cosim import registry
from auv_cosim.app import APPLICATION
from auv_cosim.build import build_model_fmu, model_fmu_is_up_to_date
from auv_cosim.native_build import build_native_ssps, native_models
from auv_cosim.systems import build_auv_ssps, write_auv_ssp
from conftest import TESTS
from orchestrate import api
from orchestrate.cli import main

TOY = registry.Model(
    "ToyController", registry.CONTROLLER, TESTS / "fmus" / "ToyController.py",
    carries=(registry.package_folder("auv_cosim.controller_fmu") / "path_controller.py",),
    estimates={"q": ("tau_q", 1.0), "r": ("tau_r", 1.0)},
    system="auv_toy", description="Underactuated AUV with the test's rate-damping controller")


@pytest.fixture
def toy(monkeypatch):
    """The toy controller in the registry for one test."""
    monkeypatch.setitem(registry.MODELS, TOY.name, TOY)
    return TOY


@pytest.mark.slow
def test_one_declaration_gives_an_fmu_a_system_a_run_with_figures_and_metrics(toy, project_fmus, tmp_path, capsys):
    fmus = {"AuvPlant": project_fmus["AuvPlant"], toy.name: build_model_fmu(toy, tmp_path / "fmu")}
    ssp = write_auv_ssp("auv_toy", fmus, tmp_path / "auv_toy.ssp")

    output = tmp_path / "run"
    assert main(["run", str(ssp), "--stop-time", "20", "--output", str(output)]) == 0
    printed = capsys.readouterr().out
    for figure in ("path.png", "errors_velocities.png", "torques.png", "disturbances.png"):
        assert (output / figure).read_bytes()[:4] == b"\x89PNG", figure
    assert "e_v         final" in printed and "e_h         final" in printed
    assert json.loads((output / "results.json").read_text())["models"] == {
        "plant": "AuvPlant", "controller": "ToyController"}

    run = api.run(ssp, stop_time=20.0)
    metrics = APPLICATION.metrics(run.result, {"transient": 10.0, "settling_band": 0.1})
    assert set(APPLICATION.metric_names()) <= set(metrics)
    assert metrics["converged"] is False  # rate damping alone does not follow the path
    # the declared estimate is the controller's tau_q: its error is tau_q - d_q, whose RMS
    # over time from 10 s is, by the trapezoidal rule written out here,
    time, result = run.result.time, run.result
    error = result["controller.tau_q"] - result["plant.d_q"]
    steady = time >= 10.0
    t, e = time[steady], error[steady]
    expected = np.sqrt(np.sum(0.5 * (e[1:] ** 2 + e[:-1] ** 2) * np.diff(t)) / (t[-1] - t[0]))
    assert metrics["rms_disturbance_estimate_error_q"] == pytest.approx(expected, rel=1e-12)


@pytest.mark.slow
def test_a_controller_without_a_c_twin_is_built_as_a_python_fmu_and_said_so(toy, monkeypatch, tmp_path):
    monkeypatch.setattr(registry, "MODELS", {"AuvPlant": registry.MODELS["AuvPlant"], toy.name: toy})
    monkeypatch.setenv("ORCHESTRATE_BUILD_DIR", str(tmp_path / "build"))
    assert native_models() == ["AuvPlant"]
    lines = []
    written = APPLICATION.build(lines.append)
    assert "ToyController: no native twin declared in the registry, Python FMU only" in lines
    names = sorted(Path(path).name for path in written)
    assert names == ["AuvPlant.fmu", "AuvPlant_fmi3.fmu", "AuvPlant_native.fmu", "ToyController.fmu",
                     "auv_toy.ssp"]
    # no native system can be made of it: none is written
    assert build_native_ssps(fmu_dir=tmp_path / "build" / "fmu", ssp_dir=tmp_path / "ssp") == {}


def test_a_python_fmu_older_than_its_sources_is_built_again_before_a_run(tmp_path):
    """A checkout changed by a pull kept running its old FMUs: build_auv_ssps built only
    the missing ones (an old plant then lacked the parameters of a newer set)."""
    fmu_dir, ssp_dir = tmp_path / "fmu", tmp_path / "ssp"
    build_auv_ssps(["auv_sp"], fmu_dir=fmu_dir, ssp_dir=ssp_dir)
    plant = fmu_dir / "AuvPlant.fmu"
    built = plant.stat().st_mtime_ns
    build_auv_ssps(["auv_sp"], fmu_dir=fmu_dir, ssp_dir=ssp_dir)
    assert plant.stat().st_mtime_ns == built  # up to date: not built again
    os.utime(plant, (0, 0))  # older than the core it carries, as after a pull
    build_auv_ssps(["auv_sp"], fmu_dir=fmu_dir, ssp_dir=ssp_dir)
    assert plant.stat().st_mtime > 0
    assert model_fmu_is_up_to_date(registry.MODELS["AuvPlant"], fmu_dir)
    assert (ssp_dir / "auv_sp.ssp").stat().st_mtime >= plant.stat().st_mtime  # the archive follows
