"""A backstepping path-following controller on the model and error variables of the SP
controller; the paper compares against one but gives no law, so this is our own derivation
(docs/model.md#backstepping-baseline). ``c`` is any object with the attributes of
``parameters.MODEL`` (the nominal model, never the disturbed plant) and
``parameters.BACKSTEPPING_GAINS``. Units: m, rad, m/s, rad/s, kg, kg m^2, N m.

Derivation
==========
The guidance (``guidance.follow_path``) gives e_v, e_h, theta_e, psi_e, alpha, beta_h, U_1,
U_2 and the path rates q_p, r_p. The error dynamics [4], [6], [8], [9] and the rate
equations [2] form two strict-feedback chains, one for each torque:

    depth:        e_v' = -U_1 sin(theta_e - alpha),  theta_e' = q - q_p,
                  q' = (F_q(theta, w, q) + tau_q + d_q) / m55
    cross-track:  e_h' = U_2 sin(psi_e + beta_h),   psi_e' = r / cos(theta) - r_p,
                  r' = (F_r(v, r) + tau_r + d_r) / m66

with F_q = -m g zg sin(theta) + (m33 - m11) u w - d55 q and F_r = (m11 - m22) u v - d66 r
(``plant.body_accelerations`` with zero torques gives F / m).
The gains are named below as k_1 = depth_error_gain, k_3 = pitch_tracking_gain,
k_q = pitch_rate_gain, w_q = pitch_integral_frequency, and k_2, k_4, k_r, w_r likewise for
the cross-track chain.

Neglected, as in the paper: the rates of alpha, beta_h, the path pitch theta_p (q_p is what
the path gives, 0 for both path types) and of U_1, U_2, r_p. They are the rates of the sway
and heave velocities, which settle on their own (below), and of the path geometry, constant
on the helix once the vehicle is on it.

Depth chain (the cross-track chain is the same with the substitutions listed after it).

Step 1, depth error. The virtual control is the pitch-error target of [28],
theta_e* = k_1 e_v + alpha (``sp_controller.pitch_error_target``). With the pitch tracking
error z_theta = theta_e - theta_e* the depth error obeys exactly

    e_v' = -U_1 sin(k_1 e_v + z_theta).

V_1 = (rho_v / 2) e_v^2 gives, with phi(a, z) = (sin(a + z) - sin a) / z, |phi| <= 1,

    V_1' = -rho_v U_1 e_v sin(k_1 e_v) - rho_v U_1 phi e_v z_theta,

and for |k_1 e_v| < pi/2, -e_v sin(k_1 e_v) <= -(2/pi) k_1 e_v^2. rho_v > 0 is a weight of the
analysis only, fixed in step 2; it is not in the law.

Step 2, pitch tracking. z_theta' = q - q_p - k_1 e_v' (alpha' neglected). The virtual pitch
rate

    q_d = q_p + k_1 e_v' - k_3 z_theta              (``pitch_rate_command``)

and the rate error z_q = q - q_d give z_theta' = -k_3 z_theta + z_q and, with
V_2 = V_1 + z_theta^2 / 2,

    V_2' = -rho_v U_1 e_v sin(k_1 e_v) - rho_v U_1 phi e_v z_theta - k_3 z_theta^2 + z_theta z_q.

The cross term is not cancelled (that would divide by z_theta) but dominated: the quadratic
form in (e_v, z_theta) is negative definite when rho_v U_1 < 8 k_1 k_3 / pi, so with U_1max a
bound of U_1 (about u for the small w and path slopes here), rho_v = 4 k_1 k_3 / (pi U_1max)
serves for any k_1, k_3 > 0. The feedforward k_1 e_v' is the
derivative of the target theta_e*; the SP law's q_bar [36] is q_d without it.

Step 3, pitch rate. z_q' = q' - q_d'. With V_3 = V_2 + z_q^2 / 2 (a weight of 1 s^2, so that
all terms are in rad^2) the desired pitch acceleration

    nu_q = q_d' - z_theta - k_q z_q                 (``pitch_acceleration_command``)

cancels the cross term z_theta z_q of V_2', and the torque inverting [2] on the nominal model

    tau_q = m55 (nu_q - F_q / m55) - d_q_estimate   (``pitch_torque``)

gives z_q' = -z_theta - k_q z_q + (d_q - d_q_estimate) / m55 and

    V_3' = -rho_v U_1 e_v sin(k_1 e_v) - rho_v U_1 phi e_v z_theta - k_3 z_theta^2
           - k_q z_q^2 + z_q (d_q - d_q_estimate) / m55.

q_d' is computed analytically from measured quantities (``pitch_rate_command_rate``), with
the same neglect: e_v'' = -U_1 cos(theta_e - alpha) (q - q_p) and
z_theta' = q - q_p - k_1 e_v', so q_d' = k_1 e_v'' - k_3 z_theta'. No filter, no numerical
derivative, hence no extra state.

Step 4, the disturbance. d_q (noise, slow sinusoid, bias and the 20 % damping error of
section 5) is unknown to the law; it is matched (it enters with tau_q). Treat it as a
constant with estimate d_q_estimate and error d~_q = d_q - d_q_estimate, and add
V_4 = V_3 + d~_q^2 / (2 m55^2 w_q^2). For constant d_q,

    V_4' = V_3' - d~_q d_q_estimate' / (m55^2 w_q^2),

so the update law

    d_q_estimate' = m55 w_q^2 z_q                   (``disturbance_estimate_rate``)

cancels the z_q d~_q term: V_4' = -rho_v U_1 e_v sin(k_1 e_v) - rho_v U_1 phi e_v z_theta
- k_3 z_theta^2 - k_q z_q^2 <= 0, and by LaSalle e_v, z_theta, z_q -> 0 and, since then
z_q' = d~_q / m55 = 0, d_q_estimate -> d_q. This is integral action on the rate error
(d_q_estimate = m55 w_q^2 times the integral of q - q_d): frozen z_theta, the rate loop is
z_q'' + k_q z_q' + w_q^2 z_q = d_q' / m55, a second-order loop of natural frequency w_q.
Because d_q varies, V_4' has the extra term d~_q d_q' / (m55^2 w_q^2): the errors stay in a
neighbourhood of zero that shrinks with d_q' (0.03 N m/s for the sinusoid; the noise is
zero-mean and averaged out by the integral; the damping error 0.2 d55 q vanishes with q on
the helix). In the steady state a drift d_q' leaves z_q = d_q' / (m55 w_q^2), hence
z_theta = z_q / k_3 and e_v = -z_theta / k_1: w_q is what sets the residual error. The
estimate is an output, to compare with the plant's d_q.

Cross-track chain: the same four steps with e_h, psi_e, r in place of e_v, theta_e, q.
Target psi_e* = -k_2 e_h - beta_h [28] (``sp_controller.yaw_error_target``),
z_psi = psi_e - psi_e*, e_h' = U_2 sin(-k_2 e_h + z_psi); z_psi' = r / cos(theta) - r_p +
k_2 e_h' (beta_h' neglected), so the virtual yaw rate (``yaw_rate_command``)

    r_d = cos(theta) (r_p - k_2 e_h' - k_4 z_psi),  z_r = r - r_d,

gives z_psi' = -k_4 z_psi + z_r / cos(theta). The cross term is z_psi z_r / cos(theta), so

    nu_r = r_d' - z_psi / cos(theta) - k_r z_r,
    tau_r = m66 (nu_r - F_r / m66) - d_r_estimate,  d_r_estimate' = m66 w_r^2 z_r,

with r_d' = -sin(theta) q (r_p - k_2 e_h' - k_4 z_psi) + cos(theta) (-k_2 e_h'' - k_4 z_psi'),
e_h'' = U_2 cos(psi_e + beta_h) psi_e', psi_e' = r / cos(theta) - r_p,
z_psi' = psi_e' + k_2 e_h' (r_p' neglected).

Designed closed loop (nominal model, no disturbance, neglected rates zero):

    e_v' = -U_1 sin(k_1 e_v + z_theta),   z_theta' = -k_3 z_theta + z_q,   z_q' = -z_theta - k_q z_q
    e_h' = -U_2 sin(k_2 e_h - z_psi),     z_psi' = -k_4 z_psi + z_r / cos(theta),
    z_r' = -z_psi / cos(theta) - k_r z_r.

Underactuation. Nothing acts on v and w directly: [2] drives them with r and q and damps
them (d22, d33 > 0), so they stay bounded while q, r do. On the helix q -> 0, hence w -> 0
and alpha -> 0; r -> r_p cos(theta), so v settles to the constant sideslip
-m11 u r / d22 that beta_h in psi_e* compensates. Their rates, alpha' and beta_h', are what
the design neglects.

Region of validity: |k_1 e_v| < pi/2, |k_2 e_h| < pi/2 (step 1) and |cos theta| bounded away
from zero (the FMU refuses |cos theta| < min_cos_theta).
"""

import math
from collections import namedtuple

from .guidance import cross_track_error_rate, depth_error_rate, pitch_error_rate, yaw_error_rate
from .plant import body_accelerations, damping_coefficients
from .sp_controller import pitch_error_target, yaw_error_target

BacksteppingTorques = namedtuple(
    "BacksteppingTorques",
    "tau_q tau_r pitch_rate_command yaw_rate_command pitch_rate_error yaw_rate_error "
    "d_q_estimate_rate d_r_estimate_rate")
BacksteppingTorques.__doc__ = """Torques (N m), virtual rates q_d, r_d and rate errors
z_q, z_r (rad/s), and the rates of the disturbance estimates (N m/s) to integrate over the
next step."""


def pitch_tracking_error(k1, e_v, theta_e, alpha):
    """z_theta = theta_e - theta_e* (rad), theta_e* = k1 e_v + alpha [28]: step 1."""
    return theta_e - pitch_error_target(k1, e_v, alpha)


def yaw_tracking_error(k2, e_h, psi_e, beta_h):
    """z_psi = psi_e - psi_e* (rad), psi_e* = -k2 e_h - beta_h [28]: step 1."""
    return psi_e - yaw_error_target(k2, e_h, beta_h)


def pitch_rate_command(k1, k3, e_v_rate, z_theta, q_p):
    """Virtual pitch rate q_d = q_p + k1 e_v' - k3 z_theta (rad/s): step 2.

    ``e_v_rate`` is e_v' (m/s, [4]); k1 in rad/m, k3 in 1/s.
    """
    return q_p + k1 * e_v_rate - k3 * z_theta


def pitch_rate_command_rate(k1, k3, U_1, theta_e, alpha, q, q_p, e_v_rate):
    """q_d' (rad/s^2), the derivative of ``pitch_rate_command`` along [4], [6]: step 3.

        q_d' = k1 e_v'' - k3 z_theta',  e_v'' = -U_1 cos(theta_e - alpha) (q - q_p),
        z_theta' = q - q_p - k1 e_v'

    with alpha', U_1' and q_p' neglected.
    """
    theta_e_rate = pitch_error_rate(q, q_p)
    e_v_acceleration = -U_1 * math.cos(theta_e - alpha) * theta_e_rate
    z_theta_rate = theta_e_rate - k1 * e_v_rate
    return k1 * e_v_acceleration - k3 * z_theta_rate


def yaw_rate_command(k2, k4, e_h_rate, z_psi, r_p, theta):
    """Virtual yaw rate r_d = cos(theta) (r_p - k2 e_h' - k4 z_psi) (rad/s): step 2.

    ``e_h_rate`` is e_h' (m/s, [8]); cos(theta) turns the wanted psi' into a body rate [9].
    """
    return math.cos(theta) * (r_p - k2 * e_h_rate - k4 * z_psi)


def yaw_rate_command_rate(k2, k4, U_2, psi_e, beta_h, e_h_rate, z_psi, r, r_p, theta, q):
    """r_d' (rad/s^2), the derivative of ``yaw_rate_command`` along [8], [9]: step 3.

        r_d' = -sin(theta) q (r_p - k2 e_h' - k4 z_psi) + cos(theta) (-k2 e_h'' - k4 z_psi'),
        e_h'' = U_2 cos(psi_e + beta_h) psi_e',  z_psi' = psi_e' + k2 e_h',
        psi_e' = r / cos(theta) - r_p

    with beta_h', U_2' and r_p' neglected.
    """
    psi_e_rate = yaw_error_rate(r, theta, r_p)
    e_h_acceleration = U_2 * math.cos(psi_e + beta_h) * psi_e_rate
    z_psi_rate = psi_e_rate + k2 * e_h_rate
    return (-math.sin(theta) * q * (r_p - k2 * e_h_rate - k4 * z_psi)
            + math.cos(theta) * (-k2 * e_h_acceleration - k4 * z_psi_rate))


def pitch_acceleration_command(q_d_rate, z_theta, z_q, k_q):
    """Desired q' nu_q = q_d' - z_theta - k_q z_q (rad/s^2): step 3.

    The -z_theta term cancels the z_theta z_q cross term of V_2' (weight 1 s^2).
    """
    return q_d_rate - z_theta - k_q * z_q


def yaw_acceleration_command(r_d_rate, z_psi, z_r, k_r, theta):
    """Desired r' nu_r = r_d' - z_psi / cos(theta) - k_r z_r (rad/s^2): step 3.

    The z_psi / cos(theta) term cancels the cross term of V_2' (z_psi' has z_r / cos(theta)).
    """
    return r_d_rate - z_psi / math.cos(theta) - k_r * z_r


def pitch_torque(c, free_pitch_acceleration, nu_q, d_q_estimate):
    """tau_q = m55 (nu_q - F_q / m55) - d_q_estimate (N m): inverts q' of [2] on the
    nominal model so that q' = nu_q + (d_q - d_q_estimate) / m55. ``free_pitch_acceleration``
    is F_q / m55, q' of [2] without torque (``plant.body_accelerations``)."""
    return c.m55 * (nu_q - free_pitch_acceleration) - d_q_estimate


def yaw_torque(c, free_yaw_acceleration, nu_r, d_r_estimate):
    """tau_r = m66 (nu_r - F_r / m66) - d_r_estimate (N m): inverts r' of [2] on the
    nominal model so that r' = nu_r + (d_r - d_r_estimate) / m66 (F_r / m66: r' of [2]
    without torque)."""
    return c.m66 * (nu_r - free_yaw_acceleration) - d_r_estimate


def disturbance_estimate_rate(inertia, integral_frequency, rate_error):
    """d_estimate' = inertia w^2 z (N m/s): the update law of step 4.

    ``inertia`` m55 or m66 (kg m^2), ``integral_frequency`` w (1/s), ``rate_error`` z_q or
    z_r (rad/s). It cancels z d~ / inertia in V_4'; frozen z_theta, the rate loop is
    z'' + k z' + w^2 z = d' / inertia.
    """
    return inertia * integral_frequency ** 2 * rate_error


def backstepping_torques(c, kinetics, theta, u, v, w, q, r, errors, point, d_q_estimate, d_r_estimate):
    """The backstepping law: torques and update rates for the measured state.

    ``kinetics`` is ``plant.kinetics_constants(c)``; ``errors`` (guidance.PathErrors) and
    ``point`` (guidance.PathPoint) come from the guidance; ``d_q_estimate``, ``d_r_estimate``
    (N m) are the disturbance estimates.
    """
    q_p, r_p = point.pitch_rate, point.psi_rate
    e_v_rate = depth_error_rate(errors.U_1, errors.theta_e, errors.alpha)
    z_theta = pitch_tracking_error(c.depth_error_gain, errors.e_v, errors.theta_e, errors.alpha)
    q_d = pitch_rate_command(c.depth_error_gain, c.pitch_tracking_gain, e_v_rate, z_theta, q_p)
    q_d_rate = pitch_rate_command_rate(c.depth_error_gain, c.pitch_tracking_gain, errors.U_1,
                                       errors.theta_e, errors.alpha, q, q_p, e_v_rate)
    z_q = q - q_d
    nu_q = pitch_acceleration_command(q_d_rate, z_theta, z_q, c.pitch_rate_gain)

    e_h_rate = cross_track_error_rate(errors.U_2, errors.psi_e, errors.beta_h)
    z_psi = yaw_tracking_error(c.cross_track_gain, errors.e_h, errors.psi_e, errors.beta_h)
    r_d = yaw_rate_command(c.cross_track_gain, c.yaw_tracking_gain, e_h_rate, z_psi, r_p, theta)
    r_d_rate = yaw_rate_command_rate(c.cross_track_gain, c.yaw_tracking_gain, errors.U_2,
                                     errors.psi_e, errors.beta_h, e_h_rate, z_psi, r, r_p,
                                     theta, q)
    z_r = r - r_d
    nu_r = yaw_acceleration_command(r_d_rate, z_psi, z_r, c.yaw_rate_gain, theta)

    _, _, free_q, free_r = body_accelerations(kinetics, u, v, w, q, r, math.sin(theta),
                                              damping_coefficients(kinetics, v, w, q, r), 0.0, 0.0)
    return BacksteppingTorques(
        tau_q=pitch_torque(c, free_q, nu_q, d_q_estimate),
        tau_r=yaw_torque(c, free_r, nu_r, d_r_estimate),
        pitch_rate_command=q_d, yaw_rate_command=r_d,
        pitch_rate_error=z_q, yaw_rate_error=z_r,
        d_q_estimate_rate=disturbance_estimate_rate(c.m55, c.pitch_integral_frequency, z_q),
        d_r_estimate_rate=disturbance_estimate_rate(c.m66, c.yaw_integral_frequency, z_r),
    )
