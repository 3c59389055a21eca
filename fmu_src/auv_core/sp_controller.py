"""The singular perturbation controller (docs/model.md#sp-controller): an integral ESO
[11]-[12] and the three-time-scale stabilizing law [18], [28], [36], [37], [41], [45].

``c`` is any object with the attributes of ``parameters.MODEL`` (the controller's nominal
model, never the disturbed plant) and ``parameters.SP_GAINS``. Units: m, rad, m/s, rad/s,
kg, kg m^2, N m.
"""

import math
from collections import namedtuple

from .guidance import new_record
from .plant import body_accelerations, damping_coefficients

SpTorques = namedtuple("SpTorques", "tau_q tau_r tau_q1 tau_r1 tau_q2 tau_r2 xi_q_rate xi_r_rate")
SpTorques.__doc__ = """Total, stabilizing and integral torques (N m), and the ESO states'
rates (rad/s^2) to integrate over the next step."""


def pitch_cross_gain(m11, m33, m55, u):
    """k8 = m11 m55 u / m33 (N s): cancels the w~ q~ cross term of W1', eqs. [41], [44]."""
    return m11 * m55 * u / m33


def yaw_cross_gain(m11, m22, m66, u):
    """k10 = -m11 m66 u / m22 (N s): cancels the v~ r~ cross term of W1', eqs. [41], [44]."""
    return -m11 * m66 * u / m22


def pitch_error_target(k1, e_v, alpha):
    """Virtual Layer-2 slow target theta_e* = k1 e_v + alpha (rad), eq. [28]."""
    return k1 * e_v + alpha


def yaw_error_target(k2, e_h, beta_h):
    """Virtual Layer-2 slow target psi_e* = -k2 e_h - beta_h (rad), eq. [28]."""
    return -k2 * e_h - beta_h


def pitch_rate_target(k3, k5, theta_e_target, theta_e, q_p):
    """Quasi-steady pitch rate q_bar = (k3 + k5)(theta_e* - theta_e) + q_p (rad/s),
    eqs. [36], [37], [41]."""
    return (k3 + k5) * (theta_e_target - theta_e) + q_p


def yaw_rate_target(k4, k6, psi_e_target, psi_e, r_p, theta):
    """Quasi-steady yaw rate r_bar = ((k4 + k6)(psi_e* - psi_e) + r_p) cos(theta) (rad/s),
    eqs. [36], [37], [41]."""
    return ((k4 + k6) * (psi_e_target - psi_e) + r_p) * math.cos(theta)


def heave_target(m11, u, q_bar, d33):
    """Quasi-steady heave velocity w_bar = m11 u q_bar / d33 (m/s), eq. [41]."""
    return m11 * u * q_bar / d33


def sway_target(m11, u, r_bar, d22):
    """Quasi-steady sway velocity v_bar = -m11 u r_bar / d22 (m/s), eq. [41]."""
    return -m11 * u * r_bar / d22


def stabilizing_pitch_torque(c, k8, sin_theta, u, w, q, q_bar, w_bar, d55):
    """tau_q1 (N m), eqs. [18], [45]:

        d55 q_bar - k7 (q - q_bar) - k8 (w - w_bar) + m g zg sin(theta) - (m33 - m11) u w

    ``d55``: the nominal damping at q (``plant.damping_coefficients``).
    """
    return (d55 * q_bar - c.k7 * (q - q_bar) - k8 * (w - w_bar)
            + c.m * c.g * c.zg * sin_theta - (c.m33 - c.m11) * u * w)


def stabilizing_yaw_torque(c, k10, u, v, r, r_bar, v_bar, d66):
    """tau_r1 (N m), eqs. [18], [45]:

        d66 r_bar - k9 (r - r_bar) - k10 (v - v_bar) - (m11 - m22) u v

    ``d66``: the nominal damping at r (``plant.damping_coefficients``).
    """
    return d66 * r_bar - c.k9 * (r - r_bar) - k10 * (v - v_bar) - (c.m11 - c.m22) * u * v


def integral_torque(xi, rate, initial_rate, lam):
    """tau_2 = (xi - (rate - rate(t0))) / lambda (N m), eqs. [11]-[12] without acceleration.

    ``xi`` (rad/s) integrates the model part of the rate equation, so xi - (rate - rate(t0))
    is lambda tau_2; in closed loop tau_2 converges to minus the disturbance [16]-[17].
    """
    return (xi - (rate - initial_rate)) / lam


def sp_torques(c, kinetics, k8, k10, theta, u, v, w, q, r, errors, point, xi_q, xi_r, q_initial, r_initial):
    """The singular perturbation law: torques and ESO rates for the measured state.

    ``kinetics`` is ``plant.kinetics_constants(c)``; ``errors`` (guidance.PathErrors) and
    ``point`` (guidance.PathPoint) come from the guidance; ``xi_q``, ``xi_r`` are the ESO states and
    ``q_initial``, ``r_initial`` the rates at the start time.
    """
    e_v, e_h, theta_e, psi_e, alpha, beta_h, _, _, _ = errors
    q_bar = pitch_rate_target(c.k3, c.k5, pitch_error_target(c.k1, e_v, alpha), theta_e, point.pitch_rate)
    r_bar = yaw_rate_target(c.k4, c.k6, yaw_error_target(c.k2, e_h, beta_h), psi_e, point.psi_rate, theta)
    damping = d22, d33, d55, d66 = damping_coefficients(kinetics, v, w, q, r)
    sin_theta = math.sin(theta)
    w_bar = heave_target(c.m11, u, q_bar, d33)
    v_bar = sway_target(c.m11, u, r_bar, d22)
    tau_q1 = stabilizing_pitch_torque(c, k8, sin_theta, u, w, q, q_bar, w_bar, d55)
    tau_r1 = stabilizing_yaw_torque(c, k10, u, v, r, r_bar, v_bar, d66)
    tau_q2 = integral_torque(xi_q, q, q_initial, c.lambda_q)
    tau_r2 = integral_torque(xi_r, r, r_initial, c.lambda_r)
    _, _, xi_q_rate, xi_r_rate = body_accelerations(kinetics, u, v, w, q, r, sin_theta, damping, tau_q1, tau_r1)
    return new_record(SpTorques, (tau_q1 + tau_q2, tau_r1 + tau_r2, tau_q1, tau_r1, tau_q2, tau_r2, xi_q_rate, xi_r_rate))
