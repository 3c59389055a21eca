/* The singular perturbation law: see sp_controller.h. Each function is the twin of the
 * Python function of the same name in fmu_src/auv_core/sp_controller.py. */
#include <math.h>

#include "plant.h"
#include "sp_controller.h"

/* k8 = m11 m55 u / m33 (N s): cancels the w~ q~ cross term of W1', eqs. [41], [44]. */
double pitch_cross_gain(double m11, double m33, double m55, double u)
{
    return m11 * m55 * u / m33;
}

/* k10 = -m11 m66 u / m22 (N s): cancels the v~ r~ cross term of W1', eqs. [41], [44]. */
double yaw_cross_gain(double m11, double m22, double m66, double u)
{
    return -m11 * m66 * u / m22;
}

/* Virtual Layer-2 slow target theta_e* = k1 e_v + alpha (rad), eq. [28]. */
double pitch_error_target(double k1, double e_v, double alpha)
{
    return k1 * e_v + alpha;
}

/* Virtual Layer-2 slow target psi_e* = -k2 e_h - beta_h (rad), eq. [28]. */
double yaw_error_target(double k2, double e_h, double beta_h)
{
    return -k2 * e_h - beta_h;
}

/* Quasi-steady pitch rate q_bar = (k3 + k5)(theta_e* - theta_e) + q_p (rad/s),
 * eqs. [36], [37], [41]. */
double pitch_rate_target(double k3, double k5, double theta_e_target, double theta_e, double q_p)
{
    return (k3 + k5) * (theta_e_target - theta_e) + q_p;
}

/* Quasi-steady yaw rate r_bar = ((k4 + k6)(psi_e* - psi_e) + r_p) cos(theta) (rad/s),
 * eqs. [36], [37], [41]. */
double yaw_rate_target(double k4, double k6, double psi_e_target, double psi_e, double r_p, double theta)
{
    return ((k4 + k6) * (psi_e_target - psi_e) + r_p) * cos(theta);
}

/* Quasi-steady heave velocity w_bar = m11 u q_bar / d33 (m/s), eq. [41]. */
double heave_target(double m11, double u, double q_bar, double d33)
{
    return m11 * u * q_bar / d33;
}

/* Quasi-steady sway velocity v_bar = -m11 u r_bar / d22 (m/s), eq. [41]. */
double sway_target(double m11, double u, double r_bar, double d22)
{
    return -m11 * u * r_bar / d22;
}

/* tau_q1 (N m), eqs. [18], [45]:
 *     d55 q_bar - k7 (q - q_bar) - k8 (w - w_bar) + m g zg sin(theta) - (m33 - m11) u w */
double stabilizing_pitch_torque(const ModelParameters *c, const SpGainsParameters *gains, double k8,
                                double theta, double u, double w, double q, double q_bar, double w_bar)
{
    const double d55 = quadratic_damping(c->M_q, c->M_qq, q);
    return (d55 * q_bar - gains->k7 * (q - q_bar) - k8 * (w - w_bar)
            + c->m * c->g * c->zg * sin(theta) - (c->m33 - c->m11) * u * w);
}

/* tau_r1 (N m), eqs. [18], [45]:
 *     d66 r_bar - k9 (r - r_bar) - k10 (v - v_bar) - (m11 - m22) u v */
double stabilizing_yaw_torque(const ModelParameters *c, const SpGainsParameters *gains, double k10,
                              double u, double v, double r, double r_bar, double v_bar)
{
    const double d66 = quadratic_damping(c->N_r, c->N_rr, r);
    return d66 * r_bar - gains->k9 * (r - r_bar) - k10 * (v - v_bar) - (c->m11 - c->m22) * u * v;
}

/* tau_2 = (xi - (rate - rate(t0))) / lambda (N m), eqs. [11]-[12] without acceleration.
 * ``xi`` (rad/s) integrates the model part of the rate equation, so xi - (rate - rate(t0)) is
 * lambda tau_2; in closed loop tau_2 converges to minus the disturbance [16]-[17]. */
double integral_torque(double xi, double rate, double initial_rate, double lam)
{
    return (xi - (rate - initial_rate)) / lam;
}

/* The singular perturbation law: torques and ESO rates for the measured state.
 * ``errors`` and ``point`` come from the guidance; ``xi_q``, ``xi_r`` are the ESO states and
 * ``q_initial``, ``r_initial`` the rates at the start time. */
SpTorques sp_torques(const ModelParameters *c, const SpGainsParameters *gains, double k8, double k10,
                     double theta, double u, double v, double w, double q, double r,
                     const PathErrors *errors, const PathPoint *point, double xi_q, double xi_r,
                     double q_initial, double r_initial)
{
    const double q_bar = pitch_rate_target(gains->k3, gains->k5,
                                           pitch_error_target(gains->k1, errors->e_v, errors->alpha),
                                           errors->theta_e, point->pitch_rate);
    const double r_bar = yaw_rate_target(gains->k4, gains->k6,
                                         yaw_error_target(gains->k2, errors->e_h, errors->beta_h),
                                         errors->psi_e, point->psi_rate, theta);
    const double w_bar = heave_target(c->m11, u, q_bar, quadratic_damping(c->Z_w, c->Z_ww, w));
    const double v_bar = sway_target(c->m11, u, r_bar, quadratic_damping(c->Y_v, c->Y_vv, v));
    SpTorques torques;
    torques.tau_q1 = stabilizing_pitch_torque(c, gains, k8, theta, u, w, q, q_bar, w_bar);
    torques.tau_r1 = stabilizing_yaw_torque(c, gains, k10, u, v, r, r_bar, v_bar);
    torques.tau_q2 = integral_torque(xi_q, q, q_initial, gains->lambda_q);
    torques.tau_r2 = integral_torque(xi_r, r, r_initial, gains->lambda_r);
    torques.tau_q = torques.tau_q1 + torques.tau_q2;
    torques.tau_r = torques.tau_r1 + torques.tau_r2;
    torques.xi_q_rate = pitch_acceleration(c, theta, u, w, q, torques.tau_q1);
    torques.xi_r_rate = yaw_acceleration(c, u, v, r, torques.tau_r1);
    return torques;
}
