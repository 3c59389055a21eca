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
parameters folded into k3 ... k6): the conditions read in the original time t.

[52] and [53] are the 3 x 3 matrices Pi_1 (depth) and Pi_2 (cross-track) that add the fast
layer (the velocity errors of W_1 [43]) to A_1 and A_2:

    Pi_1 = [ (1 - eta_1) A_1                              -((1 - eta_1) b_11 + eta_1 b_12) / 2 ]
           [ -((1 - eta_1) b_11 + eta_1 b_12)^T / 2        eta_1 (a_21 - b_13)                 ]

with Appendix A's constants, re-derived here in the original time: W_1' = -(phi_21^2 +
phi_22^2) along [42] with phi_21^2 = d33 w~^2 / m33 + (d55 + k7) q~^2 / m55 at the smallest
dampings (those at rest, -Z_w, -M_q), so a_21 = a_22 = 1; b_11 = [0, eta_2 / s_q] (the rate
error q~ in theta_e' = q - q_p, |q~| <= phi_21 / s_q, s_q = sqrt((|M_q| + k7) / m55));
b_12 = (k3 + k5) A [k1^2 U_1,max, k1 U_1,max + k3 + k5] and b_13 = (k3 + k5) A / s_q (the
moving quasi-steady states q_bar, w_bar [41] along the slow flow, A = m11 u / (|Z_w|
sqrt(|Z_w| / m33)) + 1 / s_q bounding |m11 u w~ / d33 + q~| by A phi_21); Pi_2 the same with
k2, k4 + k6, U_2, s_r = sqrt((|N_r| + k9) / m66), B = m11 u / (|Y_v| sqrt(|Y_v| / m22)) +
1 / s_r and b_21 = [0, eta_2 / (|cos theta|_min s_r)]. Pi_1 and Pi_2 positive definite for one
pair (eta_1, eta_2) is [50]-[53] together ([50], [51] are their upper left blocks).

U_1 and U_2 are bounded by the paper's section-5 bounds through [5]: U_1 = sqrt(U_v^2 +
(zdot_p / cos(theta - alpha))^2) and U_2 = sqrt(U_v^2 cos^2(theta - alpha) + v^2), with
U_v = sqrt(u^2 + w^2).
"""

import math
from dataclasses import dataclass

#: The paper's section-5 bounds of its analysis (docs/model.md#gains-and-region-of-validity).
PAPER_BOUNDS = {"e_v": 20.0, "e_h": 30.0, "v": 0.2, "w": 0.2, "zdot_p": 0.5, "cos_theta_alpha": 0.5,
                "cos_theta": 0.5}


#: The ranges of U_1, U_2 the paper's section 5 prints for its bounds, 1 < U_1 < 1.12 and
#: 0.5 < U_2 < 1.04 m/s: narrower than [5] gives over the same bounds (path_speed_bounds), whose
#: U_1 takes the path's descent zdot_p over cos(theta - alpha) >= 0.5.
PAPER_SPEEDS = (1.0, 1.12, 0.5, 1.04)


def path_speed_bounds(u, bounds=PAPER_BOUNDS):
    """(U_1 min, U_1 max, U_2 min, U_2 max) in m/s over the bounds, from [5]."""
    speed_min, speed_max = u, math.hypot(u, bounds["w"])
    cos_min = bounds["cos_theta_alpha"]
    return (speed_min, math.hypot(speed_max, bounds["zdot_p"] / cos_min),
            speed_min * cos_min, math.hypot(speed_max, bounds["v"]))


def positive_between_roots(c2, c1, c0):
    """Where c2 eta^2 + c1 eta + c0 > 0 on (0, 1), for c2 < 0: (low, high), or None."""
    discriminant = c1 * c1 - 4.0 * c2 * c0
    if discriminant <= 0.0:
        return None
    roots = sorted(((-c1 + sign * math.sqrt(discriminant)) / (2.0 * c2)) for sign in (1.0, -1.0))
    low, high = max(roots[0], 0.0), min(roots[1], 1.0)
    return (low, high) if low < high else None


def weight_interval(alpha_slow, alpha_fast, beta_1, beta_2, beta_3):
    """The weights eta in (0, 1) for which the 2 x 2 matrix of [50] / [51] has a positive
    determinant, 4 (1 - eta) eta alpha_slow (alpha_fast - beta_3) > ((1 - eta) beta_1 + eta beta_2)^2:
    (low, high), or None if there is none."""
    a = alpha_slow * (alpha_fast - beta_3)
    if a <= 0.0:
        return None
    # the determinant times 4 as c2 eta^2 + c1 eta + c0, c2 < 0: positive between its roots
    return positive_between_roots(-(4.0 * a + (beta_2 - beta_1) ** 2), 4.0 * a - 2.0 * beta_1 * (beta_2 - beta_1),
                                  -beta_1 ** 2)


def slow_matrix(eta_2, alpha_slow, alpha_fast, beta_1, beta_2, beta_3):
    """A_1 (or A_2) of [50] ([51]) at the weight ``eta_2``, as ((a, b), (b, c))."""
    off = -0.5 * ((1.0 - eta_2) * beta_1 + eta_2 * beta_2)
    return ((1.0 - eta_2) * alpha_slow, off), (off, eta_2 * (alpha_fast - beta_3))


def fast_weight_interval(slow, b_1, b_2, b_3, a_fast=1.0):
    """The weights eta_1 in (0, 1) for which Pi of [52] / [53], [[(1 - eta_1) A, -c / 2],
    [-c^T / 2, eta_1 (a_fast - b_3)]] with c = (1 - eta_1) b_1 + eta_1 b_2, is positive
    definite, given ``slow`` = A positive definite (``slow_matrix``; b_1, b_2 2-vectors):
    where its Schur complement is, 4 eta_1 (1 - eta_1) (a_fast - b_3) > c^T A^-1 c. (low, high)
    or None."""
    (a, b), (_, d) = slow
    determinant = a * d - b * b
    if a <= 0.0 or determinant <= 0.0 or a_fast - b_3 <= 0.0:
        return None

    def form(x, y):  # x^T A^-1 y
        return (d * x[0] * y[0] - b * (x[0] * y[1] + x[1] * y[0]) + a * x[1] * y[1]) / determinant
    step = (b_2[0] - b_1[0], b_2[1] - b_1[1])  # c = b_1 + eta_1 step
    room = 4.0 * (a_fast - b_3)
    return positive_between_roots(-(room + form(step, step)), room - 2.0 * form(b_1, step), -form(b_1, b_1))


@dataclass(frozen=True)
class GainConditions:
    """What the paper's conditions say of one set of gains. ``initial_*``: |k e| at the
    initial errors; ``region_*``: the largest |k e| over the bounds; ``depth_weights``,
    ``cross_track_weights``: the eta_2 intervals of [50], [51]; ``weights``: the eta_2 both
    hold for (None: no common weight, so [50]-[51] fail); ``fast_weights``: the range of the
    eta_2 for which some eta_1 makes Pi_1 and Pi_2 positive definite ([50]-[53] together; None:
    no pair), ``fast_example`` one such (eta_1, eta_2)."""
    initial_depth_angle: float
    initial_cross_track_angle: float
    region_depth_angle: float
    region_cross_track_angle: float
    depth_weights: tuple
    cross_track_weights: tuple
    weights: tuple
    fast_weights: tuple = None
    fast_example: tuple = None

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

    @property
    def conditions_50_53(self):
        return self.fast_weights is not None

    def record(self):
        return {"initial_depth_angle": self.initial_depth_angle,
                "initial_cross_track_angle": self.initial_cross_track_angle,
                "region_depth_angle": self.region_depth_angle,
                "region_cross_track_angle": self.region_cross_track_angle,
                "depth_weights": self.depth_weights, "cross_track_weights": self.cross_track_weights,
                "weights": self.weights, "quarter_turn_at_start": self.quarter_turn_at_start,
                "quarter_turn_over_the_bounds": self.quarter_turn_over_the_bounds,
                "conditions_50_51": self.conditions_50_51, "fast_weights": self.fast_weights,
                "fast_example": self.fast_example, "conditions_50_53": self.conditions_50_53}


@dataclass(frozen=True)
class FastLayer:
    """Appendix A's constants of the fast layer for a nominal model and the rate gains k7, k9
    (module docstring): s_q, s_r (sqrt(1/s): the rate errors' decay scales) and
    the couplings A, B of the quasi-steady states' motion into the fast layer."""
    pitch_scale: float
    yaw_scale: float
    depth_coupling: float
    cross_track_coupling: float


def fast_layer(model, k7, k9, u):
    """FastLayer of ``model`` (MODEL attributes) with the rate gains k7, k9 (N m s/rad) at surge
    speed ``u`` (m/s), at the smallest dampings (at rest: the linear coefficients)."""
    sway, heave, pitch, yaw = -model.Y_v, -model.Z_w, -model.M_q, -model.N_r
    pitch_scale = math.sqrt((pitch + k7) / model.m55)
    yaw_scale = math.sqrt((yaw + k9) / model.m66)
    return FastLayer(pitch_scale, yaw_scale,
                     model.m11 * u / (heave * math.sqrt(heave / model.m33)) + 1.0 / pitch_scale,
                     model.m11 * u / (sway * math.sqrt(sway / model.m22)) + 1.0 / yaw_scale)


#: eta_2 samples per [50]-[51] interval in the search of a pair (eta_1, eta_2) for [52]-[53].
WEIGHT_SAMPLES = 400


def sp_gain_conditions(k1, k2, k3, k4, k5, k6, u, initial_e_v, initial_e_h, fast, bounds=PAPER_BOUNDS,
                       speeds=None):
    """The paper's conditions on the SP controller's gains (rad/m, 1/s) at surge speed ``u``
    (m/s), from the initial errors (m), over ``bounds``: |k1 e_v| < pi/2, |k2 e_h| < pi/2
    [29], [50], [51] of the composite Lyapunov function [47]-[49], and with ``fast`` (a
    FastLayer) [52], [53]. ``speeds``: (U_1 min, U_1 max, U_2 min, U_2 max) in m/s, by default
    those of the bounds through [5] (``path_speed_bounds``); PAPER_SPEEDS are the paper's."""
    u1_min, u1_max, u2_min, u2_max = speeds or path_speed_bounds(u, bounds)
    depth_constants = (2.0 * k1 * u1_min / math.pi, k3 + k5, u1_max, k1 * k1 * u1_max, k1 * u1_max)
    cross_constants = (2.0 * k2 * u2_min / math.pi, k4 + k6, u2_max, k2 * k2 * u2_max, k2 * u2_max)
    depth, cross = weight_interval(*depth_constants), weight_interval(*cross_constants)
    both = None
    if depth is not None and cross is not None:
        low, high = max(depth[0], cross[0]), min(depth[1], cross[1])
        both = (low, high) if low < high else None
    fast_weights, example = None, None
    if both is not None:
        pitch, yaw = k3 + k5, k4 + k6
        depth_b = (pitch * fast.depth_coupling * k1 * k1 * u1_max,
                   pitch * fast.depth_coupling * (k1 * u1_max + pitch))
        cross_b = (yaw * fast.cross_track_coupling * k2 * k2 * u2_max,
                   yaw * fast.cross_track_coupling * (k2 * u2_max + yaw))
        depth_b3 = pitch * fast.depth_coupling / fast.pitch_scale
        cross_b3 = yaw * fast.cross_track_coupling / fast.yaw_scale
        found = []
        for n in range(1, WEIGHT_SAMPLES):
            eta_2 = both[0] + (both[1] - both[0]) * n / WEIGHT_SAMPLES
            first = fast_weight_interval(slow_matrix(eta_2, *depth_constants), (0.0, eta_2 / fast.pitch_scale),
                                         depth_b, depth_b3)
            second = fast_weight_interval(slow_matrix(eta_2, *cross_constants),
                                          (0.0, eta_2 / (bounds["cos_theta"] * fast.yaw_scale)), cross_b, cross_b3)
            if first is not None and second is not None and max(first[0], second[0]) < min(first[1], second[1]):
                found.append((0.5 * (max(first[0], second[0]) + min(first[1], second[1])), eta_2))
        if found:
            fast_weights, example = (found[0][1], found[-1][1]), found[len(found) // 2]
    return GainConditions(abs(k1 * initial_e_v), abs(k2 * initial_e_h), k1 * bounds["e_v"], k2 * bounds["e_h"],
                          depth, cross, both, fast_weights, example)
