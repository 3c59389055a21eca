"""The backstepping controller (docs/model.md#backstepping-baseline): the law's functions
against hand-derived numbers, its designed error dynamics and Lyapunov decrease on the
nominal plant, and the FMU following the default helix with every disturbance on."""

import math

import numpy as np
import pytest
from fmpy import read_model_description

from auv_core.backstepping import (backstepping_torques, disturbance_estimate_rate,
                                   pitch_acceleration_command, pitch_rate_command,
                                   pitch_rate_command_rate, pitch_torque, pitch_tracking_error,
                                   yaw_acceleration_command, yaw_rate_command,
                                   yaw_rate_command_rate, yaw_torque, yaw_tracking_error)
from auv_core.guidance import follow_path
from auv_core.parameters import (BACKSTEPPING_GAINS, DISTURBANCES, MODEL, PATH, STRAIGHT_LINE,
                                 defaults)
from auv_core.plant import body_accelerations, damping_coefficients, kinetics_constants, plant_derivatives
from fmpy_loop import MEASURED, Instance, closed_loop


# ------------------------------------------------------------------ hand-derived values
def test_tracking_errors_are_measured_from_the_targets_of_eq_28():
    # z_theta = 0.05 - (0.1 * -2 + 0.01) = 0.24;  z_psi = 0.1 - (-0.05 * 4 - 0.02) = 0.32
    assert pitch_tracking_error(0.1, -2.0, 0.05, 0.01) == pytest.approx(0.24)
    assert yaw_tracking_error(0.05, 4.0, 0.1, 0.02) == pytest.approx(0.32)


def test_virtual_rates_feed_the_target_derivative_forward():
    # q_d = 0 + 0.1 * 0.3 - 0.5 * 0.24 = -0.09
    assert pitch_rate_command(0.1, 0.5, 0.3, 0.24, 0.0) == pytest.approx(-0.09)
    # r_d = cos(pi/3) (0.01 - 0.05 * -0.2 - 0.5 * 0.32) = 0.5 * -0.14 = -0.07
    assert yaw_rate_command(0.05, 0.5, -0.2, 0.32, 0.01, math.pi / 3) == pytest.approx(-0.07)


def test_pitch_rate_command_rate_by_hand():
    # e_v'' = -2 cos(0) 0.2 = -0.4;  z_theta' = 0.2 - 0.1 * 0.1 = 0.19
    # q_d' = 0.1 * -0.4 - 0.5 * 0.19 = -0.135
    assert pitch_rate_command_rate(0.1, 0.5, 2.0, 0.3, 0.3, 0.2, 0.0, 0.1) == pytest.approx(-0.135)


def test_yaw_rate_command_rate_by_hand():
    # theta = pi/6, q = 0.2, r = 0.3, r_p = 0.01, psi_e + beta_h = 0, U_2 = 1:
    # psi_e' = 0.3 / cos(pi/6) - 0.01 = 0.3364102,  e_h'' = 0.3364102,
    # z_psi' = 0.3364102 + 0.05 * -0.2 = 0.3264102,  r_p - k2 e_h' - k4 z_psi = -0.14,
    # r_d' = -0.5 * 0.2 * -0.14 + cos(pi/6) (-0.05 * 0.3364102 - 0.5 * 0.3264102) = -0.1419068
    rate = yaw_rate_command_rate(0.05, 0.5, 1.0, 0.1, -0.1, -0.2, 0.32, 0.3, 0.01, math.pi / 6, 0.2)
    assert rate == pytest.approx(-0.1419068, abs=1e-7)


def test_acceleration_commands_cancel_the_cross_terms():
    # nu_q = 0.2 - 0.1 - 3 * 0.05 = -0.05;  nu_r = 0.2 - 0.1 / cos(pi/3) - 3 * 0.05 = -0.15
    assert pitch_acceleration_command(0.2, 0.1, 0.05, 3.0) == pytest.approx(-0.05)
    assert yaw_acceleration_command(0.2, 0.1, 0.05, 3.0, math.pi / 3) == pytest.approx(-0.15)


def test_torques_invert_the_nominal_rate_equations():
    c = defaults(MODEL)
    # theta = w = 0, q = 0.1: d55 = 50 + 100 * 0.1 = 60, F_q / m55 = -6 / 80 = -0.075,
    # tau_q = 80 (0.5 + 0.075) - 2 = 44
    assert pitch_torque(c, -0.075, 0.5, 2.0) == pytest.approx(44.0)
    # v = 0, r = -0.2: d66 = 50 + 20 = 70, F_r / m66 = 14 / 80 = 0.175,
    # tau_r = 80 (0.1 - 0.175) + 1 = -5
    assert yaw_torque(c, 0.175, 0.1, -1.0) == pytest.approx(-5.0)
    # the torque-free accelerations above are those of [2]
    free = body_accelerations(kinetics_constants(c), 1.0, 0.0, 0.0, 0.1, -0.2, 0.0,
                              damping_coefficients(kinetics_constants(c), 0.0, 0.0, 0.1, -0.2), 0.0, 0.0)
    assert free[2:] == pytest.approx((-0.075, 0.175))


def test_disturbance_estimate_integrates_the_rate_error_with_inertia_times_frequency_squared():
    assert disturbance_estimate_rate(80.0, 3.0, 0.01) == pytest.approx(7.2)


# ------------------------------------------------------------------ nominal error dynamics
def line_scenario(bias=0.0):
    """Gains, nominal model and a level straight line; the plant disturbed by a constant
    ``bias`` (N m) only."""
    c = defaults(MODEL, PATH, BACKSTEPPING_GAINS, DISTURBANCES)
    c.path_type, c.path_slope, c.line_azimuth, c.line_z = STRAIGHT_LINE, 0.0, 0.3, 10.0
    c.disturbance_enabled = bias != 0.0
    c.noise_enabled = c.sinusoid_enabled = c.damping_error_enabled = False
    c.bias = bias
    return c


def steady_velocity(linear, quadratic, drive):
    """The velocity v with (-linear - quadratic |v|) v = drive: where [2] holds v still."""
    a, b = -linear, -quadratic
    return math.copysign((-a + math.sqrt(a * a + 4.0 * b * abs(drive))) / (2.0 * b), drive)


def sample_state(c, along, cross, depth_offset, psi_e, q, r, theta=None):
    """A state where the rates the design neglects vanish on a level line: sway and heave at
    rest (v' = w' = 0, so alpha' = 0) and cos(theta - alpha) stationary (so are U_1, U_2,
    beta_h): either theta = alpha (the default) or q = 0."""
    assert theta is None or q == 0.0, "theta - alpha changes at the rate q"
    u = c.surge_speed
    w = steady_velocity(c.Z_w, c.Z_ww, c.m11 * u * q)
    v = steady_velocity(c.Y_v, c.Y_vv, -c.m11 * u * r)
    a = c.line_azimuth
    state = (along * math.cos(a) - cross * math.sin(a), along * math.sin(a) + cross * math.cos(a),
             c.line_z + depth_offset, math.atan2(w, u) if theta is None else theta, a + psi_e,
             v, w, q, r)
    sway, heave, _, _ = body_accelerations(kinetics_constants(c), u, v, w, q, r, 0.0,
                                           damping_coefficients(kinetics_constants(c), v, w, q, r), 0.0, 0.0)
    assert heave == pytest.approx(0.0, abs=1e-12)
    assert sway == pytest.approx(0.0, abs=1e-12)
    return state


SAMPLES = [  # along (m), cross-track (m), depth offset (m), psi_e (rad), q, r (rad/s), theta (rad)
    (5.0, -3.0, -4.0, 0.2, 0.05, -0.04),
    (-2.0, 6.0, 2.5, -0.3, -0.08, 0.06),
    (0.0, 1.5, -0.7, 0.05, 0.02, 0.1),
    (12.0, -8.0, 6.0, 0.4, -0.1, -0.02),
    (3.0, 2.0, -5.0, -0.1, 0.0, 0.05, -0.3),   # q = 0: pitched, so e_v' is not zero
    (-7.0, -4.0, 3.0, 0.25, 0.0, -0.07, 0.35),
]


def law_at(c, state, d_q_estimate=0.0, d_r_estimate=0.0):
    """(error coordinates, law output) of the controller at ``state``."""
    x, y, z, theta, psi, v, w, q, r = state
    point, errors, _ = follow_path(c, x, y, z, theta, psi, c.surge_speed, v, w, q, r)
    law = backstepping_torques(c, kinetics_constants(c), theta, c.surge_speed, v, w, q, r, errors, point,
                               d_q_estimate, d_r_estimate)
    k1, k2 = c.depth_error_gain, c.cross_track_gain
    coordinates = {
        "e_v": errors.e_v,
        "z_theta": pitch_tracking_error(k1, errors.e_v, errors.theta_e, errors.alpha),
        "z_q": law.pitch_rate_error,
        "e_h": errors.e_h,
        "z_psi": yaw_tracking_error(k2, errors.e_h, errors.psi_e, errors.beta_h),
        "z_r": law.yaw_rate_error,
    }
    return coordinates, errors, law


def closed_loop_rates(c, state, d_q_estimate=0.0, d_r_estimate=0.0, dt=1e-6):
    """Time derivatives of the error coordinates along the plant [1], [2] under the law, by
    central differences; and the law at ``state``."""
    coordinates, errors, law = law_at(c, state, d_q_estimate, d_r_estimate)
    f = plant_derivatives(c, kinetics_constants(c), law.tau_q, law.tau_r, 0.0, 0.0, 0.0, state)
    ahead = law_at(c, tuple(s + dt * k for s, k in zip(state, f)), d_q_estimate, d_r_estimate)[0]
    behind = law_at(c, tuple(s - dt * k for s, k in zip(state, f)), d_q_estimate, d_r_estimate)[0]
    rates = {name: (ahead[name] - behind[name]) / (2.0 * dt) for name in coordinates}
    return coordinates, rates, errors, law


@pytest.mark.parametrize("sample", SAMPLES)
def test_nominal_closed_loop_follows_the_designed_error_dynamics(sample):
    c = line_scenario()
    state = sample_state(c, *sample)
    e, rate, errors, _ = closed_loop_rates(c, state)
    cos_theta = math.cos(state[3])
    designed = {
        "e_v": -errors.U_1 * math.sin(c.depth_error_gain * e["e_v"] + e["z_theta"]),
        "z_theta": -c.pitch_tracking_gain * e["z_theta"] + e["z_q"],
        "z_q": -e["z_theta"] - c.pitch_rate_gain * e["z_q"],
        "e_h": -errors.U_2 * math.sin(c.cross_track_gain * e["e_h"] - e["z_psi"]),
        "z_psi": -c.yaw_tracking_gain * e["z_psi"] + e["z_r"] / cos_theta,
        "z_r": -e["z_psi"] / cos_theta - c.yaw_rate_gain * e["z_r"],
    }
    for name in designed:
        assert rate[name] == pytest.approx(designed[name], abs=1e-7), name


def lyapunov_weights(c, U_bound=2.0):
    """rho_v, rho_h of the module docstring (step 2) for a bound U_bound (m/s) on U_1, U_2."""
    return (4.0 * c.depth_error_gain * c.pitch_tracking_gain / (math.pi * U_bound),
            4.0 * c.cross_track_gain * c.yaw_tracking_gain / (math.pi * U_bound))


@pytest.mark.parametrize("sample", SAMPLES)
def test_lyapunov_function_decreases_under_a_constant_unknown_disturbance(sample):
    bias, d_q_estimate, d_r_estimate = 1.5, 0.5, -0.7
    c = line_scenario(bias)
    state = sample_state(c, *sample)
    e, rate, errors, law = closed_loop_rates(c, state, d_q_estimate, d_r_estimate)
    rho_v, rho_h = lyapunov_weights(c)
    estimate_error_q, estimate_error_r = bias - d_q_estimate, bias - d_r_estimate
    # V_4 of both chains; the estimate errors change at minus the update law's rates.
    V_rate = (rho_v * e["e_v"] * rate["e_v"] + e["z_theta"] * rate["z_theta"]
              + e["z_q"] * rate["z_q"]
              - estimate_error_q * law.d_q_estimate_rate / (c.m55 * c.pitch_integral_frequency) ** 2
              + rho_h * e["e_h"] * rate["e_h"] + e["z_psi"] * rate["z_psi"]
              + e["z_r"] * rate["z_r"]
              - estimate_error_r * law.d_r_estimate_rate / (c.m66 * c.yaw_integral_frequency) ** 2)
    k1, k2 = c.depth_error_gain, c.cross_track_gain
    expected = (rho_v * errors.U_1 * e["e_v"] * -math.sin(k1 * e["e_v"] + e["z_theta"])
                - c.pitch_tracking_gain * e["z_theta"] ** 2 - c.pitch_rate_gain * e["z_q"] ** 2
                + rho_h * errors.U_2 * e["e_h"] * -math.sin(k2 * e["e_h"] - e["z_psi"])
                - c.yaw_tracking_gain * e["z_psi"] ** 2 - c.yaw_rate_gain * e["z_r"] ** 2)
    assert V_rate == pytest.approx(expected, abs=1e-7)
    assert V_rate < 0.0


# ------------------------------------------------------------------ the FMU
def declared_dependencies(fmu_path):
    return {output.variable.name: {v.name for v in output.dependencies}
            for output in read_model_description(str(fmu_path)).outputs}


def backstepping_pair(project_fmus):
    plant = Instance(project_fmus["AuvPlant"], "plant")
    control = Instance(project_fmus["BacksteppingController"], "controller")
    plant.initialize()
    control.initialize()
    return plant, control


def test_outputs_feed_through_exactly_the_declared_inputs(project_fmus):
    plant, control = backstepping_pair(project_fmus)
    closed_loop(plant, control, 1.0)  # past t0, where the arc length s is pinned to zero
    declared = declared_dependencies(project_fmus["BacksteppingController"])
    assert declared["tau_r"] == set(MEASURED) - {"z"}
    assert declared["d_q_estimate"] == declared["d_r_estimate"] == set()
    inputs = [value + 0.01 for value in plant.get(*MEASURED)]  # off symmetric points
    for name, value in zip(MEASURED, inputs):
        control.set(name, value)
    baseline = control.get(*declared)
    for name, value in zip(MEASURED, inputs):
        control.set(name, value + 1e-3)
        changed = {out for out, now, before in zip(declared, control.get(*declared), baseline)
                   if now != before}
        control.set(name, value)
        assert changed == {out for out, used in declared.items() if name in used}, name


@pytest.fixture(scope="module")
def helix_run(project_fmus):
    """Plant + BacksteppingController, default scenario with every disturbance on, to 400 s;
    the FMU states saved at 300 s are restored and 300-340 s is run a second time."""
    plant, control = backstepping_pair(project_fmus)
    recorded = ("e_v", "e_h", "tau_q", "tau_r", "d_q_estimate", "x", "q")
    first = closed_loop(plant, control, 300.0, record=("e_v", "e_h"))
    saved = [instance.slave.getFMUstate() for instance in (plant, control)]
    late = closed_loop(plant, control, 400.0, start_time=300.0, record=recorded)
    for instance, state in zip((plant, control), saved):
        instance.slave.setFMUstate(state)
    repeated = closed_loop(plant, control, 340.0, start_time=300.0, record=recorded)
    run = {name: np.array(first[name] + late[name][1:]) for name in ("time", "e_v", "e_h")}
    return run, late, repeated


def test_backstepping_follows_the_helix_with_every_disturbance_on(helix_run):
    run, _, _ = helix_run
    time = run["time"]
    for error in ("e_v", "e_h"):
        magnitude = np.abs(run[error])
        assert np.max(magnitude[time > 300.0]) < 0.05, error
        # converged well before 300 s (the SP controller: 0.1 m by about 110 s)
        assert np.max(magnitude[time > 150.0]) < 0.1, error


def test_restored_state_reproduces_the_backstepping_run_bit_for_bit(helix_run):
    _, late, repeated = helix_run
    points = len(repeated["time"])
    assert {name: values[:points] for name, values in late.items()} == repeated
