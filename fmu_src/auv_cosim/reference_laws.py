"""The controllers' laws as the monolithic reference (auv_cosim.reference) uses them: the
same model-core functions as the FMUs, as one function each of the plant's state, the
guidance errors and the law's own integrator states.

A law is made by ``make(c, p)`` (c: the controller's parameters, p: the plant's) and called
as ``law(theta, u, v, w, q, r, errors, point, state_q, state_r)``; it returns
(tau_q, tau_r, rate of state_q, rate of state_r, estimate of d_q, estimate of d_r).
"""

from auv_core.backstepping import backstepping_torques
from auv_core.plant import kinetics_constants
from auv_core.sp_controller import pitch_cross_gain, sp_torques, yaw_cross_gain


def sp_law(c, p):
    """The singular perturbation controller: its states are the ESO integrals xi_q, xi_r."""
    k8 = pitch_cross_gain(c.m11, c.m33, c.m55, c.surge_speed)
    k10 = yaw_cross_gain(c.m11, c.m22, c.m66, c.surge_speed)
    kinetics = kinetics_constants(c)

    def law(theta, u, v, w, q, r, errors, point, xi_q, xi_r):
        torques = sp_torques(c, kinetics, k8, k10, theta, u, v, w, q, r, errors, point, xi_q, xi_r,
                             p.q0, p.r0)
        # -tau_2 is the SP controller's disturbance estimate (docs/model.md#integral-eso)
        return (torques.tau_q, torques.tau_r, torques.xi_q_rate, torques.xi_r_rate,
                -torques.tau_q2, -torques.tau_r2)
    return law


def backstepping_law(c, p):
    """The backstepping controller: its states are the disturbance estimates themselves."""
    kinetics = kinetics_constants(c)

    def law(theta, u, v, w, q, r, errors, point, d_q_estimate, d_r_estimate):
        torques = backstepping_torques(c, kinetics, theta, u, v, w, q, r, errors, point,
                                       d_q_estimate, d_r_estimate)
        return (torques.tau_q, torques.tau_r, torques.d_q_estimate_rate,
                torques.d_r_estimate_rate, d_q_estimate, d_r_estimate)
    return law
