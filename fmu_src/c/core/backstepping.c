/* The backstepping law: see backstepping.h. Each function is the twin of the Python function
 * of the same name in fmu_src/auv_core/backstepping.py (same arithmetic order). */
#include <math.h>

#include "backstepping.h"
#include "plant.h"
#include "sp_controller.h"

/* z_theta = theta_e - theta_e* (rad), theta_e* = k1 e_v + alpha [28]: step 1. */
double pitch_tracking_error(double k1, double e_v, double theta_e, double alpha)
{
    return theta_e - pitch_error_target(k1, e_v, alpha);
}

/* z_psi = psi_e - psi_e* (rad), psi_e* = -k2 e_h - beta_h [28]: step 1. */
double yaw_tracking_error(double k2, double e_h, double psi_e, double beta_h)
{
    return psi_e - yaw_error_target(k2, e_h, beta_h);
}

/* Virtual pitch rate q_d = q_p + k1 e_v' - k3 z_theta (rad/s): step 2. ``e_v_rate`` is e_v'
 * (m/s, [4]); k1 in rad/m, k3 in 1/s. */
double pitch_rate_command(double k1, double k3, double e_v_rate, double z_theta, double q_p)
{
    return q_p + k1 * e_v_rate - k3 * z_theta;
}

/* q_d' (rad/s^2), the derivative of pitch_rate_command along [4], [6]: step 3.
 *     q_d' = k1 e_v'' - k3 z_theta',  e_v'' = -U_1 cos(theta_e - alpha) (q - q_p),
 *     z_theta' = q - q_p - k1 e_v'
 * with alpha', U_1' and q_p' neglected. */
double pitch_rate_command_rate(double k1, double k3, double U_1, double theta_e, double alpha, double q,
                               double q_p, double e_v_rate)
{
    const double theta_e_rate = pitch_error_rate(q, q_p);
    const double e_v_acceleration = -U_1 * cos(theta_e - alpha) * theta_e_rate;
    const double z_theta_rate = theta_e_rate - k1 * e_v_rate;
    return k1 * e_v_acceleration - k3 * z_theta_rate;
}

/* Virtual yaw rate r_d = cos(theta) (r_p - k2 e_h' - k4 z_psi) (rad/s): step 2. ``e_h_rate``
 * is e_h' (m/s, [8]); cos(theta) turns the wanted psi' into a body rate [9]. */
double yaw_rate_command(double k2, double k4, double e_h_rate, double z_psi, double r_p, double theta)
{
    return cos(theta) * (r_p - k2 * e_h_rate - k4 * z_psi);
}

/* r_d' (rad/s^2), the derivative of yaw_rate_command along [8], [9]: step 3.
 *     r_d' = -sin(theta) q (r_p - k2 e_h' - k4 z_psi) + cos(theta) (-k2 e_h'' - k4 z_psi'),
 *     e_h'' = U_2 cos(psi_e + beta_h) psi_e',  z_psi' = psi_e' + k2 e_h',
 *     psi_e' = r / cos(theta) - r_p
 * with beta_h', U_2' and r_p' neglected. */
double yaw_rate_command_rate(double k2, double k4, double U_2, double psi_e, double beta_h, double e_h_rate,
                             double z_psi, double r, double r_p, double theta, double q)
{
    const double psi_e_rate = yaw_error_rate(r, theta, r_p);
    const double e_h_acceleration = U_2 * cos(psi_e + beta_h) * psi_e_rate;
    const double z_psi_rate = psi_e_rate + k2 * e_h_rate;
    return (-sin(theta) * q * (r_p - k2 * e_h_rate - k4 * z_psi)
            + cos(theta) * (-k2 * e_h_acceleration - k4 * z_psi_rate));
}

/* Desired q' nu_q = q_d' - z_theta - k_q z_q (rad/s^2): step 3. The -z_theta term cancels
 * the z_theta z_q cross term of V_2' (weight 1 s^2). */
double pitch_acceleration_command(double q_d_rate, double z_theta, double z_q, double k_q)
{
    return q_d_rate - z_theta - k_q * z_q;
}

/* Desired r' nu_r = r_d' - z_psi / cos(theta) - k_r z_r (rad/s^2): step 3. The
 * z_psi / cos(theta) term cancels the cross term of V_2' (z_psi' has z_r / cos(theta)). */
double yaw_acceleration_command(double r_d_rate, double z_psi, double z_r, double k_r, double theta)
{
    return r_d_rate - z_psi / cos(theta) - k_r * z_r;
}

/* tau_q = m55 (nu_q - F_q / m55) - d_q_estimate (N m): inverts q' of [2] on the nominal model
 * so that q' = nu_q + (d_q - d_q_estimate) / m55. */
double pitch_torque(const ModelParameters *c, double theta, double u, double w, double q, double nu_q,
                    double d_q_estimate)
{
    return c->m55 * (nu_q - pitch_acceleration(c, theta, u, w, q, 0.0)) - d_q_estimate;
}

/* tau_r = m66 (nu_r - F_r / m66) - d_r_estimate (N m): inverts r' of [2] on the nominal model
 * so that r' = nu_r + (d_r - d_r_estimate) / m66. */
double yaw_torque(const ModelParameters *c, double u, double v, double r, double nu_r, double d_r_estimate)
{
    return c->m66 * (nu_r - yaw_acceleration(c, u, v, r, 0.0)) - d_r_estimate;
}

/* d_estimate' = inertia w^2 z (N m/s): the update law of step 4. ``inertia`` m55 or m66
 * (kg m^2), ``integral_frequency`` w (1/s), ``rate_error`` z_q or z_r (rad/s). pow(w, 2) is
 * Python's ``w ** 2``. */
double disturbance_estimate_rate(double inertia, double integral_frequency, double rate_error)
{
    return inertia * pow(integral_frequency, 2.0) * rate_error;
}

/* The backstepping law: torques and update rates for the measured state. ``errors`` and
 * ``point`` come from the guidance; ``d_q_estimate``, ``d_r_estimate`` (N m) are the
 * disturbance estimates. */
BacksteppingTorques backstepping_torques(const ModelParameters *c, const BacksteppingGainsParameters *gains,
                                         double theta, double u, double v, double w, double q, double r,
                                         const PathErrors *errors, const PathPoint *point,
                                         double d_q_estimate, double d_r_estimate)
{
    const double q_p = point->pitch_rate, r_p = point->psi_rate;
    const double e_v_rate = depth_error_rate(errors->U_1, errors->theta_e, errors->alpha);
    const double z_theta = pitch_tracking_error(gains->depth_error_gain, errors->e_v, errors->theta_e,
                                                errors->alpha);
    const double q_d = pitch_rate_command(gains->depth_error_gain, gains->pitch_tracking_gain, e_v_rate,
                                          z_theta, q_p);
    const double q_d_rate = pitch_rate_command_rate(gains->depth_error_gain, gains->pitch_tracking_gain,
                                                    errors->U_1, errors->theta_e, errors->alpha, q, q_p,
                                                    e_v_rate);
    const double z_q = q - q_d;
    const double nu_q = pitch_acceleration_command(q_d_rate, z_theta, z_q, gains->pitch_rate_gain);

    const double e_h_rate = cross_track_error_rate(errors->U_2, errors->psi_e, errors->beta_h);
    const double z_psi = yaw_tracking_error(gains->cross_track_gain, errors->e_h, errors->psi_e, errors->beta_h);
    const double r_d = yaw_rate_command(gains->cross_track_gain, gains->yaw_tracking_gain, e_h_rate, z_psi,
                                        r_p, theta);
    const double r_d_rate = yaw_rate_command_rate(gains->cross_track_gain, gains->yaw_tracking_gain,
                                                  errors->U_2, errors->psi_e, errors->beta_h, e_h_rate, z_psi,
                                                  r, r_p, theta, q);
    const double z_r = r - r_d;
    const double nu_r = yaw_acceleration_command(r_d_rate, z_psi, z_r, gains->yaw_rate_gain, theta);

    BacksteppingTorques torques;
    torques.tau_q = pitch_torque(c, theta, u, w, q, nu_q, d_q_estimate);
    torques.tau_r = yaw_torque(c, u, v, r, nu_r, d_r_estimate);
    torques.pitch_rate_command = q_d;
    torques.yaw_rate_command = r_d;
    torques.pitch_rate_error = z_q;
    torques.yaw_rate_error = z_r;
    torques.d_q_estimate_rate = disturbance_estimate_rate(c->m55, gains->pitch_integral_frequency, z_q);
    torques.d_r_estimate_rate = disturbance_estimate_rate(c->m66, gains->yaw_integral_frequency, z_r);
    return torques;
}
