"""The bandwidth-matched backstepping gains against hand-worked values of the paper's gains, and
the defaults of the one parameter table being the criterion's."""

import pytest

from auv_core.baseline_gains import bandwidth_matched_backstepping_gains
from auv_core.parameters import BACKSTEPPING_GAINS, BACKSTEPPING_MATCHED_CONVERGENCE, MODEL, SP_GAINS, defaults

#: Worked by hand from the paper's section 5 (m55 = m66 = 80 kg m^2, M_q = N_r = -50 kg m^2/s,
#: k1 = 0.075, k2 = 0.04, k3 = k4 = 0.4, k5 = k6 = 0, k7 = 500, k9 = 600, lambda = 0.003):
#: k_q = (50 + 500) / 80 = 6.875, k_r = (50 + 600) / 80 = 8.125, w = 1 / (0.003 * 80) = 4.1667.
HAND_WORKED = {"depth_error_gain": 0.075, "cross_track_gain": 0.04, "pitch_tracking_gain": 0.4,
               "yaw_tracking_gain": 0.4, "pitch_rate_gain": 6.875, "yaw_rate_gain": 8.125,
               "pitch_integral_frequency": 1 / 0.24, "yaw_integral_frequency": 1 / 0.24}


def test_the_papers_sp_gains_give_the_hand_worked_baseline():
    gains = bandwidth_matched_backstepping_gains(defaults(MODEL), defaults(SP_GAINS))
    assert gains == pytest.approx(HAND_WORKED, rel=1e-14)
    assert set(gains) == {p.name for p in BACKSTEPPING_GAINS}


def test_the_backstepping_defaults_are_the_criterions_baseline_not_the_hand_tuning():
    shipped = vars(defaults(BACKSTEPPING_GAINS))
    assert shipped == pytest.approx(HAND_WORKED, rel=1e-14)
    # the hand tuning is a named set of every gain, and differs from the criterion's where it was tuned
    assert set(BACKSTEPPING_MATCHED_CONVERGENCE) == set(shipped)
    assert {name for name in shipped if BACKSTEPPING_MATCHED_CONVERGENCE[name] != pytest.approx(shipped[name])} == {
        "depth_error_gain", "cross_track_gain", "pitch_rate_gain", "yaw_rate_gain",
        "pitch_integral_frequency", "yaw_integral_frequency"}


def test_each_baseline_gain_follows_its_sp_loop():
    sp = defaults(SP_GAINS)
    sp.k5, sp.k7, sp.lambda_r = 0.1, 900.0, 0.006
    gains = bandwidth_matched_backstepping_gains(defaults(MODEL), sp)
    assert gains["pitch_tracking_gain"] == pytest.approx(0.5)
    assert gains["pitch_rate_gain"] == pytest.approx(950 / 80)
    assert gains["yaw_integral_frequency"] == pytest.approx(1 / 0.48)
