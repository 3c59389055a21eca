"""An independent monolithic solve of the closed loop of docs/model.md (plant + SP controller)
with scipy.

Written from docs/model.md's equations directly, without ``auv_core``, so that it can check the
FMUs: one ODE in the state (x, y, z, theta, psi, v, w, q, r, xi_q, xi_r, phi), the controller
acting continuously, solved by DOP853 at tight tolerance. Only the numbers come from the
parameter table. Disturbances are off (the reference is the nominal closed loop), or with
``disturbed`` the deterministic ones of docs/model.md's "Disturbances" (sinusoid, bias and
damping error; the noise is not in it).
"""

import math

import numpy as np
from scipy.integrate import solve_ivp

from auv_core.parameters import DISTURBANCES, INITIAL_STATE, MODEL, PATH, SP_GAINS, defaults


def _wrap(angle):
    return math.atan2(math.sin(angle), math.cos(angle))


def closed_loop_rhs(p, disturbed=False):
    u = p.surge_speed
    k8 = p.m11 * p.m55 * u / p.m33
    k10 = -p.m11 * p.m66 * u / p.m22
    q_start, r_start = p.q0, p.r0
    phi_start = math.atan2(p.y0 - p.path_center_y, p.x0 - p.path_center_x)
    sigma, radius = p.path_direction, p.path_radius

    def rhs(t, s):
        x, y, z, theta, psi, v, w, q, r, xi_q, xi_r, phi = s
        x_dot = u * math.cos(psi) * math.cos(theta) - v * math.sin(psi) + w * math.cos(psi) * math.sin(theta)
        y_dot = u * math.sin(psi) * math.cos(theta) + v * math.cos(psi) + w * math.sin(psi) * math.sin(theta)
        z_dot = -u * math.sin(theta) + w * math.cos(theta)
        dx, dy = x - p.path_center_x, y - p.path_center_y
        phi_dot = (dx * y_dot - dy * x_dot) / (dx * dx + dy * dy)
        x_p, y_p = p.path_center_x + radius * math.cos(phi), p.path_center_y + radius * math.sin(phi)
        psi_p = phi + sigma * math.pi / 2
        z_p = p.path_start_depth + p.path_slope * sigma * radius * (phi - phi_start)
        z_dot_p = p.path_slope * sigma * radius * phi_dot
        e_v = z - z_p
        e_h = -(x - x_p) * math.sin(psi_p) + (y - y_p) * math.cos(psi_p)
        speed_v = math.hypot(u, w)
        alpha = math.atan2(w, u)
        theta_p = -math.atan(z_dot_p / (speed_v * math.cos(theta - alpha)))
        theta_e = theta - theta_p
        psi_e = _wrap(psi - psi_p)
        beta_h = math.atan2(v, speed_v * math.cos(theta - alpha))
        d22 = -p.Y_v - p.Y_vv * abs(v)
        d33 = -p.Z_w - p.Z_ww * abs(w)
        d55 = -p.M_q - p.M_qq * abs(q)
        d66 = -p.N_r - p.N_rr * abs(r)
        q_bar = (p.k3 + p.k5) * (p.k1 * e_v - theta_e + alpha)
        r_bar = ((p.k4 + p.k6) * (-p.k2 * e_h - psi_e - beta_h) + phi_dot) * math.cos(theta)
        w_bar = p.m11 * u * q_bar / d33
        v_bar = -p.m11 * u * r_bar / d22
        restoring = p.m * p.g * p.zg * math.sin(theta)
        tau_q1 = (d55 * q_bar - p.k7 * (q - q_bar) - k8 * (w - w_bar) + restoring
                  - (p.m33 - p.m11) * u * w)
        tau_r1 = d66 * r_bar - p.k9 * (r - r_bar) - k10 * (v - v_bar) - (p.m11 - p.m22) * u * v
        tau_q2 = (xi_q - (q - q_start)) / p.lambda_q
        tau_r2 = (xi_r - (r - r_start)) / p.lambda_r
        pitch_model = -restoring + (p.m33 - p.m11) * u * w - d55 * q
        yaw_model = (p.m11 - p.m22) * u * v - d66 * r
        # d_q = A_s sin(omega t) + b + f d55 q, d_r = A_s cos(omega t) + b + f d66 r
        d_q = p.sinusoid_amplitude * math.sin(p.sinusoid_frequency * t) + p.bias + \
            p.damping_error_fraction * d55 * q if disturbed else 0.0
        d_r = p.sinusoid_amplitude * math.cos(p.sinusoid_frequency * t) + p.bias + \
            p.damping_error_fraction * d66 * r if disturbed else 0.0
        return (x_dot, y_dot, z_dot, q, r / math.cos(theta),
                (-p.m11 * u * r - d22 * v) / p.m22,
                (p.m11 * u * q - d33 * w) / p.m33,
                (pitch_model + tau_q1 + tau_q2 + d_q) / p.m55,
                (yaw_model + tau_r1 + tau_r2 + d_r) / p.m66,
                (pitch_model + tau_q1) / p.m55,
                (yaw_model + tau_r1) / p.m66,
                phi_dot)

    return rhs, phi_start


def reference_errors(times, tolerance=1e-10):
    """e_v and e_h (m) of the disturbance-free nominal closed loop at ``times`` (s)."""
    p = defaults(MODEL, INITIAL_STATE, PATH, SP_GAINS)
    rhs, phi_start = closed_loop_rhs(p)
    start = [p.x0, p.y0, p.z0, p.theta0, p.psi0, p.v0, p.w0, p.q0, p.r0, 0.0, 0.0, phi_start]
    solution = solve_ivp(rhs, (times[0], times[-1]), start, method="DOP853", t_eval=times,
                         rtol=tolerance, atol=tolerance)
    assert solution.success, solution.message
    x, y, z, phi = solution.y[0], solution.y[1], solution.y[2], solution.y[11]
    z_p = p.path_start_depth + p.path_slope * p.path_direction * p.path_radius * (phi - phi_start)
    e_h = np.hypot(x - p.path_center_x, y - p.path_center_y) - p.path_radius  # sigma = -1
    return z - z_p, e_h


def reference_positions(times, tolerance=1e-10, disturbed=False):
    """x, y, z (m) of the closed loop at ``times`` (s), with ``disturbed`` the deterministic
    disturbances on."""
    p = defaults(MODEL, INITIAL_STATE, PATH, SP_GAINS, DISTURBANCES)
    rhs, phi_start = closed_loop_rhs(p, disturbed)
    start = [p.x0, p.y0, p.z0, p.theta0, p.psi0, p.v0, p.w0, p.q0, p.r0, 0.0, 0.0, phi_start]
    solution = solve_ivp(rhs, (times[0], times[-1]), start, method="DOP853", t_eval=times,
                         rtol=tolerance, atol=tolerance)
    assert solution.success, solution.message
    return solution.y[0], solution.y[1], solution.y[2]
