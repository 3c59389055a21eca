"""The paper's gain conditions (auv_cosim.gain_conditions) against hand-worked values and the
matrices they come from."""

import math

import numpy as np
import pytest

from auv_cosim.gain_conditions import PAPER_BOUNDS, path_speed_bounds, sp_gain_conditions, weight_interval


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
    paper = sp_gain_conditions(0.075, 0.04, 0.4, 0.4, 0.0, 0.0, 1.0, -10.0, -10.0)
    assert (paper.initial_depth_angle, paper.initial_cross_track_angle) == pytest.approx((0.75, 0.4))
    assert paper.quarter_turn_at_start and paper.quarter_turn_over_the_bounds  # 0.075 * 20 = 1.5 < 1.571
    assert paper.conditions_50_51
    assert paper.weights[0] >= max(paper.depth_weights[0], paper.cross_track_weights[0])
    steep = sp_gain_conditions(0.3, 0.04, 0.4, 0.4, 0.0, 0.0, 1.0, -10.0, -10.0)
    assert steep.initial_depth_angle == pytest.approx(3.0) and not steep.quarter_turn_at_start
    # k1 = 0.15: within pi/2 at the start (1.5), not over the bounds' 20 m (3.0)
    twice = sp_gain_conditions(0.15, 0.04, 0.4, 0.4, 0.0, 0.0, 1.0, -10.0, -10.0)
    assert twice.quarter_turn_at_start and not twice.quarter_turn_over_the_bounds
