"""The monolithic reference of the Python API (auv_cosim.reference) against the independent
solve written from docs/model.md in the tests, and against its own invariants."""

import numpy as np
import pytest

from auv_cosim.reference import reference_closed_loop
from reference_closed_loop import reference_errors


@pytest.mark.slow
def test_api_reference_agrees_with_the_independent_spec_solve_without_disturbances():
    run = reference_closed_loop(plant_values={"disturbance_enabled": False}, stop_time=200.0,
                                output_step=0.05)
    e_v, e_h = reference_errors(run["time"])
    assert np.max(np.abs(run["e_v"] - e_v)) < 1e-8
    assert np.max(np.abs(run["e_h"] - e_h)) < 1e-8


def test_reference_output_grid_does_not_change_the_solution():
    coarse = reference_closed_loop(stop_time=5.0, output_step=0.1)
    fine = reference_closed_loop(stop_time=5.0, output_step=0.01)
    assert fine["x"][::10] == pytest.approx(coarse["x"], abs=1e-8)
    assert fine["tau_q"][::10] == pytest.approx(coarse["tau_q"], abs=1e-6)


def test_sp_disturbance_estimate_is_minus_tau_2_and_starts_at_zero():
    run = reference_closed_loop(stop_time=30.0, output_step=0.1)
    assert run["disturbance_estimate_q"][0] == 0.0
    late = run["time"] > 10.0
    # the ESO's first-order lag (0.24 s) cannot follow the 0.1 s noise, but stays near d_q
    assert np.sqrt(np.mean((run["disturbance_estimate_q"][late] - run["d_q"][late]) ** 2)) < 0.7


@pytest.mark.parametrize("controller", ["SpController", "BacksteppingController"])
def test_reference_controller_converges_on_the_default_helix(controller):
    run = reference_closed_loop(controller=controller, stop_time=200.0, output_step=0.1,
                                plant_values={"noise_enabled": False}, tolerance=1e-8)
    late = run["time"] > 150.0
    assert np.max(np.abs(run["e_v"][late])) < 0.05
    assert np.max(np.abs(run["e_h"][late])) < 0.05


def test_unknown_parameter_is_rejected_by_name():
    with pytest.raises(KeyError, match="m12"):
        reference_closed_loop(plant_values={"m12": 1.0}, stop_time=1.0)
