"""The SP controller's stability conditions on its gains, as the paper's analysis states
them (docs/model.md#the-papers-gain-conditions), evaluated for given gains and bounds.

The composite Lyapunov function [47], V = (1 - eta_1) [(1 - eta_2) V_2 + eta_2 W_2] + eta_1 W_1,
decreases if the matrices of [49] are positive definite for some weights eta_1, eta_2 in
(0, 1): conditions [50]-[53]. Two of them are computed here, [50] and [51], the 2 x 2
matrices A_1 (depth channel: e_v against the pitch error's distance to its target) and A_2
(cross-track channel):

    A_1 = [[ (1 - eta_2) alpha_11,               -((1 - eta_2) beta_11 + eta_2 beta_12) / 2 ],
           [ -((1 - eta_2) beta_11 + eta_2 beta_12) / 2,   eta_2 (alpha_21 - beta_13)       ]]

with the constants of the paper's Appendix A: alpha_11 = 2 k1 U_1,min / pi (the decay of
e_v' = -U_1 sin(k1 e_v) [29], from sin(x) / x >= 2 / pi on |x| <= pi/2, which is where the
requirement |k1 e_v| < pi/2 enters), alpha_21 = k3 + k5 (the decay of the pitch error to its
target), beta_11 = U_1,max, beta_12 = k1^2 U_1,max, beta_13 = k1 U_1,max; A_2 the same with
k2, k4 + k6 and U_2. The time scales are those of the gains themselves (the paper's small
parameters folded into k3 ... k6): the conditions read in the original time t. [52] and [53]
(the fast layer's matrices Pi_1, Pi_2) are not evaluated: their constants depend on
Appendix A's fast-layer functions, which the paper's text gives only in part.

U_1 and U_2 are bounded by the paper's section-5 bounds through [5]: U_1 = sqrt(U_v^2 +
(zdot_p / cos(theta - alpha))^2) and U_2 = sqrt(U_v^2 cos^2(theta - alpha) + v^2), with
U_v = sqrt(u^2 + w^2).
"""

import math
from dataclasses import dataclass

#: The paper's section-5 bounds of its analysis (docs/model.md#gains-and-region-of-validity).
PAPER_BOUNDS = {"e_v": 20.0, "e_h": 30.0, "v": 0.2, "w": 0.2, "zdot_p": 0.5, "cos_theta_alpha": 0.5}


def path_speed_bounds(u, bounds=PAPER_BOUNDS):
    """(U_1 min, U_1 max, U_2 min, U_2 max) in m/s over the bounds, from [5]."""
    speed_min, speed_max = u, math.hypot(u, bounds["w"])
    cos_min = bounds["cos_theta_alpha"]
    return (speed_min, math.hypot(speed_max, bounds["zdot_p"] / cos_min),
            speed_min * cos_min, math.hypot(speed_max, bounds["v"]))


def weight_interval(alpha_slow, alpha_fast, beta_1, beta_2, beta_3):
    """The weights eta in (0, 1) for which the 2 x 2 matrix of [50] / [51] has a positive
    determinant, 4 (1 - eta) eta alpha_slow (alpha_fast - beta_3) > ((1 - eta) beta_1 + eta beta_2)^2:
    (low, high), or None if there is none."""
    a = alpha_slow * (alpha_fast - beta_3)
    if a <= 0.0:
        return None
    # the determinant times 4 as c2 eta^2 + c1 eta + c0, c2 < 0: positive between its roots
    c2 = -(4.0 * a + (beta_2 - beta_1) ** 2)
    c1 = 4.0 * a - 2.0 * beta_1 * (beta_2 - beta_1)
    c0 = -beta_1 ** 2
    discriminant = c1 * c1 - 4.0 * c2 * c0
    if discriminant <= 0.0:
        return None
    roots = sorted(((-c1 + sign * math.sqrt(discriminant)) / (2.0 * c2)) for sign in (1.0, -1.0))
    low, high = max(roots[0], 0.0), min(roots[1], 1.0)
    return (low, high) if low < high else None


@dataclass(frozen=True)
class GainConditions:
    """What the paper's conditions say of one set of gains. ``initial_*``: |k e| at the
    initial errors; ``region_*``: the largest |k e| over the bounds; ``depth_weights``,
    ``cross_track_weights``: the eta_2 intervals of [50], [51]; ``weights``: the eta_2 both
    hold for (None: no common weight, so [50]-[51] fail)."""
    initial_depth_angle: float
    initial_cross_track_angle: float
    region_depth_angle: float
    region_cross_track_angle: float
    depth_weights: tuple
    cross_track_weights: tuple
    weights: tuple

    @property
    def quarter_turn_at_start(self):
        """|k1 e_v| < pi/2 and |k2 e_h| < pi/2 at the initial errors."""
        return max(self.initial_depth_angle, self.initial_cross_track_angle) < math.pi / 2

    @property
    def quarter_turn_over_the_bounds(self):
        return max(self.region_depth_angle, self.region_cross_track_angle) < math.pi / 2

    @property
    def conditions_50_51(self):
        return self.weights is not None

    def record(self):
        return {"initial_depth_angle": self.initial_depth_angle,
                "initial_cross_track_angle": self.initial_cross_track_angle,
                "region_depth_angle": self.region_depth_angle,
                "region_cross_track_angle": self.region_cross_track_angle,
                "depth_weights": self.depth_weights, "cross_track_weights": self.cross_track_weights,
                "weights": self.weights, "quarter_turn_at_start": self.quarter_turn_at_start,
                "quarter_turn_over_the_bounds": self.quarter_turn_over_the_bounds,
                "conditions_50_51": self.conditions_50_51}


def sp_gain_conditions(k1, k2, k3, k4, k5, k6, u, initial_e_v, initial_e_h, bounds=PAPER_BOUNDS):
    """The paper's conditions on the SP controller's gains (rad/m, 1/s) at surge speed ``u``
    (m/s), from the initial errors (m), over ``bounds``: |k1 e_v| < pi/2, |k2 e_h| < pi/2
    [29] and [50], [51] of the composite Lyapunov function [47]-[49]."""
    u1_min, u1_max, u2_min, u2_max = path_speed_bounds(u, bounds)
    depth = weight_interval(2.0 * k1 * u1_min / math.pi, k3 + k5, u1_max, k1 * k1 * u1_max, k1 * u1_max)
    cross = weight_interval(2.0 * k2 * u2_min / math.pi, k4 + k6, u2_max, k2 * k2 * u2_max, k2 * u2_max)
    both = None
    if depth is not None and cross is not None:
        low, high = max(depth[0], cross[0]), min(depth[1], cross[1])
        both = (low, high) if low < high else None
    return GainConditions(abs(k1 * initial_e_v), abs(k2 * initial_e_h), k1 * bounds["e_v"], k2 * bounds["e_h"],
                          depth, cross, both)
