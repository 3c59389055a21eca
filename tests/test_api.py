"""The Python API (orchestrate.run and its two steps, planned and execute): what it gives
back, in memory and on disk, for a run that finishes and one an FMU stops."""

import json

import numpy as np
import pytest

import orchestrate
from conftest import write_ssd
from orchestrate import api

FAILING = [("u", "input"), ("y", "output", "s"), ("echo", "output")]
GAIN = [("u", "input"), ("y", "output")]


@pytest.fixture
def failing_system(tmp_path, toy_fmus):
    """The C FMU 'Failing' (y = t; fmi2DoStep returns fmi2Error from t = 3 s) into a gain of 2."""
    return write_ssd(tmp_path / "failing_system", toy_fmus,
                     {"failing": ("Failing", FAILING), "gain": ("Gain", GAIN)},
                     [("failing.y", "gain.u")], experiment=(0.0, 10.0, 0.5))


def test_run_gives_the_rows_with_units_causalities_and_models_in_memory(failing_system):
    run = orchestrate.run(failing_system, stop_time=2.0)
    assert run.ok and run.status == "ok" and run.error is None and run.time_reached == 2.0
    # gain.u is failing.y's value: its column (connected aliases are recorded once)
    assert run.result.columns == ["time", "failing.u", "failing.y", "failing.echo", "gain.y"]
    assert list(run.result.time) == [0.5 * k for k in range(5)]
    # the gain doubles what the ramp y = t feeds it: exact in binary for these points
    assert np.array_equal(run.result["gain.y"], 2.0 * run.result.time)
    assert run.result.units["failing.y"] == "s"
    assert run.result.causalities["failing.u"] == "input" and run.result.causalities["gain.y"] == "output"
    assert run.result.models == {"failing": "Failing", "gain": "Gain"}
    assert run.results_file is None and run.sidecar is None  # nothing written without output


def test_a_bare_variable_name_resolves_only_where_one_column_has_it(failing_system):
    result = orchestrate.run(failing_system, stop_time=1.0).result
    assert result.resolve("echo") == "failing.echo"
    with pytest.raises(orchestrate.OrchestrateError, match="'y' is ambiguous: .*failing.y.*gain.y"):
        result.resolve("y")
    with pytest.raises(orchestrate.OrchestrateError, match="no variable 'speed'"):
        result.resolve("speed")


def test_a_run_an_fmu_stops_comes_back_diverged_with_its_rows_and_the_files_written(failing_system, tmp_path):
    run = orchestrate.run(failing_system, output=tmp_path / "out", format="csv")
    # it had started: a refusal after the start is a result about the trajectory (orchestrate.outcomes)
    assert not run.ok and run.status == "diverged" and run.region is None and run.time_reached == 3.0
    assert run.error.startswith("FMU 'failing': fmi2DoStep returned fmi2Error at t = 3 s")
    assert list(run.result.time) == [0.5 * k for k in range(7)]
    loaded = orchestrate.load_result(run.results_file)
    assert loaded.columns == run.result.columns and np.array_equal(loaded.data, run.result.data)
    assert loaded.units == run.result.units and loaded.models == run.result.models
    sidecar = json.loads(run.sidecar.read_text())
    assert sidecar["status"] == "diverged" and sidecar["time_reached"] == 3.0 and sidecar["rows"] == 7


def test_planned_then_execute_is_run_in_two_steps(failing_system):
    with api.planned(failing_system, stop_time=1.0, algorithm="jacobi") as plan:
        assert (plan.start_time, plan.stop_time, plan.step_size, plan.algorithm) == (0.0, 1.0, 0.5, "jacobi")
        seen = []
        run = api.execute(plan, progress=lambda k, steps: seen.append((k, steps)))
    assert seen == [(0, 2), (1, 2), (2, 2)] and run.ok


def test_bad_options_are_refused_before_any_fmu_runs(failing_system):
    with pytest.raises(orchestrate.OrchestrateError, match="step size -1.0 must be > 0"):
        orchestrate.run(failing_system, step_size=-1.0)
    with pytest.raises(orchestrate.OrchestrateError, match="cannot record 'gain.speed'"):
        orchestrate.run(failing_system, variables=["gain.speed"])
