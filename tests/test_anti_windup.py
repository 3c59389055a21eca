"""The saturation-aware controllers (SpAntiWindupController, docs/model.md#saturation-aware-sp-controller,
and BacksteppingAntiWindupController, docs/model.md#saturation-aware-backstepping-controller) in closed
loop with the plant, Python FMUs at h = 10 ms: each its base controller bit for bit while its
commands stay within its limits, and convergence to the 0.1 m band under the `saturated` set
(the fins' 13 N m and 26 N m/s) from the paper's initial condition, where the base controller
winds up and does not converge. Their C twins are pinned to the Python FMUs by
tests/test_native_fmus.py (the cross-check at every communication point)."""

import numpy as np
import pytest

from auv_core.parameters import ACTUATORS, defaults
from auv_cosim.metrics import SETTLING_BAND, TRANSIENT
from fmpy_loop import Instance, closed_loop
from test_native_fmus import PLANT_PARAMETER_SETS

STEP = 0.01
SHARED = ("x", "y", "z", "theta", "psi", "v", "w", "q", "r", "tau_q", "tau_r",
          "e_v", "e_h", "theta_e", "psi_e", "tau_q_applied", "tau_r_applied")
#: Each saturation-aware controller: its base controller and the outputs of its integral
#: action (the ESO's tau_2; the backstepping law's estimates).
BASE = {"SpAntiWindupController": ("SpController", ("tau_q2", "tau_r2")),
        "BacksteppingAntiWindupController": ("BacksteppingController", ("d_q_estimate", "d_r_estimate"))}
#: Limits the paper's scenario never reaches: its commands stay below 200 N m and change by
#: less than 100 N m per step (asserted below), so these make every limit inactive.
FAR_LIMITS = {"pitch_torque_limit": 1000.0, "yaw_torque_limit": 1000.0,
              "pitch_torque_rate_limit": 1e6, "yaw_torque_rate_limit": 1e6}


def run(project_fmus, controller, parameter_set, stop_time, controller_values=None, record=SHARED):
    plant = Instance(project_fmus["AuvPlant"], "plant", PLANT_PARAMETER_SETS[parameter_set]).initialize()
    control = Instance(project_fmus[controller], "controller", controller_values).initialize()
    recorded = closed_loop(plant, control, stop_time, STEP, record=record)
    assert not any(status for driver in (plant, control) for status in driver.statuses)
    return {name: np.array(values) for name, values in recorded.items()}


@pytest.mark.parametrize("controller", BASE)
def test_below_its_limits_it_is_its_base_controller_bit_for_bit(project_fmus, controller):
    base, integral = BASE[controller]
    shared = (*SHARED, *integral)
    unlimited = run(project_fmus, base, "paper", 60.0, record=shared)
    limited = run(project_fmus, controller, "paper", 60.0, FAR_LIMITS, record=(*shared, "tau_q_law", "tau_r_law"))
    # the limits are not reached: the commands stay inside them, in size and step to step
    for axis, limit, rate in (("q", "pitch_torque_limit", "pitch_torque_rate_limit"),
                              ("r", "yaw_torque_limit", "yaw_torque_rate_limit")):
        command = unlimited[f"tau_{axis}"]
        assert np.max(np.abs(command)) < FAR_LIMITS[limit]
        assert np.max(np.abs(np.diff(command))) < FAR_LIMITS[rate] * STEP
        assert np.array_equal(limited[f"tau_{axis}_law"], command)
    for name in shared:
        assert np.array_equal(limited[name], unlimited[name]), name


@pytest.mark.parametrize("controller", BASE)
def test_with_its_default_limits_it_commands_within_them_and_differs_from_its_base(project_fmus, controller):
    unlimited = run(project_fmus, BASE[controller][0], "paper", 5.0)
    limited = run(project_fmus, controller, "paper", 5.0)
    limit = defaults(ACTUATORS).max_pitch_torque
    assert np.max(np.abs(unlimited["tau_q"])) > 10 * limit  # the paper's law asks for far more
    assert np.max(np.abs(limited["tau_q"])) == limit and np.max(np.abs(limited["tau_r"])) <= limit


def steady_errors(recorded):
    steady = recorded["time"] >= TRANSIENT
    return max(np.max(np.abs(recorded["e_v"][steady])), np.max(np.abs(recorded["e_h"][steady])))


@pytest.mark.slow  # 600 s closed loops at h = 10 ms through the Python FMUs
@pytest.mark.parametrize("controller, converges", [
    ("SpAntiWindupController", True), ("SpController", False),
    ("BacksteppingAntiWindupController", True), ("BacksteppingController", False)])
def test_under_the_saturated_set_it_converges_to_the_band_where_its_base_controller_winds_up(
        project_fmus, controller, converges):
    integral = next(outputs for name, (base, outputs) in BASE.items() if controller in (name, base))
    recorded = run(project_fmus, controller, "saturated", 600.0, record=(*SHARED, *integral))
    limits = defaults(ACTUATORS)
    assert np.max(np.abs(recorded["tau_q_applied"])) <= limits.max_pitch_torque
    error = steady_errors(recorded)
    if converges:
        assert error < SETTLING_BAND, error
        # no windup: the commands are what the fins give, the integral action stays of the
        # disturbance's size (d_q is within 6 N m in this scenario)
        assert np.max(np.abs(recorded["tau_q"])) <= limits.max_pitch_torque
        assert np.max(np.abs(recorded[integral[0]][recorded["time"] >= TRANSIENT])) < 10.0
    else:
        assert error > 1.0, error
        assert np.max(np.abs(recorded["tau_r"])) > 100 * limits.max_yaw_torque
