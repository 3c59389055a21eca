"""The paper's gain conditions (auv_cosim.gain_conditions) against hand-worked values and the
matrices they come from."""

import math

import numpy as np
import pytest

from auv_core.parameters import MODEL, defaults
from auv_cosim.gain_conditions import (PAPER_BOUNDS, PAPER_SPEEDS, fast_layer, fast_weight_interval, path_speed_bounds,
                                       slow_matrix, sp_gain_conditions, weight_interval)

#: The paper's vehicle with its k7 = 500, k9 = 600 N m s/rad at u = 1 m/s.
FAST = fast_layer(defaults(MODEL), 500.0, 600.0, 1.0)


def test_path_speed_bounds_from_the_section_5_bounds():
    # U_1 >= U_v >= u = 1; U_1 <= sqrt(1 + 0.2^2 + (0.5 / 0.5)^2) = sqrt(2.04)
    # U_2 >= u cos = 0.5;   U_2 <= sqrt(1 + 0.2^2 + 0.2^2) = sqrt(1.08)
    assert path_speed_bounds(1.0, PAPER_BOUNDS) == pytest.approx((1.0, math.sqrt(2.04), 0.5, math.sqrt(1.08)),
                                                                 rel=1e-15)


def test_weight_interval_of_a_symmetric_matrix_by_hand():
    # alpha_slow = alpha_fast = 1, beta_3 = 0, beta_1 = beta_2 = 0.6: 4 eta (1 - eta) > 0.36,
    # eta in ((1 - 0.8) / 2, (1 + 0.8) / 2) = (0.1, 0.9)
    assert weight_interval(1.0, 1.0, 0.6, 0.6, 0.0) == pytest.approx((0.1, 0.9), rel=1e-12)
    # beta = 1: 4 eta (1 - eta) <= 1 everywhere, touching at 1/2 only
    assert weight_interval(1.0, 1.0, 1.0, 1.0, 0.0) is None
    # alpha_fast <= beta_3: the lower right entry is not positive, no weight
    assert weight_interval(1.0, 0.1, 0.1, 0.1, 0.2) is None


def matrix(alpha_slow, alpha_fast, beta_1, beta_2, beta_3, eta):
    off = -0.5 * ((1 - eta) * beta_1 + eta * beta_2)
    return np.array([[(1 - eta) * alpha_slow, off], [off, eta * (alpha_fast - beta_3)]])


def test_weight_interval_is_where_the_matrix_is_positive_definite():
    constants = (0.0477, 0.4, 1.43, 0.008, 0.107)
    low, high = weight_interval(*constants)
    for eta in np.linspace(0.0005, 0.9995, 2000):
        definite = bool(np.all(np.linalg.eigvalsh(matrix(*constants, eta)) > 0))
        if abs(eta - low) > 1e-6 and abs(eta - high) > 1e-6:
            assert definite == (low < eta < high), eta


def test_the_papers_gains_meet_the_conditions_and_four_times_its_k1_fails_the_quarter_turn():
    paper = sp_gain_conditions(0.075, 0.04, 0.4, 0.4, 0.0, 0.0, 1.0, -10.0, -10.0, FAST)
    assert (paper.initial_depth_angle, paper.initial_cross_track_angle) == pytest.approx((0.75, 0.4))
    assert paper.quarter_turn_at_start and paper.quarter_turn_over_the_bounds  # 0.075 * 20 = 1.5 < 1.571
    assert paper.conditions_50_51
    assert paper.weights[0] >= max(paper.depth_weights[0], paper.cross_track_weights[0])
    steep = sp_gain_conditions(0.3, 0.04, 0.4, 0.4, 0.0, 0.0, 1.0, -10.0, -10.0, FAST)
    assert steep.initial_depth_angle == pytest.approx(3.0) and not steep.quarter_turn_at_start
    # k1 = 0.15: within pi/2 at the start (1.5), not over the bounds' 20 m (3.0)
    twice = sp_gain_conditions(0.15, 0.04, 0.4, 0.4, 0.0, 0.0, 1.0, -10.0, -10.0, FAST)
    assert twice.quarter_turn_at_start and not twice.quarter_turn_over_the_bounds


def test_fast_layer_constants_by_hand():
    # s_q = sqrt((50 + 500) / 80), s_r = sqrt((50 + 600) / 80); A = 215 / (300 sqrt(300 / 265)) + 1 / s_q
    assert (FAST.pitch_scale, FAST.yaw_scale) == pytest.approx((math.sqrt(6.875), math.sqrt(8.125)), rel=1e-15)
    heave = 215.0 / (300.0 * math.sqrt(300.0 / 265.0))
    assert FAST.depth_coupling == pytest.approx(heave + 1 / math.sqrt(6.875), rel=1e-15)
    assert FAST.cross_track_coupling == pytest.approx(heave + 1 / math.sqrt(8.125), rel=1e-15)


def fast_matrix(slow, b_1, b_2, b_3, eta_1):
    c = -0.5 * ((1 - eta_1) * np.array(b_1) + eta_1 * np.array(b_2))
    matrix = np.zeros((3, 3))
    matrix[:2, :2] = (1 - eta_1) * np.array(slow)
    matrix[:2, 2] = matrix[2, :2] = c
    matrix[2, 2] = eta_1 * (1.0 - b_3)
    return matrix


@pytest.mark.parametrize("constants, b", [
    # the paper's depth channel over its printed speeds (U_1 in 1 .. 1.12 m/s), and with k1 = 0.02
    ((0.15 / math.pi, 0.4, 1.12, 0.0063, 0.084), ((0.0, 0.3814), (0.00266, 0.2042), 0.161)),
    ((0.04 / math.pi, 0.4, 1.12, 0.000448, 0.0224), ((0.0, 0.3814), (0.000189, 0.178), 0.161))])
def test_fast_weight_interval_is_where_the_3x3_matrix_is_positive_definite(constants, b):
    low, high = weight_interval(*constants)
    found = 0
    for eta_2 in np.linspace(low, high, 40)[1:-1]:
        slow = slow_matrix(eta_2, *constants)
        b_1 = (b[0][0], eta_2 * b[0][1])
        interval = fast_weight_interval(slow, b_1, b[1], b[2])
        for eta_1 in np.linspace(0.0005, 0.9995, 800):
            definite = bool(np.all(np.linalg.eigvalsh(fast_matrix(slow, b_1, b[1], b[2], eta_1)) > 0))
            if interval is None:
                assert not definite, (eta_2, eta_1)
            elif abs(eta_1 - interval[0]) > 1e-6 and abs(eta_1 - interval[1]) > 1e-6:
                assert definite == (interval[0] < eta_1 < interval[1]), (eta_2, eta_1)
                found += definite
    assert found  # the cases are not all empty


def test_the_papers_gains_fail_52_53_over_the_bounds_speeds_and_meet_them_over_the_papers_printed_speeds():
    over_bounds = sp_gain_conditions(0.075, 0.04, 0.4, 0.4, 0.0, 0.0, 1.0, -10.0, -10.0, FAST)
    assert over_bounds.conditions_50_51 and not over_bounds.conditions_50_53
    printed = sp_gain_conditions(0.075, 0.04, 0.4, 0.4, 0.0, 0.0, 1.0, -10.0, -10.0, FAST, speeds=PAPER_SPEEDS)
    assert printed.conditions_50_53
    # the pair found makes both 3 x 3 matrices positive definite (numpy's eigenvalues, not the Schur test)
    eta_1, eta_2 = printed.fast_example
    u1_min, u1_max, u2_min, u2_max = PAPER_SPEEDS
    for k, angle, speed_min, speed_max, scale, coupling, cos_min in (
            (0.075, 0.4, u1_min, u1_max, FAST.pitch_scale, FAST.depth_coupling, 1.0),
            (0.04, 0.4, u2_min, u2_max, FAST.yaw_scale, FAST.cross_track_coupling, PAPER_BOUNDS["cos_theta"])):
        slow = slow_matrix(eta_2, 2 * k * speed_min / math.pi, angle, speed_max, k * k * speed_max, k * speed_max)
        matrix = fast_matrix(slow, (0.0, eta_2 / (cos_min * scale)),
                             (angle * coupling * k * k * speed_max, angle * coupling * (k * speed_max + angle)),
                             angle * coupling / scale, eta_1)
        assert np.all(np.linalg.eigvalsh(matrix) > 0)
    # a smaller k1 meets them over the bounds' speeds too
    assert sp_gain_conditions(0.0375, 0.04, 0.4, 0.4, 0.0, 0.0, 1.0, -10.0, -10.0, FAST).conditions_50_53
