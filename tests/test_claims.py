"""The pieces behind the claims table of docs/results.md against hand computations: the response time
and the actuator metrics (auv_cosim.metrics), the studies' pairing, crossing and thresholds
(auv_cosim.studies), the angle helpers and the verdict rules (auv_cosim.claims)."""

import math

import numpy as np
import pytest

from auv_cosim import claims, studies
from auv_cosim.metrics import actuator_metrics, response_time, saturation_time


# ------------------------------------------------------------------ metrics
@pytest.mark.parametrize("time_constant", [0.7, 2.5, 13.0])
def test_response_time_of_a_first_order_decay_is_its_time_constant(time_constant):
    step = time_constant / 1000
    time = np.arange(0.0, 40 * time_constant + step / 2, step)
    values = 1.5 - 3.0 * np.exp(-time / time_constant)  # from -1.5 towards 1.5
    # final value: the mean over [30 T, 40 T], 1.5 within 3 e^-30; its largest distance 3
    assert response_time(time, values, 30 * time_constant) == pytest.approx(time_constant, abs=step)


def test_response_time_counts_the_last_excursion_and_is_none_when_still_outside():
    time = np.arange(8.0)
    values = np.array([0.0, 10.0, 1.0, 5.0, 1.0, 0.0, 0.0, 0.0])  # final 0, largest 10
    assert response_time(time, values, 5.0) == 4.0          # 5 > 10/e = 3.68 at t = 3
    assert response_time(time, values, 5.0, fraction=0.6) == 2.0
    # final value 0 (the mean from t = 6 on), the last sample 10 away of a largest 10: never
    assert response_time(time, np.array([0.0, 0, 0, 0, 0, 0, -10.0, 10.0]), 6.0) is None


def test_saturation_time_sums_the_intervals_that_start_at_the_limit():
    time = np.array([0.0, 1.0, 2.0, 3.5, 4.0, 6.0])
    applied = np.array([0.0, 13.0, -13.0, 12.0, 13.0 * (1 - 1e-12), 13.0])
    # [1, 2), [2, 3.5) and [4, 6) start at +/- 13 (the last within the tolerance)
    assert saturation_time(time, applied, 13.0) == pytest.approx(1.0 + 1.5 + 2.0)
    found = actuator_metrics(time, [5.0, -6590.0, 20.0, 0.0, 1.0, 2.0], applied, 13.0)
    assert found["saturation_share"] == pytest.approx(4.5 / 6.0)
    assert found["max_command"] == 6590.0 and found["command_to_limit"] == pytest.approx(6590.0 / 13.0)


# ------------------------------------------------------------------ studies
def test_crossing_interpolates_in_log_of_the_hold_time():
    # from 2 at 0.1 s to 0.5 at 1 s: 1 is two thirds of the way in log, at 10^(-1/3) s
    assert studies.crossing([0.1, 1.0], [2.0, 0.5]) == pytest.approx(10 ** (-1 / 3))
    assert studies.crossing([0.01, 0.1, 1.0], [3.0, 2.0, 1.0]) == pytest.approx(1.0)
    assert studies.crossing([0.01, 0.1], [3.0, 2.0]) is None
    assert studies.crossing([0.5, 1.0], [1.0, 0.8]) == 0.5
    assert studies.crossing([0.2, 0.4], [0.8, 1.6]) == pytest.approx(0.2 * 2 ** (0.2 / 0.8))


def noise_row(slot, seed, total_variation, distribution=None, status="ok"):
    row = {"plant.noise_slot": slot, "plant.noise_seed": seed, "status": status,
           "total_variation_tau_q": None if status != "ok" else total_variation}
    if distribution is not None:
        row["plant.noise_distribution"] = distribution
    return row


def test_paired_ratios_pair_the_same_noise_and_drop_unfinished_runs():
    sp = [noise_row(0.1, 1, 30.0), noise_row(0.1, 2, 24.0), noise_row(1.0, 1, 8.0), noise_row(1.0, 2, 1.0, status="diverged")]
    backstepping = [noise_row(0.1, 2, 12.0), noise_row(0.1, 1, 10.0), noise_row(1.0, 1, 10.0), noise_row(1.0, 2, 10.0)]
    ratios = studies.paired_ratios(sp, backstepping, "total_variation_tau_q")
    # a study that does not vary the distribution has the table's, uniform (1)
    assert ratios == {(0.1, 1, 1): 3.0, (0.1, 1, 2): 2.0, (1.0, 1, 1): 0.8}
    summary = studies.ratio_summary(ratios)
    assert list(summary) == ["uniform"]
    assert summary["uniform"]["holds"] == [0.1, 1.0]
    assert summary["uniform"]["median"] == [2.5, 0.8] and summary["uniform"]["runs"] == [2, 1]
    assert summary["uniform"]["min"] == [2.0, 0.8] and summary["uniform"]["max"] == [3.0, 0.8]
    # 2.5 -> 0.8 over a decade: 1 at 10^(-1 + 1.5 / 1.7) s
    assert summary["uniform"]["flip"] == pytest.approx(10 ** (-1 + 1.5 / 1.7))


def test_ratio_summary_keeps_the_distributions_apart():
    sp = [noise_row(0.1, 1, 3.0, 1), noise_row(0.1, 1, 5.0, 2)]
    backstepping = [noise_row(0.1, 1, 1.0, 1), noise_row(0.1, 1, 1.0, 2)]
    summary = studies.ratio_summary(studies.paired_ratios(sp, backstepping, "total_variation_tau_q"))
    assert summary["uniform"]["median"] == [3.0] and summary["Gaussian"]["median"] == [5.0]


def rate_grid(converges):
    return [{"plant.max_pitch_torque_rate": p, "plant.max_yaw_torque_rate": y,
             "status": "ok" if converges(p, y) is not None else "left_region",
             "converged": bool(converges(p, y))} for p in (26.0, 40.0, 80.0) for y in (26.0, 40.0, 80.0)]


def test_convergence_thresholds_on_a_rate_grid():
    # converges when the yaw rate is at least 40; at yaw 26 it leaves the region if pitch is 26
    found = studies.convergence_thresholds(rate_grid(lambda p, y: y >= 40 if (p, y) != (26.0, 26.0) else None))
    assert found["both"] == 40.0
    assert found["yaw_at_fastest_pitch"] == 40.0 and found["pitch_at_fastest_yaw"] == 26.0
    assert found["outcomes"] == {"converged": 6, "not converged": 2, "left_region": 1}
    # a hole at (80, 80) means no value qualifies on the diagonal
    found = studies.convergence_thresholds(rate_grid(lambda p, y: (p, y) != (80.0, 80.0)))
    assert found["both"] is None and found["yaw_at_fastest_pitch"] is None


# ------------------------------------------------------------------ claims
class Samples(dict):
    """An AuvRun-like mapping of output names to arrays."""


def test_angle_helpers_are_the_sideslip_and_heave_angle_by_hand():
    run = Samples(u=np.array([1.0, 1.0]), v=np.array([0.05, -0.02]), w=np.array([0.1, 0.0]),
                  theta=np.array([0.2, -0.05]))
    alpha, beta_h = claims.angle_helpers(run)
    assert alpha == pytest.approx([math.atan(0.1), 0.0])
    forward = [math.sqrt(1.01) * math.cos(0.2 - math.atan(0.1)), math.cos(-0.05)]
    assert beta_h == pytest.approx([math.atan(0.05 / forward[0]), math.atan(-0.02 / forward[1])])


def steady(mean, max_abs, std):
    return {"mean": mean, "max_abs": max_abs, "std": std}


def measured_case(**changes):
    """A hand-made ``measured`` of two controllers, as reproduce_paper assembles it (the SP
    controller's numbers like the paper run's)."""
    def controller(total_variation, quiet_variation):
        paper = {
            "metrics": {"max_e_v": 6e-4, "max_e_h": 2e-3, "rms_e_v": 3e-4, "rms_e_h": 6e-4, "settling_time": 108.8,
                        "rms_disturbance_estimate_error_q": 0.54, "rms_disturbance_estimate_error_r": 0.53,
                        "total_variation_tau_q": total_variation[0], "total_variation_tau_r": total_variation[1]},
            "steady": {"e_v": steady(1e-4, 6e-4, 3e-4), "e_h": steady(7e-5, 2e-3, 6e-4),
                       "theta_e": steady(0.0, 3e-4, 1e-4), "psi_e": steady(-0.0235, 0.0237, 8e-5),
                       "beta_h": steady(0.0235, 0.0236, 6e-5), "v": steady(0.0235, 0.0236, 6e-5),
                       "w": steady(0.0, 2e-4, 6e-5), "q": steady(0.0, 1.3e-3, 4e-4), "r": steady(-0.0333, 0.0344, 4e-4)},
            "response_time": {"v": 4.0, "w": 4.0, "q": 2.6, "r": 2.3, "theta_e": 17.5, "psi_e": 31.2, "e_v": 14.2,
                              "e_h": 27.7, "theta_e_to_target": 2.6, "psi_e_to_target": 2.4},
            "extremes": {"e_v": 10.03, "e_h": 10.0, "v": 0.044, "w": 0.153, "min_abs_cos_theta": 0.744},
            "disturbance_rms": {"q": 1.9, "r": 1.9},
        }
        quiet = {"metrics": {**paper["metrics"], "rms_disturbance_estimate_error_q": 0.01,
                             "rms_disturbance_estimate_error_r": 0.02, "total_variation_tau_q": quiet_variation[0],
                             "total_variation_tau_r": quiet_variation[1]},
                 "disturbance_rms": {"q": 1.6, "r": 1.6}}
        return {"paper": paper, "no_noise": quiet, "perturbed": {"metrics": dict(paper["metrics"])}}
    measured = {
        "transient": 200.0, "band": 0.1, "turn_rate": 1 / 30,
        "noise": {"rms": 1 / math.sqrt(3), "label": "uniform, held 0.1 s", "slot": 0.1, "distribution": "uniform"},
        "controllers": {"SP": controller((2695.0, 2811.0), (207.0, 190.0)),
                        "backstepping": controller((1135.0, 968.0), (238.0, 230.0))},
        "noise_study": {"tau_q": {"uniform": {"flip": 0.46}}, "tau_r": {"uniform": {"flip": 0.61}}},
        "robustness": {
            "draws": {label: {"runs": 200, "in_band": 200, "median": 0.02, "max": 0.04, "not_finished": 0}
                      for label in ("SP", "backstepping")},
            "cases": {"sway and heave damping x 0.5": {"SP": 0.05, "backstepping": 0.004}}},
    }
    for path, value in changes.items():
        target = measured
        *keys, last = path.split("__")
        for key in keys:
            target = target[key]
        target[last] = value
    return measured


def verdicts(measured):
    return [claim.verdict for claim in claims.paper_claims(measured)]


def test_the_paper_runs_numbers_give_the_verdicts_the_rules_say():
    found = verdicts(measured_case())
    assert found[0] == "holds"                                            # Fig. 5
    assert found[1].startswith("holds only with psi_e's neighbourhood centred on the sideslip -beta_h (-23.5 mrad)")
    assert found[2].startswith("holds only for w and q: v and r settle at the helix's steady turn (v = 0.0235 m/s, "
                               "r = -0.0333 rad/s; u / R = 0.0333 rad/s)")
    assert found[3] == "holds"                                            # 4.0 s before 14.2 s
    assert found[4].startswith("does not hold as the paper states it: the angle errors themselves decay with")
    # 0.02 / 1.6 = 1.25 % < 5 %; 0.54 against 0.577 (1 - 0.54 sqrt(3) = 6.5 %)
    assert found[5] == ("holds for the disturbance's slow part (1.2 % without the noise); with the noise the error, "
                        "0.54 N m, is 6.5 % below the 0.577 N m of an estimate that ignores the noise entirely: the "
                        "noise itself is hardly estimated")
    assert found[6] == "holds"                                            # the same settling time
    assert found[7] == ("holds only when the noise is held for at least 0.46 s (tau_q) and 0.61 s (tau_r) or is "
                        "absent: held 0.1 s, the SP torques vary 2.4 x and 2.9 x as much")
    assert found[8] == "holds"


@pytest.mark.parametrize("changes, number, verdict", [
    ({"robustness__cases__sway and heave damping x 0.5__SP": 0.135}, 0,
     "holds with the controller's model exact and in 200 of 200 draws of independent +/-20 % coefficient errors; "
     "not with sway and heave damping x 0.5 (135 mm): the ESO rejects only what enters the pitch and yaw equations"),
    ({"robustness__draws__SP__in_band": 190}, 0,
     "holds with the controller's model exact and in 190 of 200 draws of independent +/-20 % coefficient errors: "
     "the ESO rejects only what enters the pitch and yaw equations"),
    ({"robustness__cases__sway and heave damping x 0.5__SP": None}, 0,
     "holds with the controller's model exact and in 200 of 200 draws of independent +/-20 % coefficient errors; "
     "not with sway and heave damping x 0.5 (not finished): the ESO rejects only what enters the pitch and yaw "
     "equations"),
    ({"controllers__SP__paper__metrics__max_e_v": 0.11}, 0, "does not hold"),
    ({"controllers__SP__paper__response_time__r": None}, 3, "does not hold"),       # never settles
    ({"controllers__SP__paper__response_time__theta_e": 10.0,
      "controllers__SP__paper__response_time__psi_e": 20.0}, 4, "holds"),
    ({"controllers__SP__paper__response_time__theta_e_to_target": 15.0}, 4, "does not hold"),
    ({"controllers__SP__paper__metrics__rms_disturbance_estimate_error_q": 0.6}, 5,
     "holds only for the disturbance's slow part: with the noise the error exceeds the noise's own RMS (0.577 N m)"),
    ({"controllers__SP__no_noise__metrics__rms_disturbance_estimate_error_r": 0.1}, 5, "does not hold"),
    ({"controllers__SP__paper__metrics__settling_time": 125.0}, 6, "does not hold"),  # 16 % later
    ({"controllers__SP__paper__metrics__settling_time": None}, 6, "does not hold"),
    ({"controllers__SP__paper__metrics__total_variation_tau_q": 1000.0,
      "controllers__SP__paper__metrics__total_variation_tau_r": 900.0}, 7, "holds"),
    ({"noise_study__tau_r__uniform__flip": None}, 7, "holds only without the noise"),
    ({"controllers__SP__no_noise__metrics__total_variation_tau_r": 231.0}, 7, "does not hold"),
    ({"controllers__SP__paper__extremes__w": 0.2}, 8, "does not hold: |w| = 0.2"),
    ({"controllers__backstepping__paper__extremes__min_abs_cos_theta": 0.49}, 8,
     "holds (backstepping leaves them: |cos theta| = 0.49)"),
])
def test_each_rule_turns_on_its_threshold(changes, number, verdict):
    assert verdicts(measured_case(**changes))[number] == verdict


def test_steady_error_distribution_counts_the_band_and_interpolates_its_quantiles():
    rows = [{"status": "ok", "max_e_v": 0.001, "max_e_h": e} for e in (0.01, 0.03, 0.02, 0.2)]
    rows.append({"status": "left_region", "max_e_v": None, "max_e_h": None})
    found = studies.steady_error_distribution(rows, 0.1)
    assert (found["runs"], found["not_finished"], found["in_band"]) == (5, 1, 3)
    # sorted 0.01, 0.02, 0.03, 0.2: median halfway between 0.02 and 0.03; p90 at 2.7 of 3
    assert found["median"] == pytest.approx(0.025) and found["max"] == 0.2
    assert found["p90"] == pytest.approx(0.03 + 0.7 * 0.17)


def test_every_claim_shows_both_controllers_a_metric_and_where_in_the_paper():
    found = claims.paper_claims(measured_case())
    assert len(found) == 9
    for claim in found:
        assert set(claim.values) == {"SP", "backstepping"} and claim.metric and claim.source and claim.quote
