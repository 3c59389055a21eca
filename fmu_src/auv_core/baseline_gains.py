"""The backstepping baseline's gains by a criterion fixed before any comparison: each loop of
the baseline gets the linearized closed-loop bandwidth of the SP controller's loop that does
the same job (docs/model.md#backstepping-baseline), computed from the SP gains and the nominal
model alone. ``parameters.BACKSTEPPING_GAINS`` takes its defaults from here.

- guidance: both laws steer to the same targets theta_e* = k1 e_v + alpha, psi_e* = -k2 e_h - beta_h,
  linearized e_v' = -U_1 k1 e_v: the same k1, k2;
- angle layer: the SP law's pitch error reaches its target at the rate k3 + k5 (yaw k4 + k6),
  the baseline's z_theta at k_3: k_3 = k3 + k5, k_4 = k4 + k6;
- rate layer: the SP law's q - q_bar decays at (|M_q| + k7) / m55 (the linear damping and the
  rate gain over the inertia, [45] in [2]); the baseline's z_q at k_q: k_q = (|M_q| + k7) / m55,
  k_r = (|N_r| + k9) / m66;
- disturbance estimate: the SP law's ESO converges at 1 / (lambda_q m55) ([16]-[17]); the
  baseline's integral action is a second-order rate loop of natural frequency w_q:
  w_q = 1 / (lambda_q m55), w_r = 1 / (lambda_r m66).
"""


def bandwidth_matched_backstepping_gains(model, sp):
    """{BACKSTEPPING_GAINS name: value} for the nominal ``model`` (MODEL attributes) and the SP
    controller's gains ``sp`` (SP_GAINS attributes)."""
    return {
        "depth_error_gain": sp.k1,
        "cross_track_gain": sp.k2,
        "pitch_tracking_gain": sp.k3 + sp.k5,
        "yaw_tracking_gain": sp.k4 + sp.k6,
        "pitch_rate_gain": (abs(model.M_q) + sp.k7) / model.m55,
        "yaw_rate_gain": (abs(model.N_r) + sp.k9) / model.m66,
        "pitch_integral_frequency": 1.0 / (sp.lambda_q * model.m55),
        "yaw_integral_frequency": 1.0 / (sp.lambda_r * model.m66),
    }
