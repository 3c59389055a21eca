"""The bandwidth-matched backstepping gains against hand-worked values of the paper's gains."""

import pytest

from auv_core.parameters import BACKSTEPPING_GAINS, MODEL, SP_GAINS, defaults
from auv_cosim.baseline_gains import bandwidth_matched_backstepping_gains


def test_the_papers_sp_gains_give_the_hand_worked_baseline():
    # k_q = (50 + 500) / 80 = 6.875, k_r = (50 + 600) / 80 = 8.125, w = 1 / (0.003 * 80) = 4.1667
    gains = bandwidth_matched_backstepping_gains(defaults(MODEL), defaults(SP_GAINS))
    assert gains == pytest.approx({
        "depth_error_gain": 0.075, "cross_track_gain": 0.04, "pitch_tracking_gain": 0.4, "yaw_tracking_gain": 0.4,
        "pitch_rate_gain": 6.875, "yaw_rate_gain": 8.125,
        "pitch_integral_frequency": 1 / 0.24, "yaw_integral_frequency": 1 / 0.24}, rel=1e-14)
    assert set(gains) == {p.name for p in BACKSTEPPING_GAINS}


def test_each_baseline_gain_follows_its_sp_loop():
    sp = defaults(SP_GAINS)
    sp.k5, sp.k7, sp.lambda_r = 0.1, 900.0, 0.006
    gains = bandwidth_matched_backstepping_gains(defaults(MODEL), sp)
    assert gains["pitch_tracking_gain"] == pytest.approx(0.5)
    assert gains["pitch_rate_gain"] == pytest.approx(950 / 80)
    assert gains["yaw_integral_frequency"] == pytest.approx(1 / 0.48)
