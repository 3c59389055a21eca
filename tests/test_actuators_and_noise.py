"""The plant's actuator limits and noise options (docs/model.md#actuator-limits, #noise) against
independent truths.

Core laws (fmu_src/auv_core/actuators.py, plant.gaussian_noise_pair, noise_values) against
hand-worked numbers, scipy's distributions and an exact quadrature; the Python plant FMU's
limits against hand values, a scipy reference integration and other communication grids;
its FMU state with the rate limiter's torque in it. The C twins are pinned to these by
tests/test_native_fmus.py's cross-check (saturated set, Gaussian noise held one step).
"""

import math

import numpy as np
import pytest
from scipy import integrate, stats

from auv_core import actuators, integrator, parameters, plant
from auv_core.parameters import NOISE_GAUSSIAN, NOISE_UNIFORM
from fmpy_loop import MEASURED, Instance, closed_loop

#: Both limits on, the yaw channel twice as fast as the pitch channel so their kinks differ.
LIMITS = dict(torque_limit_enabled=True, max_pitch_torque=13.0, max_yaw_torque=13.0,
              rate_limit_enabled=True, max_pitch_torque_rate=26.0, max_yaw_torque_rate=52.0)
#: The vehicle with every disturbance off: the torques alone move it.
CALM = dict(disturbance_enabled=False)


def actuator_limits(**overrides):
    values = parameters.defaults(parameters.ACTUATORS)
    vars(values).update(overrides)
    return values


# ------------------------------------------------------------------ saturation and rate limit
@pytest.mark.parametrize("command, limit, expected", [
    (5.0, 13.0, 5.0), (13.0, 13.0, 13.0), (20.0, 13.0, 13.0), (-196.8, 13.0, -13.0),
    (-13.0, 13.0, -13.0), (0.0, 0.5, 0.0), (-0.25, 0.5, -0.25),
])
def test_saturation_clips_the_command_to_the_actuator_capability(command, limit, expected):
    assert actuators.saturated_torque(command, limit) == expected


@pytest.mark.parametrize("start, target, rate, elapsed, expected", [
    (0.0, -13.0, 26.0, 0.25, -6.5),     # ramping down at 26 N m/s for 0.25 s
    (0.0, -13.0, 26.0, 0.5, -13.0),     # reached exactly at 13 / 26 = 0.5 s
    (0.0, -13.0, 26.0, 2.0, -13.0),     # and held
    (10.0, 12.0, 4.0, 0.25, 11.0),      # upwards: 10 + 4 * 0.25
    (10.0, 12.0, 4.0, 0.75, 12.0),      # reached at 0.5 s
    (-3.0, -3.0, 1.0, 1.0, -3.0),       # at the target already: no ramp
    (7.0, 1.0, 2.0, 0.0, 7.0),          # no time, no change
])
def test_rate_limited_torque_ramps_at_the_rate_and_then_holds_the_target(start, target, rate, elapsed, expected):
    assert actuators.rate_limited_torque(start, target, rate, elapsed) == pytest.approx(expected, abs=1e-15)


def test_rate_limit_kink_is_when_the_ramp_reaches_its_target():
    assert actuators.rate_limit_kink(0.0, -13.0, 26.0) == 0.5
    assert actuators.rate_limit_kink(10.0, 12.0, 4.0) == 0.5
    assert actuators.rate_limit_kink(-196.8, -196.8, 1.0) == 0.0
    # the ramp is still short of the target just before the kink and on it just after
    kink = actuators.rate_limit_kink(2.0, -5.0, 3.0)  # 7/3 s
    assert actuators.rate_limited_torque(2.0, -5.0, 3.0, 0.999 * kink) > -5.0
    assert actuators.rate_limited_torque(2.0, -5.0, 3.0, 1.001 * kink) == -5.0


@pytest.mark.parametrize("switches, expected_at_a_quarter_second", [
    # commands (-196.8, 77.0), applied torques (1.0, -2.0) at the step's start
    (dict(), (-196.8, 77.0)),                                               # no limits
    (dict(torque_limit_enabled=True), (-13.0, 13.0)),                       # saturated at once
    (dict(rate_limit_enabled=True), (1.0 - 26.0 * 0.25, -2.0 + 52.0 * 0.25)),   # ramps to the raw commands
    (dict(torque_limit_enabled=True, rate_limit_enabled=True), (1.0 - 6.5, 11.0)),  # -5.5; yaw reaches 13 at 0.29 s
])
def test_applied_torques_follow_the_switched_on_limits(switches, expected_at_a_quarter_second):
    a = actuator_limits(**{**LIMITS, "torque_limit_enabled": False, "rate_limit_enabled": False, **switches})
    got = actuators.applied_torques(a, 1.0, -2.0, -196.8, 77.0, 0.25)
    assert got == pytest.approx(expected_at_a_quarter_second, abs=1e-12)


def test_both_limits_ramp_to_the_saturated_command_and_hold_it():
    a = actuator_limits(**LIMITS)
    # pitch: 1 -> -13 at 26 N m/s reaches at 14/26 s; yaw: -2 -> 13 at 52 N m/s at 15/52 s
    assert actuators.applied_torques(a, 1.0, -2.0, -196.8, 77.0, 14 / 26) == pytest.approx((-13.0, 13.0), abs=1e-12)
    assert actuators.applied_torques(a, 1.0, -2.0, -196.8, 77.0, 5.0) == (-13.0, 13.0)
    assert actuators.torque_kinks(a, 1.0, -2.0, -196.8, 77.0, 1.0) == pytest.approx((15 / 52, 14 / 26), abs=1e-15)


@pytest.mark.parametrize("starts, commands, step, expected", [
    ((0.0, 0.0), (-196.8, 77.0), 1.0, (0.25, 0.5)),   # -13 at 26 N m/s: 0.5 s; 13 at 52 N m/s: 0.25 s
    ((0.0, 0.0), (-196.8, 77.0), 0.4, (0.25,)),       # the pitch ramp goes on past the step
    ((0.0, 0.0), (-196.8, 77.0), 0.1, ()),            # both do
    ((0.0, 0.0), (-196.8, 77.0), 0.5, (0.25,)),       # the pitch ramp ends at the step's end: no cut
    ((0.0, -13.0), (-13.0, 13.0), 1.0, (0.5,)),       # both end at 0.5 s (yaw: 26 N m at 52 N m/s): one cut
    ((-13.0, 13.0), (-50.0, 50.0), 1.0, ()),          # holding the saturated commands already
])
def test_torque_kinks_are_the_ramp_ends_inside_the_step(starts, commands, step, expected):
    a = actuator_limits(**LIMITS)
    assert actuators.torque_kinks(a, *starts, *commands, step) == pytest.approx(expected, abs=1e-15)
    assert actuators.torque_kinks(actuator_limits(**{**LIMITS, "rate_limit_enabled": False}),
                                  *starts, *commands, step) == ()


def test_integrator_cut_at_the_kink_integrates_a_ramp_then_hold_exactly():
    # y' = tau(t), tau ramping from 0 to 1 at 1 N m/s and held: y(2) = 1/2 + 1 = 3/2.
    a = actuator_limits(rate_limit_enabled=True, max_pitch_torque_rate=1.0, max_yaw_torque_rate=1.0)

    def derivatives_in_piece(_start, _length):
        return lambda t, _state: (actuators.applied_torques(a, 0.0, 0.0, 1.0, 1.0, t)[0],)

    kinks = actuators.torque_kinks(a, 0.0, 0.0, 1.0, 1.0, 2.0)
    assert kinks == (1.0,)
    cut = integrator.integrate_state((0.0,), derivatives_in_piece, 0.0, 2.0, 10.0, None, kinks)
    assert cut[0] == pytest.approx(1.5, abs=1e-15)
    # One RK4 step across the kink is Simpson's rule on it: (2/6)(0 + 4 * 1 + 1) = 5/3.
    uncut = integrator.integrate_state((0.0,), derivatives_in_piece, 0.0, 2.0, 10.0, None)
    assert uncut[0] == pytest.approx(5 / 3, abs=1e-15)


# ------------------------------------------------------------------ Gaussian noise
@pytest.fixture(scope="module")
def gaussian_samples():
    pairs = [plant.gaussian_noise_pair(1, slot) for slot in range(100_000)]
    return np.array([q for q, _ in pairs]), np.array([r for _, r in pairs])


def test_gaussian_noise_is_normal_with_the_uniform_noises_variance(gaussian_samples):
    normal = stats.norm(scale=math.sqrt(1 / 3))
    for channel in gaussian_samples:
        assert stats.kstest(channel, normal.cdf).pvalue > 0.001
        assert abs(np.mean(channel)) < 0.01                 # sd of the mean 0.0018
        assert np.var(channel) == pytest.approx(1 / 3, abs=0.008)  # sd 2/3/sqrt(1e5) = 0.0015
        # unbounded, unlike the uniform noise: |n| > 1 in 2 (1 - Phi(sqrt 3)) = 8.33 % of the slots
        assert np.mean(np.abs(channel) > 1.0) == pytest.approx(2 * normal.sf(1.0), abs=0.003)


def test_gaussian_noise_channels_and_neighbouring_slots_are_uncorrelated(gaussian_samples):
    n_q, n_r = gaussian_samples
    assert abs(np.corrcoef(n_q, n_r)[0, 1]) < 0.015           # sd 1/sqrt(1e5) = 0.0032
    assert abs(np.corrcoef(n_q[:-1], n_q[1:])[0, 1]) < 0.015
    # the pair is jointly normal: its squared radius over the variance is chi-square(2)
    radius_squared = (n_q ** 2 + n_r ** 2) * 3.0
    assert stats.kstest(radius_squared, stats.chi2(2).cdf).pvalue > 0.001


def test_noise_values_give_each_distribution_and_depend_only_on_seed_and_slot():
    for slot in (-3, 0, 17, 5999):
        assert plant.noise_values(NOISE_UNIFORM, 7, slot) == (plant.uniform_noise(7, 0, slot),
                                                              plant.uniform_noise(7, 1, slot))
        assert plant.noise_values(NOISE_GAUSSIAN, 7, slot) == plant.gaussian_noise_pair(7, slot)
        assert plant.noise_values(NOISE_GAUSSIAN, 7, slot) == plant.noise_values(NOISE_GAUSSIAN, 7, slot)
    assert plant.noise_values(NOISE_GAUSSIAN, 1, 5) != plant.noise_values(NOISE_GAUSSIAN, 2, 5)


def test_an_unknown_noise_distribution_is_refused_with_the_known_ones():
    with pytest.raises(ValueError, match=r"noise_distribution = 3: expected 1 \(uniform\) or 2 \(Gaussian\)"):
        plant.noise_values(3, 1, 0)


# ------------------------------------------------------------------ the plant FMU
def plant_instance(project_fmus, name="plant", **values):
    instance = Instance(project_fmus["AuvPlant"], name, values)
    instance.initialize()
    return instance


def test_plant_applies_the_saturated_command_at_once_without_the_rate_limit(project_fmus):
    plant_fmu = plant_instance(project_fmus, torque_limit_enabled=True)
    plant_fmu.set("tau_q", -196.8)
    plant_fmu.set("tau_r", 7.5)
    assert plant_fmu.get("tau_q_applied", "tau_r_applied") == [-13.0, 7.5]


def test_plant_applies_the_unlimited_command_by_default(project_fmus):
    plant_fmu = plant_instance(project_fmus)
    plant_fmu.set("tau_q", -196.8)
    plant_fmu.set("tau_r", 77.0)
    assert plant_fmu.get("tau_q_applied", "tau_r_applied") == [-196.8, 77.0]


def rate_limited_run(project_fmus, steps, name):
    """The calm plant, both limits on, commands (-196.8, 77) held from t = 0, stepped by
    ``steps``: {time: (applied torques, state)} at each communication point."""
    plant_fmu = plant_instance(project_fmus, name, **LIMITS, **CALM)
    plant_fmu.set("tau_q", -196.8)
    plant_fmu.set("tau_r", 77.0)
    time, points = 0.0, {}
    for step in steps:
        plant_fmu.slave.doStep(time, step)
        time += step
        points[round(time, 9)] = (plant_fmu.get("tau_q_applied", "tau_r_applied"), plant_fmu.get(*MEASURED))
    return points


def test_rate_limited_plant_ramps_to_the_saturated_command(project_fmus):
    points = rate_limited_run(project_fmus, [0.01] * 100, "ramps")
    # pitch: 0 -> -13 at 26 N m/s (reached at 0.5 s); yaw: 0 -> 13 at 52 N m/s (at 0.25 s)
    assert points[0.1][0] == pytest.approx([-2.6, 5.2], abs=1e-12)
    assert points[0.25][0] == pytest.approx([-6.5, 13.0], abs=1e-12)
    assert points[1.0][0] == [-13.0, 13.0]


def test_rate_limited_plant_does_not_depend_on_the_communication_step(project_fmus):
    fine = rate_limited_run(project_fmus, [0.01] * 300, "fine")
    for steps in ([0.37] * 8 + [0.04], [3.0], [0.013, 0.2, 0.0371, 1.0, 1.7499]):
        coarse = rate_limited_run(project_fmus, steps, f"steps {steps[0]}")
        applied, state = coarse[3.0]
        assert applied == fine[3.0][0]
        assert state == pytest.approx(fine[3.0][1], rel=1e-9, abs=1e-12)


def test_rate_limited_plant_agrees_with_an_adaptive_reference_integration(project_fmus):
    # The torques written as functions of time, independently of auv_core.actuators.
    def tau_q(t):
        return max(-26.0 * t, -13.0)

    def tau_r(t):
        return min(52.0 * t, 13.0)

    p = parameters.defaults(parameters.MODEL, parameters.DISTURBANCES)
    p.disturbance_enabled = False
    start = [getattr(parameters.defaults(parameters.INITIAL_STATE), name + "0") for name in plant.STATE_NAMES]
    kinetics = plant.kinetics_constants(p)
    reference = integrate.solve_ivp(
        lambda t, state: plant.plant_derivatives(p, kinetics, tau_q(t), tau_r(t), 0.0, 0.0, t, state),
        (0.0, 3.0), start, method="DOP853", rtol=1e-12, atol=1e-12, max_step=0.01)
    state = dict(zip(plant.STATE_NAMES, reference.y[:, -1]))
    _, got = rate_limited_run(project_fmus, [0.01] * 300, "reference")[3.0]
    assert dict(zip(MEASURED, got)) == pytest.approx({**state, "u": p.surge_speed}, rel=1e-8, abs=1e-10)


def test_windup_shows_as_a_command_far_beyond_the_applied_torque(project_fmus):
    plant_fmu = plant_instance(project_fmus, "wound plant", torque_limit_enabled=True)
    control = Instance(project_fmus["SpController"], "wound controller")
    control.initialize()
    run = closed_loop(plant_fmu, control, 20.0, record=("tau_q", "tau_q_applied", "tau_q2"))
    applied = np.array(run["tau_q_applied"][1:])  # read before the point's command was set
    commanded = np.array(run["tau_q"][:-1])
    assert np.max(np.abs(applied)) == 13.0
    assert np.all(applied == np.clip(commanded, -13.0, 13.0))
    # the integral part keeps growing while the actuator is saturated
    assert np.max(np.abs(commanded)) > 10 * 13.0
    assert abs(run["tau_q2"][-1]) > abs(run["tau_q2"][100])


def test_saved_state_holds_the_rate_limiters_torque(project_fmus):
    plant_fmu = plant_instance(project_fmus, "saved", **LIMITS)
    outputs = ("tau_q_applied", "tau_r_applied", "q", "r")

    def drive(start_time, stop_time):
        got, time = [], start_time
        while time < stop_time - 1e-9:
            plant_fmu.set("tau_q", 40.0 * math.sin(3.0 * time))
            plant_fmu.set("tau_r", -30.0 * math.cos(2.0 * time))
            plant_fmu.slave.doStep(time, 0.01)
            time += 0.01
            got.append(plant_fmu.get(*outputs))
        return got

    drive(0.0, 1.0)  # the pitch torque is mid-ramp at 1 s
    saved = plant_fmu.slave.getFMUstate()
    serialized = plant_fmu.slave.serializeFMUstate(saved)
    first = drive(1.0, 2.0)
    plant_fmu.slave.setFMUstate(saved)
    assert drive(1.0, 2.0) == first
    plant_fmu.slave.setFMUstate(plant_fmu.slave.deSerializeFMUstate(serialized))
    assert drive(1.0, 2.0) == first
    assert len({row[0] for row in first}) > 50  # the applied torque did move over the second


@pytest.mark.parametrize("distribution", [NOISE_UNIFORM, NOISE_GAUSSIAN])
def test_noise_held_for_one_communication_step_changes_at_every_step(project_fmus, distribution):
    # Only the noise term on, amplitude 2, slots of 0.01 s: d_q at t_k = 2 n_q(slot k).
    plant_fmu = plant_instance(project_fmus, f"noise {distribution}", noise_slot=0.01, noise_amplitude=2.0,
                               noise_distribution=distribution, noise_seed=5, sinusoid_enabled=False,
                               bias_enabled=False, damping_error_enabled=False)
    disturbances = []
    for k in range(1000):
        disturbances.append(plant_fmu.get("d_q", "d_r"))
        plant_fmu.slave.doStep(k * 0.01, 0.01)
    assert disturbances == [list(2.0 * np.array(plant.noise_values(distribution, 5, k))) for k in range(1000)]
    d_q = np.array(disturbances)[:, 0]
    assert np.all(d_q[1:] != d_q[:-1])
    assert np.var(d_q) == pytest.approx(4 / 3, rel=0.15)  # A^2 / 3 for both distributions
