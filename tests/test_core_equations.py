"""Each equation of the model core (fmu_src/auv_core) against an independent truth.

The equations: docs/model.md (the paper's equation numbers in brackets). No test
re-implements a core formula in the same form: the expected values are hand-derived numbers
(worked out in the comments, exact fractions where possible), identities docs/model.md states
([5], the k8/k10 cross-term cancellation of [42]-[44], the closed-loop ESO [16]-[17]),
finite differences of the errors along the plant's kinematics, or properties (ranges,
reproducibility, statistics, exactness and order of RK4).
"""

import math
import random
from fractions import Fraction

import pytest

from auv_core import actuators, anti_windup, guidance, integrator, parameters, plant, sp_controller
from auv_core.parameters import HELIX, STRAIGHT_LINE

PI = math.pi
FD_STEP = 1e-4  # s, central finite differences (error ~ FD_STEP^2 * third derivative)

# k8 = m11 m55 u / m33 = 215 * 80 / 265 = 17200/265 = 3440/53 N s with the defaults.
K8_DEFAULT = Fraction(3440, 53)


# ---------------------------------------------------------------------------- helpers

def namespace(*tables, **overrides):
    values = parameters.defaults(*tables)
    vars(values).update(overrides)
    return values


def vehicle(**overrides):
    """The plant's parameters: the model and the disturbance terms."""
    return namespace(parameters.MODEL, parameters.DISTURBANCES, **overrides)


def controller(**overrides):
    return namespace(parameters.MODEL, parameters.SP_GAINS, **overrides)


def path_config(**overrides):
    return namespace(parameters.PATH, **overrides)


def damping_coefficients(p, v, w, q, r):
    """d22, d33, d55, d66 of eq. [2] for the parameters ``p``."""
    return plant.damping_coefficients(plant.kinetics_constants(p), v, w, q, r)


def accelerations(p, theta, u, v, w, q, r, torque_q=0.0, torque_r=0.0):
    """v', w', q', r' of eq. [2] with the damping at this state."""
    return plant.body_accelerations(plant.kinetics_constants(p), u, v, w, q, r, math.sin(theta),
                                    damping_coefficients(p, v, w, q, r), torque_q, torque_r)


def plant_rates(p, time, state, tau_q, tau_r, noise_q, noise_r):
    """plant.plant_derivatives for the parameters ``p``."""
    return plant.plant_derivatives(p, plant.kinetics_constants(p), tau_q, tau_r, noise_q, noise_r, time, state)


def disturbance_terms(d, time, q, r, d55, d66, noise_q, noise_r):
    """d_q, d_r of the paper's section 5, the time-only terms and the damping error together."""
    return plant.disturbance_torques(d, plant.external_disturbances(d, time, noise_q, noise_r), q, r, d55, d66)


def central_difference(function, step=FD_STEP):
    """(f(+h) - f(-h)) / 2h for a function of the time offset."""
    return (function(step) - function(-step)) / (2.0 * step)


def drifted_pose(pose, body, dt):
    """(x, y, z, theta, psi) after ``dt`` along the kinematics [1] with body velocities held."""
    u, v, w, q, r = body
    return integrator.rk4_step(lambda t, s: plant.kinematics(u, v, w, q, r, s[3], s[4]),
                               0.0, pose, dt)


def guidance_at(path, pose, body, phi_previous, phi_0):
    x, y, z, theta, psi = pose
    u, v, w, q, r = body
    return guidance.follow_path(path, x, y, z, theta, psi, u, v, w, q, r, phi_previous, phi_0)


def random_vehicle(rng, path):
    """A pose 5..50 m from the helix axis / line point and body velocities in the law's range."""
    rho, angle = rng.uniform(5.0, 50.0), rng.uniform(-PI, PI)
    pose = (path.path_center_x + rho * math.cos(angle), path.path_center_y + rho * math.sin(angle),
            rng.uniform(-5.0, 30.0), rng.uniform(-0.8, 0.8), rng.uniform(-PI, PI))
    body = (rng.uniform(0.5, 2.0), rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3),
            rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2))
    return pose, body


PATHS = {
    "clockwise helix": path_config(),
    "counter-clockwise helix, off-origin axis": path_config(path_direction=1, path_center_x=3.0,
                                                            path_center_y=-4.0, path_slope=-0.08),
    "straight line": path_config(path_type=STRAIGHT_LINE, line_x=2.0, line_y=-1.0,
                                 line_azimuth=2.0, path_slope=-0.1),
}


def error_along_kinematics(path, pose, body, error_of):
    """(path point, errors, error(dt)): error_of(point, errors) at the pose drifted by dt."""
    point, errors, phi = guidance_at(path, pose, body, None, None)
    phi_0 = phi - 0.7  # arc length s already 0.7 R along the helix

    def error(dt):
        return error_of(*guidance_at(path, drifted_pose(pose, body, dt), body, phi, phi_0)[:2])

    return point, errors, error


# ------------------------------------------------------------------- parameters table

def test_default_parameters_are_the_papers_section_5_values():
    p = parameters.defaults(*parameters.ALL_TABLES)
    spec_table = dict(m=185, zg=0.02, m11=215, m22=265, m33=265, m55=80, m66=80, Y_v=-300,
                      Y_vv=-200, Z_w=-300, Z_ww=-200, M_q=-50, M_qq=-100, N_r=-50, N_rr=-100,
                      g=9.81, surge_speed=1, lambda_q=0.003, lambda_r=0.003, k1=0.075, k2=0.04,
                      k3=0.4, k4=0.4, k5=0, k6=0, k7=500, k9=600, x0=0, y0=20, z0=0,
                      path_radius=30, path_direction=-1, path_start_depth=10, path_slope=0.05,
                      noise_amplitude=1, noise_slot=0.1, sinusoid_amplitude=3,
                      sinusoid_frequency=0.01, bias=1, damping_error_fraction=0.2)
    assert {name: getattr(p, name) for name in spec_table} == spec_table
    assert p.path_type == HELIX and p.disturbance_enabled


# ------------------------------------------------------------------- plant: damping

@pytest.mark.parametrize("velocities, expected", [
    # defaults: Y_v = Z_w = -300, Y_vv = Z_ww = -200, M_q = N_r = -50, M_qq = N_rr = -100
    ((0.0, 0.0, 0.0, 0.0), (300.0, 300.0, 50.0, 50.0)),    # at rest: only the linear parts
    ((-0.5, 0.5, 0.2, -0.2), (400.0, 400.0, 70.0, 70.0)),  # 300 + 200 * 0.5, 50 + 100 * 0.2
    ((0.5, -0.25, -0.1, 0.4), (400.0, 350.0, 60.0, 90.0)),  # the sign of a velocity irrelevant
])
def test_damping_coefficients_are_linear_plus_quadratic_times_speed(velocities, expected):
    assert damping_coefficients(vehicle(), *velocities) == pytest.approx(expected, rel=1e-15)


# ------------------------------------------------------------------- plant: kinematics [1]

def test_kinematics_at_level_north_heading_are_the_body_velocities():
    # theta = psi = 0: the body axes are the inertial axes.
    assert plant.kinematics(1.3, 0.2, -0.1, 0.05, -0.07, 0.0, 0.0) == pytest.approx(
        (1.3, 0.2, -0.1, 0.05, -0.07), abs=1e-15)


def test_kinematics_heading_east_maps_surge_to_y_and_sway_to_minus_x():
    # psi = pi/2: b1 points along +y, b2 along -x.
    x_dot, y_dot, z_dot, _, _ = plant.kinematics(1.0, 0.25, 0.1, 0.0, 0.0, 0.0, 0.5 * PI)
    assert (x_dot, y_dot, z_dot) == pytest.approx((-0.25, 1.0, 0.1), abs=1e-15)


def test_kinematics_nose_up_thirty_degrees_climbs_and_yaw_rate_is_scaled_by_secant():
    # theta = pi/6: zdot = -u/2 + w sqrt(3)/2 (z down, nose up climbs); xdot = u sqrt(3)/2 + w/2;
    # theta = pi/3: psidot = r / cos(pi/3) = 2 r.
    x_dot, y_dot, z_dot, _, _ = plant.kinematics(2.0, 0.0, 0.4, 0.0, 0.0, PI / 6, 0.0)
    assert (x_dot, y_dot, z_dot) == pytest.approx((math.sqrt(3) + 0.2, 0.0, -1.0 + 0.2 * math.sqrt(3)),
                                                  abs=1e-15)
    assert plant.kinematics(1.0, 0.0, 0.0, 0.3, 0.1, PI / 3, 1.0)[3:] == pytest.approx((0.3, 0.2), rel=1e-14)


def test_kinematics_is_a_rotation_that_preserves_speed():
    rng = random.Random(11)
    for _ in range(200):
        u, v, w = (rng.uniform(-2, 2) for _ in range(3))
        theta, psi = rng.uniform(-1.4, 1.4), rng.uniform(-PI, PI)
        x_dot, y_dot, z_dot, _, _ = plant.kinematics(u, v, w, 0.0, 0.0, theta, psi)
        assert math.sqrt(x_dot ** 2 + y_dot ** 2 + z_dot ** 2) == pytest.approx(
            math.sqrt(u * u + v * v + w * w), rel=1e-12)
        # The body b1 axis (u alone) is (cos psi cos theta, sin psi cos theta, -sin theta).
        forward = plant.kinematics(1.0, 0.0, 0.0, 0.0, 0.0, theta, psi)[:3]
        assert forward[2] == pytest.approx(-math.sin(theta), abs=1e-15)
        assert math.atan2(forward[1], forward[0]) == pytest.approx(psi, abs=1e-12)


# ------------------------------------------------------------------- plant: kinetics [2]

def test_body_accelerations_at_a_hand_worked_state():
    # theta = psi = 0, u = 1, v = 0.1, w = 0.1, q = 0.1, r = -0.2, tau_q = 2, tau_r = -1,
    # disturbances off. d22 = d33 = 300 + 200*0.1 = 320, d55 = 50 + 100*0.1 = 60,
    # d66 = 50 + 100*0.2 = 70.
    #   vdot = (-215*1*(-0.2) - 320*0.1) / 265 = (43 - 32)/265 = 11/265
    #   wdot = (215*1*0.1 - 320*0.1) / 265 = -10.5/265
    #   qdot = (0 + (265 - 215)*1*0.1 - 60*0.1 + 2) / 80 = 1/80
    #   rdot = ((215 - 265)*1*0.1 - 70*(-0.2) - 1) / 80 = 8/80
    p = vehicle(disturbance_enabled=False)
    state = (5.0, -3.0, 7.0, 0.0, 0.0, 0.1, 0.1, 0.1, -0.2)
    rates = plant_rates(p, 12.0, state, 2.0, -1.0, 0.9, -0.9)
    assert rates == pytest.approx((1.0, 0.1, 0.1, 0.1, -0.2, 11 / 265, -10.5 / 265, 1 / 80, 0.1),
                                  rel=1e-13, abs=1e-16)


def test_pitch_restoring_moment_is_m_g_zg_sin_theta():
    # theta = pi/6, everything else zero: qdot = -185 * 9.81 * 0.02 * 0.5 / 80 = -18.1485/80
    assert accelerations(vehicle(), PI / 6, 1.0, 0.0, 0.0, 0.0, 0.0)[2] == pytest.approx(
        -18.1485 / 80, rel=1e-14)


def test_plant_torques_add_the_disturbance_to_the_control_torque():
    # At rest with theta = 0, t = 0 and the noise values (0.5, -0.25): d_q = 0.5 + 0 + 1 + 0,
    # d_r = -0.25 + 3 + 1 + 0, so qdot = (2 + 1.5)/80 and rdot = (-1 + 3.75)/80.
    rates = plant_rates(vehicle(), 0.0, (0.0,) * 9, 2.0, -1.0, 0.5, -0.25)
    assert rates[7:] == pytest.approx((3.5 / 80, 2.75 / 80), rel=1e-14)


# ------------------------------------------------------------------- plant: disturbances

ONLY = dict(noise_enabled=False, sinusoid_enabled=False, bias_enabled=False, damping_error_enabled=False)


@pytest.mark.parametrize("term, expected", [
    # t = 100 s, q = 0.1 (d55 = 60), r = -0.2 (d66 = 70), noise values (0.3, -0.6), defaults:
    ("noise_enabled", (0.3, -0.6)),                                       # A_n n
    ("sinusoid_enabled", (3 * 0.8414709848078965, 3 * 0.5403023058681398)),  # 3 sin(1), 3 cos(1)
    ("bias_enabled", (1.0, 1.0)),
    ("damping_error_enabled", (0.2 * 60 * 0.1, 0.2 * 70 * -0.2)),          # (1.2, -2.8)
])
def test_each_disturbance_term_alone_equals_its_formula(term, expected):
    d = vehicle(**{**ONLY, term: True})
    assert disturbance_terms(d, 100.0, 0.1, -0.2, 60.0, 70.0, 0.3, -0.6) == pytest.approx(
        expected, rel=1e-14)


def test_disturbance_terms_add_and_scale_with_their_sizes():
    # Amplitudes 2 (noise), 0.5 (sinusoid, omega = 0.02 at t = 50: sin(1), cos(1)), bias -3,
    # fraction 0.1: d_q = 2*0.3 + 0.5*0.84147... - 3 + 0.1*60*0.1
    d = vehicle(noise_amplitude=2.0, sinusoid_amplitude=0.5, sinusoid_frequency=0.02, bias=-3.0,
                damping_error_fraction=0.1)
    d_q, d_r = disturbance_terms(d, 50.0, 0.1, -0.2, 60.0, 70.0, 0.3, -0.6)
    assert d_q == pytest.approx(0.6 + 0.5 * 0.8414709848078965 - 3.0 + 0.6, rel=1e-14)
    assert d_r == pytest.approx(-1.2 + 0.5 * 0.5403023058681398 - 3.0 - 1.4, rel=1e-14)


def test_master_switch_off_gives_no_disturbance_whatever_the_terms():
    d = vehicle(disturbance_enabled=False)
    assert disturbance_terms(d, 100.0, 0.1, -0.2, 60.0, 70.0, 0.3, -0.6) == (0.0, 0.0)


def test_plant_disturbances_use_the_true_damping_at_the_state_rates():
    # q = 0.1, r = -0.2 in the state: d55 = 60, d66 = 70 from the plant's own coefficients;
    # only the damping-error term on: (0.2*60*0.1, 0.2*70*(-0.2)).
    d = vehicle(**{**ONLY, "damping_error_enabled": True})
    state = (0.0, 0.0, 0.0, 0.3, 0.0, 0.0, 0.0, 0.1, -0.2)
    assert plant.plant_disturbances(d, plant.kinetics_constants(d), 3.0, state, 0.0, 0.0) == pytest.approx(
        (1.2, -2.8), rel=1e-14)


# ------------------------------------------------------------------- plant: noise

def test_noise_is_in_minus_one_to_one_with_zero_mean_and_variance_one_third():
    values = [plant.uniform_noise(1, 0, slot) for slot in range(100_000)]
    assert min(values) >= -1.0 and max(values) < 1.0
    mean = sum(values) / len(values)
    variance = sum((x - mean) ** 2 for x in values) / len(values)
    # Standard errors: sqrt(1/3/1e5) = 0.0018 for the mean, sqrt(4/45/1e5) = 0.00094 for
    # the variance; the bounds are more than five of them.
    assert abs(mean) < 0.01
    assert variance == pytest.approx(1 / 3, abs=0.005)
    lag_one = sum(a * b for a, b in zip(values, values[1:])) / (len(values) - 1)
    assert abs(lag_one) < 0.01  # neighbouring slots uncorrelated (E = 0, sd 0.001)
    assert len({value > 0 for value in values[:64]}) == 2


def test_noise_depends_only_on_seed_channel_and_slot():
    first = [plant.uniform_noise(seed, channel, slot) for seed in (0, 1, 7) for channel in (0, 1)
             for slot in (-3, 0, 1, 5999)]
    again = [plant.uniform_noise(seed, channel, slot) for seed in (0, 1, 7) for channel in (0, 1)
             for slot in (-3, 0, 1, 5999)]
    assert first == again
    assert len(set(first)) == len(first)  # different across seeds, channels and slots
    seed_1 = [plant.uniform_noise(1, 0, k) for k in range(1000)]
    seed_2 = [plant.uniform_noise(2, 0, k) for k in range(1000)]
    channel_1 = [plant.uniform_noise(1, 1, k) for k in range(1000)]
    for other in (seed_2, channel_1):
        assert abs(sum(a * b for a, b in zip(seed_1, other)) / 1000) < 0.06  # sd 1/3/sqrt(1000)


@pytest.mark.parametrize("time, expected", [
    (0.0, 0), (0.05, 0), (0.0999999, 0), (0.1, 1),
    (0.1 * 3, 3),                  # 0.30000000000000004
    (0.3, 3),                      # 0.3 / 0.1 = 2.9999999999999996: still the slot starting at 0.3
    (0.30000000000000004, 3),
    (0.3 - 1e-6, 2), (0.3 + 1e-6, 3), (-0.05, -1), (599.95, 5999),
])
def test_noise_slot_index_gives_the_slot_starting_at_a_boundary(time, expected):
    assert plant.noise_slot_index(time, 0.1) == expected


def test_noise_slot_index_of_every_communication_point_k_h():
    # Communication points t_k = k*h (h = 0.01 s) and slot boundaries j*L (L = 0.1 s): t_k is
    # in slot floor(k/10), whichever way k*h rounds.
    assert all(plant.noise_slot_index(k * 0.01, 0.1) == k // 10 for k in range(60_001))
    assert all(plant.noise_slot_index(k * 0.1, 0.1) == k for k in range(6_001))
    assert all(plant.noise_slot_index(k / 10, 0.1) == k for k in range(6_001))


# ------------------------------------------------------------------- angles

@pytest.mark.parametrize("angle, expected", [
    (0.0, 0.0), (PI, PI), (-PI, PI), (3.0, 3.0), (-3.0, -3.0),
    (7.0, 7.0 - 2 * PI), (-7.0, -7.0 + 2 * PI), (2 * PI, 0.0), (0.5 * PI + 4 * PI, 0.5 * PI),
])
def test_wrap_angle_hand_values(angle, expected):
    assert guidance.wrap_angle(angle) == pytest.approx(expected, abs=1e-14)


def test_wrap_angle_range_is_minus_pi_excluded_to_pi_included():
    assert guidance.wrap_angle(-PI) == PI
    rng = random.Random(5)
    for _ in range(2000):
        angle = rng.uniform(-50.0, 50.0)
        wrapped = guidance.wrap_angle(angle)
        assert -PI < wrapped <= PI
        turns = (angle - wrapped) / (2 * PI)
        assert turns == pytest.approx(round(turns), abs=1e-12)


def test_unwrap_angle_reconstructs_a_continuous_angle_from_its_wrapped_samples():
    true = [-2.0 + 0.37 * k for k in range(200)] + [71.63 - 0.5 * k for k in range(300)]
    unwrapped = [true[0]]
    for angle in true[1:]:
        unwrapped.append(guidance.unwrap_angle(unwrapped[-1], guidance.wrap_angle(angle)))
    assert unwrapped == pytest.approx(true, abs=1e-11)
    assert guidance.unwrap_angle(10.0, guidance.wrap_angle(10.5)) == pytest.approx(10.5, abs=1e-14)


# ------------------------------------------------------------------- helix path

def test_default_start_on_clockwise_helix_hand_values():
    # Vehicle at (0, 20, 0), heading psi = 0 at u = 1: phi = pi/2, psi_p = pi/2 - pi/2 = 0,
    # path point (0, 30, 10); e_v = 0 - 10, e_h = (20 - 30) cos 0 = -10.
    # phidot = (0*0 - 20*1)/20^2 = -0.05 = r_p, sdot = -30 * -0.05 = 1.5, zdot_p = 0.075.
    point, errors, phi = guidance.follow_path(path_config(), 0.0, 20.0, 0.0, 0.0, 0.0,
                                              1.0, 0.0, 0.0, 0.0, 0.0)
    assert phi == pytest.approx(0.5 * PI, abs=1e-15)
    assert (point.x, point.y, point.z) == pytest.approx((0.0, 30.0, 10.0), abs=1e-14)
    assert point.psi == pytest.approx(0.0, abs=1e-15)
    assert (point.psi_rate, point.z_dot, point.pitch_rate) == pytest.approx((-0.05, 0.075, 0.0), rel=1e-14)
    assert (errors.e_v, errors.e_h, errors.psi_e) == pytest.approx((-10.0, -10.0, 0.0), abs=1e-14)
    # [5]: theta_p = -atan(0.075 / 1), U_1 = sqrt(1 + 0.075^2); alpha = beta_h = 0, U_2 = 1.
    assert errors.theta_p == pytest.approx(-math.atan(0.075), rel=1e-14)
    assert errors.theta_e == pytest.approx(math.atan(0.075), rel=1e-14)
    assert (errors.U_1, errors.U_2, errors.alpha, errors.beta_h) == pytest.approx(
        (math.sqrt(1.005625), 1.0, 0.0, 0.0), abs=1e-15)
    # [4]: e_v' = -U_1 sin(theta_e) = -sqrt(1.005625) * 0.075/sqrt(1.005625) = zdot - zdot_p;
    # [8]: e_h' = 0 (moving tangentially); [9]: psi_e' = 0 - (-0.05).
    assert guidance.depth_error_rate(errors.U_1, errors.theta_e, errors.alpha) == pytest.approx(-0.075, rel=1e-13)
    assert guidance.cross_track_error_rate(errors.U_2, errors.psi_e, errors.beta_h) == pytest.approx(0.0, abs=1e-15)
    assert guidance.yaw_error_rate(0.0, 0.0, point.psi_rate) == pytest.approx(0.05, rel=1e-14)


def test_helix_depth_grows_with_arc_length_at_the_slope():
    # Clockwise: 0.2 rad clockwise of the start angle pi/2 at radius 25 the arc length is
    # s = -1 * 30 * (-0.2) = 6 m, so z_p = 10 + 0.05 * 6 = 10.3; psi_p = -0.2; e_h = 25 - 30.
    x, y = 25 * math.sin(0.2), 25 * math.cos(0.2)
    point, errors, phi = guidance.follow_path(path_config(), x, y, 12.0, 0.0, -0.2, 1.0, 0.0, 0.0,
                                              0.0, 0.0, phi_previous=0.5 * PI - 0.19, phi_0=0.5 * PI)
    assert phi == pytest.approx(0.5 * PI - 0.2, abs=1e-14)
    assert (point.x, point.y, point.z, point.psi) == pytest.approx(
        (30 * math.sin(0.2), 30 * math.cos(0.2), 10.3, -0.2), abs=1e-13)
    assert (errors.e_v, errors.e_h, errors.psi_e) == pytest.approx((1.7, -5.0, 0.0), abs=1e-13)


def test_helix_depth_keeps_growing_across_the_minus_pi_boundary():
    # Clockwise past phi = -pi: atan2 jumps to +pi - 0.05, the unwrapped phi is -pi - 0.05,
    # s = -30 * (-pi - 0.05 - pi/2) = 30 (1.5 pi + 0.05).
    x, y = 30 * math.cos(PI - 0.05), 30 * math.sin(PI - 0.05)
    point, _, phi = guidance.follow_path(path_config(), x, y, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0,
                                         phi_previous=-PI + 0.05, phi_0=0.5 * PI)
    assert phi == pytest.approx(-PI - 0.05, abs=1e-13)
    assert point.z == pytest.approx(10.0 + 0.05 * 30 * (1.5 * PI + 0.05), rel=1e-14)


@pytest.mark.parametrize("sigma, sign", [(-1, 1.0), (1, -1.0)])
def test_cross_track_error_equals_radial_distance_minus_radius_on_clockwise_helix(sigma, sign):
    # sigma = -1: e_h == rho - R exactly; sigma = +1 (counter-clockwise): e_h == R - rho.
    path = path_config(path_direction=sigma, path_center_x=3.0, path_center_y=-4.0)
    rng = random.Random(21)
    for _ in range(200):
        pose, body = random_vehicle(rng, path)
        point, errors, _ = guidance_at(path, pose, body, None, None)
        rho = math.hypot(pose[0] - 3.0, pose[1] + 4.0)
        assert errors.e_h == pytest.approx(sign * (rho - 30.0), abs=1e-12)
        # The path point is on the circle and the offset to it is normal to the tangent.
        assert math.hypot(point.x - 3.0, point.y + 4.0) == pytest.approx(30.0, rel=1e-14)
        along = (pose[0] - point.x) * math.cos(point.psi) + (pose[1] - point.y) * math.sin(point.psi)
        assert along == pytest.approx(0.0, abs=1e-11)


def test_helix_path_point_rates_equal_finite_differences_of_its_angle_and_depth():
    rng = random.Random(22)
    for path in list(PATHS.values())[:2]:
        for _ in range(40):
            pose, body = random_vehicle(rng, path)
            point, _, error = error_along_kinematics(path, pose, body, lambda pt, er: (pt.psi, pt.z))
            assert point.psi_rate == pytest.approx(central_difference(lambda dt: error(dt)[0]),
                                                   rel=1e-6, abs=1e-9)
            assert point.z_dot == pytest.approx(central_difference(lambda dt: error(dt)[1]),
                                                rel=1e-6, abs=1e-9)


def test_helix_angle_is_the_polar_angle_about_the_axis():
    path = path_config(path_center_x=3.0, path_center_y=-4.0)
    assert guidance.helix_angle(path, 3.0, 6.0) == pytest.approx(0.5 * PI, abs=1e-15)
    assert guidance.helix_angle(path, 0.0, -7.0) == pytest.approx(-0.75 * PI, abs=1e-15)


def test_vehicle_on_the_helix_axis_is_refused():
    with pytest.raises(guidance.GuidanceError, match="axis"):
        guidance.follow_path(path_config(), 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0)
    assert issubclass(guidance.GuidanceError, ValueError)


def test_path_point_undefined_names_the_axis_and_the_zero_speed():
    path = path_config()
    assert guidance.path_point_undefined(path, 0.0, 0.0, 0.0, 0.0) == \
        "vehicle on the helix axis at x = 0 m, y = 0 m, speed 0 m/s"
    assert guidance.path_point_undefined(path, 0.0, 0.0, 1.0, 0.0) == \
        "vehicle on the helix axis at x = 0 m, y = 0 m"
    assert guidance.path_point_undefined(path, 0.0, 20.0, 0.0, 0.0) == "speed 0 m/s"
    assert guidance.path_point_undefined(path, 0.0, 20.0, 0.0, -0.1) is None
    # a straight line has no axis: only the speed matters
    assert guidance.path_point_undefined(path_config(path_type=STRAIGHT_LINE), 0.0, 0.0, 1.0, 0.0) is None


def test_unknown_path_type_is_refused():
    with pytest.raises(guidance.GuidanceError, match="path_type = 3"):
        guidance.path_point(path_config(path_type=3), 1.0, 1.0, 1.0, 0.0, 0.0, 0.0)


# ------------------------------------------------------------------- straight line

def test_straight_line_projection_hand_values():
    # Line through (1, 2, 10) with direction (0.8, 0.6) (azimuth atan2(0.6, 0.8)), slope 0.05.
    # Vehicle = line point + 5 along + 2 to the left (-0.6, 0.8): (3.8, 6.6).
    # Projection (5, 5), s = 5, z_p = 10.25; e_h = -(3.8-5)*0.6 + (6.6-5)*0.8 = 0.72 + 1.28 = 2.
    # Moving with xdot = 1, ydot = 0: zdot_p = 0.05 * 0.8 = 0.04; r_p = q_p = 0.
    azimuth = math.atan2(0.6, 0.8)
    path = path_config(path_type=STRAIGHT_LINE, line_x=1.0, line_y=2.0, line_z=10.0, line_azimuth=azimuth)
    point, errors, phi = guidance.follow_path(path, 3.8, 6.6, 11.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0)
    assert phi == 0.0
    assert (point.x, point.y, point.z, point.psi) == pytest.approx((5.0, 5.0, 10.25, azimuth), abs=1e-14)
    assert (point.z_dot, point.psi_rate, point.pitch_rate) == pytest.approx((0.04, 0.0, 0.0), abs=1e-15)
    assert (errors.e_v, errors.e_h, errors.psi_e) == pytest.approx((0.75, 2.0, -azimuth), abs=1e-14)


# ------------------------------------------------------------------- errors [3]-[9]

def test_depth_and_cross_track_error_hand_values():
    assert guidance.depth_error(12.5, 10.25) == 2.25
    # psi_p = pi/2 (path along +y): e_h = -(x - x_p) = -(4 - 1) = -3, the vehicle is right of it.
    assert guidance.cross_track_error(4.0, 9.0, 1.0, 2.0, 0.5 * PI) == pytest.approx(-3.0, abs=1e-14)
    assert guidance.cross_track_error(4.0, 9.0, 1.0, 2.0, 0.0) == pytest.approx(7.0, abs=1e-15)


def test_vertical_plane_speeds_hand_values():
    # u = 0.8, w = 0.6: U_v = 1, alpha = atan2(0.6, 0.8); at theta = alpha, cos(theta - alpha) = 1
    # and zdot_p = 0.75: U_1 = sqrt(1 + 0.5625) = 1.25, theta_p = -atan(0.75) = -atan2(3, 4).
    alpha = math.atan2(3, 4)
    U_v, got_alpha, U_1, theta_p = guidance.vertical_plane_speeds(0.8, 0.6, alpha, 0.75)
    assert (U_v, got_alpha, U_1, theta_p) == pytest.approx((1.0, alpha, 1.25, -alpha), rel=1e-14)
    # A descending path (zdot_p > 0, z down) needs nose down: theta_p < 0; rising: > 0.
    assert guidance.vertical_plane_speeds(1.0, 0.0, 0.0, 0.1)[3] < 0 < guidance.vertical_plane_speeds(1.0, 0.0, 0.0, -0.1)[3]


def test_path_pitch_satisfies_identity_of_eq_5_at_random_points():
    # [5]: -U_v sin(theta - alpha) - zdot_p == -U_1 sin(theta - theta_p - alpha), and the left
    # side is zdot - zdot_p with zdot = -u sin(theta) + w cos(theta) from the kinematics [1].
    rng = random.Random(5)
    for _ in range(500):
        u, w, theta = rng.uniform(0.3, 2.0), rng.uniform(-0.5, 0.5), rng.uniform(-1.0, 1.0)
        z_dot_p = rng.uniform(-0.5, 0.5)
        U_v, alpha, U_1, theta_p = guidance.vertical_plane_speeds(u, w, theta, z_dot_p)
        z_dot = plant.kinematics(u, 0.0, w, 0.0, 0.0, theta, 0.0)[2]
        left = -U_v * math.sin(theta - alpha) - z_dot_p
        assert left == pytest.approx(z_dot - z_dot_p, abs=1e-14)
        assert -U_1 * math.sin(theta - theta_p - alpha) == pytest.approx(left, rel=1e-12, abs=1e-14)
        assert guidance.depth_error_rate(U_1, theta - theta_p, alpha) == pytest.approx(left, rel=1e-12, abs=1e-14)


def test_horizontal_speed_and_sideslip_are_the_horizontal_velocity_in_polar_form():
    # U_2 = |(xdot, ydot)| and psi + beta_h = its direction, from the kinematics [1].
    assert guidance.horizontal_plane_speeds(1.0, 0.75, 0.2, 0.2) == pytest.approx((1.25, math.atan2(3, 4)), rel=1e-14)
    rng = random.Random(8)
    for _ in range(300):
        u, v, w = rng.uniform(0.3, 2.0), rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5)
        theta, psi = rng.uniform(-1.0, 1.0), rng.uniform(-PI, PI)
        U_v, alpha, _, _ = guidance.vertical_plane_speeds(u, w, theta, 0.0)
        U_2, beta_h = guidance.horizontal_plane_speeds(U_v, v, theta, alpha)
        x_dot, y_dot = plant.kinematics(u, v, w, 0.0, 0.0, theta, psi)[:2]
        assert U_2 == pytest.approx(math.hypot(x_dot, y_dot), rel=1e-12)
        assert guidance.wrap_angle(psi + beta_h - math.atan2(y_dot, x_dot)) == pytest.approx(0.0, abs=1e-12)


def assert_rate_is_finite_difference_along_kinematics(path, seed, error_of, rate_of, count=50):
    """rate_of(point, errors, pose, body) == d/dt error_of(point, errors) along [1] and the
    path point's motion, at ``count`` random vehicle states (angle differences wrapped)."""
    rng = random.Random(seed)
    for _ in range(count):
        pose, body = random_vehicle(rng, path)
        point, errors, error = error_along_kinematics(path, pose, body, error_of)
        difference = guidance.wrap_angle(error(FD_STEP) - error(-FD_STEP)) / (2 * FD_STEP)
        assert rate_of(point, errors, pose, body) == pytest.approx(difference, rel=1e-6, abs=1e-9)


ERROR_EQUATIONS = {
    "[4] depth error e_v": (
        lambda point, errors: errors.e_v,
        lambda point, errors, pose, body: guidance.depth_error_rate(errors.U_1, errors.theta_e, errors.alpha)),
    "[8] cross-track error e_h": (
        lambda point, errors: errors.e_h,
        lambda point, errors, pose, body: guidance.cross_track_error_rate(errors.U_2, errors.psi_e, errors.beta_h)),
    "[9] yaw error psi_e": (
        lambda point, errors: errors.psi_e,
        lambda point, errors, pose, body: guidance.yaw_error_rate(body[4], pose[3], point.psi_rate)),
}


@pytest.mark.parametrize("path_name", PATHS)
@pytest.mark.parametrize("equation", ERROR_EQUATIONS)
def test_error_rate_equation_equals_finite_difference_along_kinematics(equation, path_name):
    # The path point moves with the vehicle (orthogonal projection): [4], [8], [9] are the
    # exact time derivatives of e_v, e_h, psi_e for helices of both senses and a sloped line.
    assert_rate_is_finite_difference_along_kinematics(PATHS[path_name], 41, *ERROR_EQUATIONS[equation])


def test_cross_track_error_rate_is_the_rate_of_the_radial_distance_on_clockwise_helix():
    # sigma = -1: e_h = rho - R, so e_h' of [8] is rho' = ((x - x_c) xdot + (y - y_c) ydot) / rho.
    path, rng = PATHS["clockwise helix"], random.Random(43)
    for _ in range(100):
        pose, body = random_vehicle(rng, path)
        _, errors, _ = guidance_at(path, pose, body, None, None)
        x_dot, y_dot = plant.kinematics(*body, pose[3], pose[4])[:2]
        rho_rate = (pose[0] * x_dot + pose[1] * y_dot) / math.hypot(pose[0], pose[1])
        assert guidance.cross_track_error_rate(errors.U_2, errors.psi_e, errors.beta_h) == pytest.approx(
            rho_rate, rel=1e-12, abs=1e-14)


def test_pitch_error_rate_of_eq_6_equals_finite_difference_on_a_level_line():
    # A level line: zdot_p = 0, theta_p = 0, so theta_e = theta and theta_e' = q - q_p = q.
    # (On sloped paths theta_p varies with theta; q_p = 0 is the paper's slow-variation
    # assumption, not an identity.)
    assert guidance.pitch_error_rate(0.3, 0.1) == pytest.approx(0.2, rel=1e-15)
    assert_rate_is_finite_difference_along_kinematics(
        path_config(path_type=STRAIGHT_LINE, path_slope=0.0, line_azimuth=-1.0), 45,
        lambda point, errors: errors.theta_e,
        lambda point, errors, pose, body: guidance.pitch_error_rate(body[3], point.pitch_rate), count=30)


def test_yaw_error_is_wrapped_difference_of_heading_and_path_tangent():
    # psi = 3, psi_p = -3 on an azimuth -3 line: psi_e = 6 - 2 pi = -0.2832 (not 6).
    path = path_config(path_type=STRAIGHT_LINE, line_azimuth=-3.0)
    _, errors, _ = guidance.follow_path(path, 1.0, 1.0, 0.0, 0.0, 3.0, 1.0, 0.0, 0.0, 0.0, 0.0)
    assert errors.psi_e == pytest.approx(6.0 - 2 * PI, abs=1e-14)
    assert guidance.yaw_error_rate(0.1, PI / 3, 0.05) == pytest.approx(0.15, rel=1e-14)  # 0.1*2 - 0.05


# ------------------------------------------------------------------- controller: gains [44]

def test_cross_gains_hand_values():
    # k8 = 215*80*1/265 = 3440/53 = 64.905..., k10 = -3440/53; u = 2 doubles them.
    assert sp_controller.pitch_cross_gain(215.0, 265.0, 80.0, 1.0) == pytest.approx(float(K8_DEFAULT), rel=1e-15)
    assert sp_controller.yaw_cross_gain(215.0, 265.0, 80.0, 1.0) == pytest.approx(-float(K8_DEFAULT), rel=1e-15)
    assert sp_controller.pitch_cross_gain(200.0, 250.0, 50.0, 2.0) == pytest.approx(80.0, rel=1e-15)
    assert sp_controller.yaw_cross_gain(200.0, 100.0, 60.0, 2.0) == pytest.approx(-240.0, rel=1e-15)


def reduced_fast_dynamics(rng):
    """Random masses, damping, u, gains; the Layer-1 fast subsystem [42] with k8, k10 of [44]."""
    m11, m22, m33, m55, m66 = (rng.uniform(50.0, 400.0) for _ in range(5))
    d22, d33, d55, d66 = (rng.uniform(10.0, 500.0) for _ in range(4))
    u, k7, k9 = rng.uniform(0.2, 3.0), rng.uniform(1.0, 900.0), rng.uniform(1.0, 900.0)
    k8 = sp_controller.pitch_cross_gain(m11, m33, m55, u)
    k10 = sp_controller.yaw_cross_gain(m11, m22, m66, u)

    def rates(v, w, q, r, k8=k8, k10=k10):
        return ((-m11 * u * r - d22 * v) / m22, (m11 * u * q - d33 * w) / m33,
                (-d55 * q - k7 * q - k8 * w) / m55, (-d66 * r - k9 * r - k10 * v) / m66)

    def diagonal(v, w, q, r):
        return -(d22 / m22 * v * v + d33 / m33 * w * w + (d55 + k7) / m55 * q * q + (d66 + k9) / m66 * r * r)

    return rates, diagonal, (k8, k10, m55, m66)


def lyapunov_rate(tilde, tilde_rates):
    return sum(a * b for a, b in zip(tilde, tilde_rates))


def test_cross_gains_cancel_the_cross_terms_of_the_fast_lyapunov_derivative():
    # W1 = (v~^2 + w~^2 + q~^2 + r~^2)/2 along [42]: W1' has only the squares when k8, k10
    # are those of [44]. A gain 10 % off leaves a cross term: k8' = 1.1 k8 leaves
    # -(0.1 k8 / m55) w~ q~, k10' = 0.9 k10 leaves +(0.1 k10 / m66) v~ r~.
    rng = random.Random(44)
    for _ in range(200):
        rates, diagonal, (k8, k10, m55, m66) = reduced_fast_dynamics(rng)
        tilde = [rng.uniform(-1.0, 1.0) for _ in range(4)]
        v, w, q, r = tilde
        assert lyapunov_rate(tilde, rates(*tilde)) == pytest.approx(diagonal(*tilde), rel=1e-11, abs=1e-14)
        broken_k8 = lyapunov_rate(tilde, rates(*tilde, k8=1.1 * k8)) - diagonal(*tilde)
        broken_k10 = lyapunov_rate(tilde, rates(*tilde, k10=0.9 * k10)) - diagonal(*tilde)
        assert broken_k8 == pytest.approx(-0.1 * k8 / m55 * w * q, rel=1e-6, abs=1e-12)
        assert broken_k10 == pytest.approx(0.1 * k10 / m66 * v * r, rel=1e-6, abs=1e-12)
        if abs(w * q) > 0.01:
            assert broken_k8 != pytest.approx(0.0, abs=1e-9)


def test_closed_loop_of_core_law_and_plant_is_the_reduced_fast_subsystem_without_cross_terms():
    # The core's own functions: the plant's v, w, q, r equations [2] with tau_q1, tau_r1 [45]
    # applied (tau_2 + d = 0, the ESO converged) and w_bar, v_bar of [41] at the measured w, v.
    # Then m55 q~' = -(d55 + k7) q~ - k8 w~ etc. ([42]) and W1' is the sum of squares alone.
    rng = random.Random(45)
    for _ in range(200):
        c = controller(m11=rng.uniform(100, 300), m22=rng.uniform(100, 300), m33=rng.uniform(100, 300),
                       m55=rng.uniform(30, 150), m66=rng.uniform(30, 150), k7=rng.uniform(10, 900),
                       k9=rng.uniform(10, 900))
        u, theta = rng.uniform(0.3, 2.0), rng.uniform(-1.0, 1.0)
        v, w, q, r = (rng.uniform(-0.3, 0.3) for _ in range(4))
        q_bar, r_bar = rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3)
        d22, d33, d55, d66 = damping_coefficients(c, v, w, q, r)
        k8 = sp_controller.pitch_cross_gain(c.m11, c.m33, c.m55, u)
        k10 = sp_controller.yaw_cross_gain(c.m11, c.m22, c.m66, u)
        w_bar, v_bar = sp_controller.heave_target(c.m11, u, q_bar, d33), sp_controller.sway_target(c.m11, u, r_bar, d22)
        tau_q1 = sp_controller.stabilizing_pitch_torque(c, k8, math.sin(theta), u, w, q, q_bar, w_bar, d55)
        tau_r1 = sp_controller.stabilizing_yaw_torque(c, k10, u, v, r, r_bar, v_bar, d66)
        tilde = (v - v_bar, w - w_bar, q - q_bar, r - r_bar)
        tilde_rates = accelerations(c, theta, u, v, w, q, r, tau_q1, tau_r1)
        expected = -(d22 / c.m22 * tilde[0] ** 2 + d33 / c.m33 * tilde[1] ** 2
                     + (d55 + c.k7) / c.m55 * tilde[2] ** 2 + (d66 + c.k9) / c.m66 * tilde[3] ** 2)
        assert lyapunov_rate(tilde, tilde_rates) == pytest.approx(expected, rel=1e-9, abs=1e-12)
        # The rows of [42] one by one.
        assert c.m22 * tilde_rates[0] == pytest.approx(-c.m11 * u * tilde[3] - d22 * tilde[0], abs=1e-10)
        assert c.m33 * tilde_rates[1] == pytest.approx(c.m11 * u * tilde[2] - d33 * tilde[1], abs=1e-10)
        assert c.m55 * tilde_rates[2] == pytest.approx(-(d55 + c.k7) * tilde[2] - k8 * tilde[1], abs=1e-9)
        assert c.m66 * tilde_rates[3] == pytest.approx(-(d66 + c.k9) * tilde[3] - k10 * tilde[0], abs=1e-9)


# ------------------------------------------------------------------- controller: targets

def test_slow_targets_and_quasi_steady_rates_hand_values():
    # [28]: theta_e* = 0.075 * (-10) + 0.01 = -0.74; psi_e* = -0.04 * (-10) - 0.02 = 0.38.
    assert sp_controller.pitch_error_target(0.075, -10.0, 0.01) == pytest.approx(-0.74, rel=1e-14)
    assert sp_controller.yaw_error_target(0.04, -10.0, 0.02) == pytest.approx(0.38, rel=1e-14)
    # [36]-[41]: q_bar = (0.4 + 0.1)(-0.74 - 0.06) + 0.02 = -0.38;
    # r_bar = ((0.4 + 0.1)(0.38 - 0.18) - 0.05) cos(pi/3) = 0.05 * 0.5 = 0.025.
    assert sp_controller.pitch_rate_target(0.4, 0.1, -0.74, 0.06, 0.02) == pytest.approx(-0.38, rel=1e-14)
    assert sp_controller.yaw_rate_target(0.4, 0.1, 0.38, 0.18, -0.05, PI / 3) == pytest.approx(0.025, rel=1e-13)


def test_quasi_steady_heave_and_sway_make_their_accelerations_vanish():
    # Fixed point of [2] with the damping at the measured velocity: w = 0.1 needs
    # d33 w = 320 * 0.1 = 32 = m11 u q_bar, so q_bar = 32/215 gives w_bar = 0.1 and wdot = 0;
    # v = -0.1 (d22 = 320): -m11 u r_bar = -32 -> r_bar = 32/215 gives v_bar = -0.1, vdot = 0.
    p = vehicle()
    assert sp_controller.heave_target(215.0, 1.0, 32 / 215, 320.0) == pytest.approx(0.1, rel=1e-14)
    assert sp_controller.sway_target(215.0, 1.0, 32 / 215, 320.0) == pytest.approx(-0.1, rel=1e-14)
    assert accelerations(p, 0.0, 1.0, 0.0, 0.1, 32 / 215, 0.0)[1] == pytest.approx(0.0, abs=1e-15)
    assert accelerations(p, 0.0, 1.0, -0.1, 0.0, 0.0, 32 / 215)[0] == pytest.approx(0.0, abs=1e-15)
    # Random: w solving (300 + 200|w|) w = 215 u q_bar (quadratic, by hand), then w_bar == w.
    rng = random.Random(46)
    for _ in range(100):
        u, q_bar, r_bar = rng.uniform(0.3, 2.0), rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3)
        for rate, target, acceleration, sign in (
                (q_bar, sp_controller.heave_target, lambda p, u, w, q: accelerations(p, 0.0, u, 0.0, w, q, 0.0)[1],
                 1.0),
                (r_bar, sp_controller.sway_target, lambda p, u, v, r: accelerations(p, 0.0, u, v, 0.0, 0.0, r)[0],
                 -1.0)):
            load = sign * 215.0 * u * rate  # = d(x) x for the velocity x at rest in [2]
            x = math.copysign((-300 + math.sqrt(300 ** 2 + 4 * 200 * abs(load))) / 400, load)
            d = 300.0 + 200.0 * abs(x)
            assert target(215.0, u, rate, d) == pytest.approx(x, rel=1e-12, abs=1e-15)
            assert acceleration(p, u, x, rate) == pytest.approx(0.0, abs=1e-13)


def test_stabilizing_torques_hand_values():
    # theta = 0, u = 1, w = 0.1, q = 0.1 (d55 = 60), q_bar = 0.3, w_bar = 0.2, k8 = 3440/53:
    # tau_q1 = 60*0.3 - 500*(0.1 - 0.3) - k8*(0.1 - 0.2) + 0 - (265 - 215)*1*0.1
    #        = 18 + 100 + 344/53 - 5 = 6333/53
    # v = -0.1, r = 0.2 (d66 = 70), r_bar = -0.1, v_bar = 0.05, k10 = -3440/53:
    # tau_r1 = 70*(-0.1) - 600*(0.2 + 0.1) - k10*(-0.15) - (215 - 265)*1*(-0.1)
    #        = -7 - 180 - 516/53 - 5 = -10692/53
    c = controller()
    assert sp_controller.stabilizing_pitch_torque(c, float(K8_DEFAULT), 0.0, 1.0, 0.1, 0.1, 0.3, 0.2, 60.0) == \
        pytest.approx(float(Fraction(6333, 53)), rel=1e-13)
    assert sp_controller.stabilizing_yaw_torque(c, -float(K8_DEFAULT), 1.0, -0.1, 0.2, -0.1, 0.05, 70.0) == \
        pytest.approx(float(Fraction(-10692, 53)), rel=1e-13)


def test_stabilizing_torques_stop_the_rates_on_the_quasi_steady_manifold():
    # With tau = tau_1 (tau_2 + d = 0): at q = q_bar, w = w_bar the pitch equation [2] gives
    # qdot = 0 (restoring, Munk and damping cancelled), and likewise rdot = 0 at r = r_bar,
    # v = v_bar, whatever theta, u and the gains.
    c, rng = controller(), random.Random(47)
    for _ in range(200):
        theta, u = rng.uniform(-1.0, 1.0), rng.uniform(0.3, 2.0)
        w, q, v, r = (rng.uniform(-0.3, 0.3) for _ in range(4))
        k8, k10 = rng.uniform(-100, 100), rng.uniform(-100, 100)
        _, _, d55, d66 = damping_coefficients(c, v, w, q, r)
        tau_q1 = sp_controller.stabilizing_pitch_torque(c, k8, math.sin(theta), u, w, q, q, w, d55)
        tau_r1 = sp_controller.stabilizing_yaw_torque(c, k10, u, v, r, r, v, d66)
        assert accelerations(c, theta, u, v, w, q, r, tau_q1, tau_r1)[2:] == pytest.approx((0.0, 0.0), abs=1e-13)


# ------------------------------------------------------------------- controller: ESO [11]-[12]

def test_integral_torque_hand_value():
    # (xi - (q - q0)) / lambda = (0.01 - (0.004 - 0.001)) / 0.003 = 7/3
    assert sp_controller.integral_torque(0.01, 0.004, 0.001, 0.003) == pytest.approx(7 / 3, rel=1e-12)
    assert sp_controller.integral_torque(0.0, 0.2, 0.2, 0.003) == 0.0


def closed_loop(p, c, path, noise, phi_reference, phi_0, initial_rates, actuate=None):
    """Derivative of (plant state, xi_q, xi_r) in the closed loop of the core functions;
    ``actuate(torques)``: (tau_q, tau_r the plant applies, xi_q', xi_r'), default the law's own."""
    k8 = sp_controller.pitch_cross_gain(c.m11, c.m33, c.m55, c.surge_speed)
    k10 = sp_controller.yaw_cross_gain(c.m11, c.m22, c.m66, c.surge_speed)
    kinetics = plant.kinetics_constants(c)

    def derivatives(time, state):
        x, y, z, theta, psi, v, w, q, r, xi_q, xi_r = state
        point, errors, _ = guidance.follow_path(path, x, y, z, theta, psi, p.surge_speed, v, w, q, r,
                                                phi_reference, phi_0)
        torques = sp_controller.sp_torques(c, kinetics, k8, k10, theta, p.surge_speed, v, w, q, r, errors, point,
                                           xi_q, xi_r, *initial_rates)
        tau_q, tau_r, xi_q_rate, xi_r_rate = (torques.tau_q, torques.tau_r, torques.xi_q_rate, torques.xi_r_rate) \
            if actuate is None else actuate(torques)
        return (*plant_rates(p, time, state[:9], tau_q, tau_r, *noise), xi_q_rate, xi_r_rate)
    return derivatives


def test_integral_torque_rate_in_closed_loop_is_minus_estimate_error_over_lambda_m55():
    # Section 4: tau_q2' = -(tau_q2 + d_q) / (lambda_q m55), tau_r2' = -(tau_r2 + d_r) / (lambda_r m66),
    # checked by central differences of tau_2 along the closed loop of plant + law + ESO.
    p, c, path = vehicle(), controller(lambda_q=0.004, lambda_r=0.002), path_config()
    rng = random.Random(12)
    for _ in range(20):
        pose, body = random_vehicle(rng, path)
        time, noise = rng.uniform(0.0, 600.0), (rng.uniform(-1, 1), rng.uniform(-1, 1))
        initial_rates = (rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2))
        phi = guidance.helix_angle(path, pose[0], pose[1])
        state = (*pose, *body[1:], rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05))
        f = closed_loop(p, c, path, noise, phi, phi - 1.0, initial_rates)

        def estimates(dt):
            s = integrator.rk4_step(f, time, state, dt)
            return (sp_controller.integral_torque(s[9], s[7], initial_rates[0], c.lambda_q),
                    sp_controller.integral_torque(s[10], s[8], initial_rates[1], c.lambda_r))

        tau_q2, tau_r2 = estimates(0.0)
        d_q, d_r = plant.plant_disturbances(p, plant.kinetics_constants(p), time, state[:9], *noise)
        assert central_difference(lambda dt: estimates(dt)[0], 1e-5) == pytest.approx(
            -(tau_q2 + d_q) / (c.lambda_q * c.m55), rel=1e-6, abs=1e-6)
        assert central_difference(lambda dt: estimates(dt)[1], 1e-5) == pytest.approx(
            -(tau_r2 + d_r) / (c.lambda_r * c.m66), rel=1e-6, abs=1e-6)


def test_sp_torques_at_the_default_start_hand_values():
    # Default start (see test_default_start_on_clockwise_helix_hand_values): e_v = e_h = -10,
    # theta_e = atan(0.075), psi_e = alpha = beta_h = 0, r_p = -0.05, q_p = 0.
    #   q_bar = 0.4 (0.075*(-10) - atan(0.075)) = -0.3 - 0.4 atan(0.075),  w_bar = 215 q_bar / 300
    #   tau_q1 = 50 q_bar + 500 q_bar + k8 w_bar = q_bar (550 + 3440*215/(53*300)) = 94846/159 q_bar
    #   r_bar = 0.4 * 0.4 - 0.05 = 0.11,  v_bar = -215 * 0.11 / 300 = -473/6000
    #   tau_r1 = 50*0.11 + 600*0.11 + k10 v_bar = 71.5 + (3440/53)(473/6000)
    # ESO at its start (xi = 0, q = q0, r = r0): tau_2 = 0; xi rates = tau_1 / 80 (state at rest).
    c, path = controller(), path_config()
    point, errors, _ = guidance.follow_path(path, 0.0, 20.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0)
    torques = sp_controller.sp_torques(c, plant.kinetics_constants(c), float(K8_DEFAULT), -float(K8_DEFAULT),
                                       0.0, 1.0, 0.0, 0.0, 0.0,
                                       0.0, errors, point, 0.0, 0.0, 0.0, 0.0)
    q_bar = -0.3 - 0.4 * math.atan(0.075)
    tau_q1 = float(Fraction(94846, 159)) * q_bar
    tau_r1 = float(Fraction(143, 2) + K8_DEFAULT * Fraction(473, 6000))
    assert tau_r1 == pytest.approx(76.616729, abs=1e-6)
    assert torques == pytest.approx((tau_q1, tau_r1, tau_q1, tau_r1, 0.0, 0.0, tau_q1 / 80, tau_r1 / 80),
                                    rel=1e-13, abs=1e-15)


def test_sp_torques_evaluate_damping_at_the_measured_velocities():
    # Level line along +x through (0, 0, 10); vehicle at (0, 2, 12), theta = psi = 0, u = 1,
    # v = -0.1, w = 0.1, q = 0.1, r = 0.2, so d22 = d33 = 320, d55 = 60, d66 = 70.
    # alpha = atan(0.1), theta_p = 0, e_v = 2, theta_e = 0; U_v cos(-alpha) = 1, so
    # beta_h = atan2(-0.1, 1) = -atan(0.1); e_h = 2, psi_e = 0; r_p = q_p = 0.
    #   q_bar = 0.4 (0.075*2 + atan 0.1) = 0.06 + 0.4 atan 0.1,   w_bar = 215 q_bar / 320
    #   tau_q1 = 60 q_bar - 500 (0.1 - q_bar) - k8 (0.1 - w_bar) - 50*0.1
    #          = q_bar (560 + k8 * 215/320) - 55 - 344/53
    #   r_bar = 0.4 (-0.04*2 + atan 0.1) = -0.032 + 0.4 atan 0.1,   v_bar = -215 r_bar / 320
    #   tau_r1 = 70 r_bar - 600 (0.2 - r_bar) - k10 (-0.1 - v_bar) - (-50)(-0.1)
    #          = r_bar (670 + k8 * 215/320) - 125 - 344/53          (k10 = -k8)
    c = controller()
    path = path_config(path_type=STRAIGHT_LINE, path_slope=0.0)
    point, errors, _ = guidance.follow_path(path, 0.0, 2.0, 12.0, 0.0, 0.0, 1.0, -0.1, 0.1, 0.1, 0.2)
    assert (errors.e_v, errors.e_h, errors.theta_e, errors.psi_e) == pytest.approx((2.0, 2.0, 0.0, 0.0), abs=1e-15)
    assert (errors.alpha, errors.beta_h) == pytest.approx((math.atan(0.1), -math.atan(0.1)), rel=1e-14)
    torques = sp_controller.sp_torques(c, plant.kinetics_constants(c), float(K8_DEFAULT), -float(K8_DEFAULT),
                                       0.0, 1.0, -0.1, 0.1, 0.1,
                                       0.2, errors, point, 0.0, 0.0, 0.1, 0.2)
    cross = float(K8_DEFAULT * Fraction(215, 320))
    q_bar, r_bar = 0.06 + 0.4 * math.atan(0.1), -0.032 + 0.4 * math.atan(0.1)
    assert torques.tau_q1 == pytest.approx(q_bar * (560 + cross) - 55 - 344 / 53, rel=1e-13)
    assert torques.tau_r1 == pytest.approx(r_bar * (670 + cross) - 125 - 344 / 53, rel=1e-13)


def test_sp_torques_add_the_integral_part_and_use_the_nominal_model_for_the_eso():
    # xi_q = 0.01, q = 0.004, q0 = 0.001: tau_q2 = 7/3 (lambda 0.003); tau_q = tau_q1 + 7/3.
    # The ESO rate is the nominal model's qdot under tau_q1 alone: the same state's qdot with a
    # disturbance-free plant and torque tau_q1.
    c = controller()
    point, errors, _ = guidance.follow_path(path_config(), 5.0, 25.0, 3.0, 0.1, 0.2, 1.0, 0.05, -0.02,
                                            0.004, -0.01)
    torques = sp_controller.sp_torques(c, plant.kinetics_constants(c), float(K8_DEFAULT), -float(K8_DEFAULT),
                                       0.1, 1.0, 0.05, -0.02,
                                       0.004, -0.01, errors, point, 0.01, 0.0, 0.001, -0.01)
    assert torques.tau_q2 == pytest.approx(7 / 3, rel=1e-12)
    assert torques.tau_r2 == pytest.approx(0.0, abs=1e-12)
    assert (torques.tau_q, torques.tau_r) == pytest.approx(
        (torques.tau_q1 + 7 / 3, torques.tau_r1), rel=1e-14)
    rates = plant_rates(vehicle(disturbance_enabled=False), 0.0,
                                    (5.0, 25.0, 3.0, 0.1, 0.2, 0.05, -0.02, 0.004, -0.01),
                                    torques.tau_q1, torques.tau_r1, 0.0, 0.0)
    assert (torques.xi_q_rate, torques.xi_r_rate) == pytest.approx(rates[7:], rel=1e-14)


# ------------------------------------------------------------------- saturation-aware SP law

@pytest.mark.parametrize("start, target, expected", [
    (0.0, 0.25, 0.25),      # within 26 N m/s x 0.01 s = 0.26 N m: the target itself
    (1.0, 1.26, 1.26),      # exactly reachable: the target, not 1.0 + 0.26
    (0.0, 13.0, 0.26),      # beyond: the full rate toward it
    (5.0, -13.0, 4.74),
    (-3.0, -3.0, -3.0),
])
def test_expected_applied_torque_ramps_at_the_rate_and_returns_a_reached_target_as_it_is(start, target, expected):
    applied = anti_windup.expected_applied_torque(start, target, 26.0, 0.01)
    if abs(target - start) <= 0.26:
        assert applied == target  # exactly: no start + (target - start) rounding
    else:
        assert applied == pytest.approx(expected, rel=1e-14)


def test_limited_torque_step_below_the_limits_leaves_the_command_and_the_eso_rate_bit_for_bit():
    rng = random.Random(5)
    for _ in range(200):
        start = rng.uniform(-12.0, 12.0)
        command = start + rng.uniform(-0.26, 0.26) * 0.999
        command = max(min(command, 13.0), -13.0)
        rate = rng.uniform(-1.0, 1.0)
        applied, limited_rate = anti_windup.limited_torque_step(command, start, rate, 13.0, 26.0, 80.0, 0.01)
        assert applied == command and limited_rate == rate


def test_limited_torque_step_at_the_limit_is_the_eso_rate_of_the_applied_torque():
    # command 40 N m from an applied 12.9 N m: saturated at 13, reached within the step (0.1 < 0.26);
    # the rate is the SP's + (13 - 40) / 80 = rate - 0.3375
    applied, rate = anti_windup.limited_torque_step(40.0, 12.9, 0.5, 13.0, 26.0, 80.0, 0.01)
    assert (applied, rate) == pytest.approx((13.0, 0.5 - 27.0 / 80.0), rel=1e-14)


def saturated_closed_loop(p, c, path, noise, phi_reference, phi_0, initial_rates, limit, eso_sees_applied):
    """Derivative of (plant state, xi_q, xi_r) with the plant applying the law's torques
    saturated at +/- ``limit``; the ESO fed the applied torque, or the command."""
    def actuate(torques):
        applied = [actuators.saturated_torque(t, limit) for t in (torques.tau_q, torques.tau_r)]
        rates = [torques.xi_q_rate, torques.xi_r_rate]
        if eso_sees_applied:
            rates = [anti_windup.applied_torque_eso_rate(rate, a, t, inertia) for rate, a, t, inertia in
                     zip(rates, applied, (torques.tau_q, torques.tau_r), (c.m55, c.m66))]
        return (*applied, *rates)
    return closed_loop(p, c, path, noise, phi_reference, phi_0, initial_rates, actuate)


@pytest.mark.parametrize("eso_sees_applied", [True, False], ids=["applied", "commanded"])
def test_an_eso_fed_the_applied_torque_keeps_its_error_equation_under_saturation(eso_sees_applied):
    # With the plant saturating the torques at 1 N m (every command of these states is beyond),
    # tau_2' = -(tau_2 + d) / (lambda m55) still holds for the ESO fed the applied torque; fed
    # the command, tau_2' has the extra -(command - applied) / (lambda m55): the windup.
    p, c, path = vehicle(), controller(), path_config()
    rng = random.Random(21)
    for _ in range(10):
        pose, body = random_vehicle(rng, path)
        time, noise = rng.uniform(0.0, 600.0), (rng.uniform(-1, 1), rng.uniform(-1, 1))
        initial_rates = (rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2))
        phi = guidance.helix_angle(path, pose[0], pose[1])
        state = (*pose, *body[1:], rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05))
        f = saturated_closed_loop(p, c, path, noise, phi, phi - 1.0, initial_rates, 1.0, eso_sees_applied)

        def estimates(dt):
            s = integrator.rk4_step(f, time, state, dt)
            return (sp_controller.integral_torque(s[9], s[7], initial_rates[0], c.lambda_q),
                    sp_controller.integral_torque(s[10], s[8], initial_rates[1], c.lambda_r))

        tau_q2, tau_r2 = estimates(0.0)
        d_q, d_r = plant.plant_disturbances(p, plant.kinetics_constants(p), time, state[:9], *noise)
        rates = (central_difference(lambda dt: estimates(dt)[0], 1e-5),
                 central_difference(lambda dt: estimates(dt)[1], 1e-5))
        unsaturated = (-(tau_q2 + d_q) / (c.lambda_q * c.m55), -(tau_r2 + d_r) / (c.lambda_r * c.m66))
        if eso_sees_applied:
            assert rates == pytest.approx(unsaturated, rel=1e-6, abs=1e-6)
        else:
            assert all(abs(a - b) > 1.0 for a, b in zip(rates, unsaturated))


# ------------------------------------------------------------------- RK4 integrator

def quartic(t):
    return t ** 4 - t ** 3 + t ** 2 - t + 2.0


def quartic_rate(t, state):
    return (4 * t ** 3 - 3 * t ** 2 + 2 * t - 1.0,)


def test_rk4_step_is_exact_for_a_quartic_solution():
    # y' = cubic in t: RK4 reduces to Simpson's rule, exact for cubics.
    assert integrator.rk4_step(quartic_rate, 0.5, (quartic(0.5),), 0.7)[0] == pytest.approx(quartic(1.2), rel=1e-14)


def test_rk4_step_is_exact_on_a_chain_of_four_integrators():
    # y1' = y2, y2' = y3, y3' = y4, y4' = 0: A^4 = 0, so exp(hA) is its 4th-order Taylor
    # polynomial, which is what RK4 computes; y1 = 1 + 2t + 3t^2/2 + 4t^3/6 exactly.
    def chain(t, s):
        return (s[1], s[2], s[3], 0.0)
    h = 0.9
    expected = (1 + 2 * h + 1.5 * h ** 2 + 4 / 6 * h ** 3, 2 + 3 * h + 2 * h ** 2, 3 + 4 * h, 4.0)
    assert integrator.rk4_step(chain, 3.0, (1.0, 2.0, 3.0, 4.0), h) == pytest.approx(expected, rel=1e-14)


def test_rk4_has_fourth_order_convergence_on_exponential_decay():
    def global_error(step):
        state = (1.0,)
        for i in range(round(2.0 / step)):
            state = integrator.rk4_step(lambda t, s: (-s[0],), i * step, state, step)
        return abs(state[0] - math.exp(-2.0))
    # Error ratio 2^4 when halving h (16.34 and 16.17: the h^5 term fades), and the leading
    # term by hand: the RK4 factor per step is e^-h - h^5/120 + O(h^6), so after T/h steps
    # the error is T e^-T h^4 / 120 (T = 2).
    assert global_error(0.05) / global_error(0.025) == pytest.approx(16.0, abs=0.5)
    assert global_error(0.025) / global_error(0.0125) == pytest.approx(16.0, abs=0.25)
    assert global_error(0.025) == pytest.approx(2 * math.exp(-2.0) * 0.025 ** 4 / 120, rel=0.03)


@pytest.mark.parametrize("start, step, slot, expected", [
    (0.0, 0.25, 0.1, [(0.0, 0.1), (0.1, 0.1), (0.2, 0.05)]),
    (0.12, 0.05, 0.1, [(0.12, 0.05)]),                        # inside one slot
    (0.0, 0.25, None, [(0.0, 0.25)]),                         # no noise: no cuts
    (0.1 * 3, 0.1, 0.1, [(0.1 * 3, 0.1)]),                    # start 0.30000000000000004
    (0.3, 0.1, 0.1, [(0.3, 0.1)]),                            # start 0.3 (= 2.9999999999999996 L)
    (0.25, 0.05, 0.1, [(0.25, 0.05)]),                        # end 0.30000000000000004
    (0.25, 0.05 - 1e-15, 0.1, [(0.25, 0.05 - 1e-15)]),        # end a hair short of 0.3
    (0.25, 0.05 + 1e-15, 0.1, [(0.25, 0.05 + 1e-15)]),        # end a hair past 0.3: no sliver
    (0.1 - 1e-13, 0.15, 0.1, [(0.1 - 1e-13, 0.1 + 1e-13), (0.2, 0.05 - 1e-13)]),  # no cut at 0.1
    (0.2, 0.6, 0.25, [(0.2, 0.05), (0.25, 0.25), (0.5, 0.25), (0.75, 0.05)]),
])
def test_segments_cut_at_slot_boundaries_without_slivers(start, step, slot, expected):
    pieces = integrator.segments(start, step, slot)
    assert len(pieces) == len(expected)
    for (a, length), (a_expected, length_expected) in zip(pieces, expected):
        assert (a, length) == pytest.approx((a_expected, length_expected), abs=1e-15)
    assert pieces[0][0] == start
    assert pieces[-1][0] + pieces[-1][1] == pytest.approx(start + step, abs=1e-15)


def test_segments_are_contiguous_and_each_lies_in_one_noise_slot():
    rng = random.Random(13)
    for _ in range(500):
        slot = rng.choice((0.1, 0.01, 0.37))
        start, step = rng.choice((rng.uniform(0, 600), rng.randrange(6000) * slot)), rng.uniform(1e-4, 1.0)
        pieces = integrator.segments(start, step, slot)
        for (a, length), (b, _) in zip(pieces, pieces[1:]):
            assert a + length == pytest.approx(b, abs=1e-12)
        for a, length in pieces:
            assert length > 1e-9 * slot  # no sliver
            k = plant.noise_slot_index(a, slot)
            assert plant.noise_slot_index(a + 0.999 * length, slot) == k
            assert (k + 1) * slot >= a + length - 1e-9 * slot


def test_integrate_state_lands_exactly_at_start_plus_step():
    # y' = cubic(t), pieces cut at noise slots, substeps of at most 0.03: exact if and only
    # if the pieces and substeps tile [start, start + step] exactly.
    for start, step, slot, max_step in ((0.0, 0.25, 0.1, 0.03), (0.3, 0.1, 0.1, 0.01),
                                        (1.234, 0.777, 0.1, 0.05), (5.0, 0.001, 0.1, 0.01)):
        got = integrator.integrate_state((quartic(start),), lambda a, n: quartic_rate, start, step, max_step, slot)
        assert got[0] == pytest.approx(quartic(start + step), rel=1e-13)


def test_integrate_state_uses_each_pieces_derivatives_and_fewest_equal_substeps():
    # [0.05, 0.25] in slots of 0.1 with the derivative k + 1 in slot k:
    # 1 * 0.05 + 2 * 0.1 + 3 * 0.05 = 0.4. Substeps <= 0.03: ceil(0.05/0.03) = 2,
    # ceil(0.1/0.03) = 4, 2 again: 8 RK4 steps, 32 evaluations, at equal spacing per piece.
    calls, times = [], []

    def derivatives_in_piece(piece_start, piece_length):
        calls.append((piece_start, piece_length))
        value = plant.noise_slot_index(piece_start, 0.1) + 1.0

        def f(t, state):
            times.append(t)
            return (value,)
        return f

    got = integrator.integrate_state((0.0,), derivatives_in_piece, 0.05, 0.2, 0.03, 0.1)
    assert got[0] == pytest.approx(0.4, rel=1e-14)
    assert [value for call in calls for value in call] == pytest.approx([0.05, 0.05, 0.1, 0.1, 0.2, 0.05], abs=1e-15)
    assert len(times) == 32
    assert times[::4] == pytest.approx([0.05, 0.075, 0.1, 0.125, 0.15, 0.175, 0.2, 0.225], abs=1e-15)
    # A piece that max_step divides is not given an extra substep by rounding:
    # 0.07 / 0.01 = 7.000000000000001 in floating point (ceil would give 8).
    for step, max_step, substeps in ((0.1, 0.01, 10), (0.07, 0.01, 7), (1.1, 0.1, 11)):
        times.clear()
        integrator.integrate_state((0.0,), derivatives_in_piece, 0.0, step, max_step, None)
        assert len(times) == 4 * substeps
