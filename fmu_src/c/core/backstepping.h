/* The backstepping path-following controller on the SP controller's model and error
 * variables: the C twin of fmu_src/auv_core/backstepping.py, whose module docstring has the
 * derivation (steps 1-4 per chain, the update law, the neglected rates). Where Python reads
 * ``c`` (nominal MODEL plus BACKSTEPPING_GAINS attributes), C takes ``c`` and ``gains``.
 * Units: m, rad, m/s, rad/s, kg, kg m^2, N m. */
#ifndef AUV_BACKSTEPPING_H
#define AUV_BACKSTEPPING_H

#include "guidance.h"
#include "parameters.h"

/* Torques (N m), virtual rates q_d, r_d and rate errors z_q, z_r (rad/s), and the rates of
 * the disturbance estimates (N m/s) to integrate over the next step. */
typedef struct {
    double tau_q, tau_r, pitch_rate_command, yaw_rate_command, pitch_rate_error, yaw_rate_error,
        d_q_estimate_rate, d_r_estimate_rate;
} BacksteppingTorques;

double pitch_tracking_error(double k1, double e_v, double theta_e, double alpha);
double yaw_tracking_error(double k2, double e_h, double psi_e, double beta_h);
double pitch_rate_command(double k1, double k3, double e_v_rate, double z_theta, double q_p);
double pitch_rate_command_rate(double k1, double k3, double U_1, double theta_e, double alpha, double q,
                               double q_p, double e_v_rate);
double yaw_rate_command(double k2, double k4, double e_h_rate, double z_psi, double r_p, double theta);
double yaw_rate_command_rate(double k2, double k4, double U_2, double psi_e, double beta_h, double e_h_rate,
                             double z_psi, double r, double r_p, double theta, double q);
double pitch_acceleration_command(double q_d_rate, double z_theta, double z_q, double k_q);
double yaw_acceleration_command(double r_d_rate, double z_psi, double z_r, double k_r, double theta);
double pitch_torque(const ModelParameters *c, double theta, double u, double w, double q, double nu_q,
                    double d_q_estimate);
double yaw_torque(const ModelParameters *c, double u, double v, double r, double nu_r, double d_r_estimate);
double disturbance_estimate_rate(double inertia, double integral_frequency, double rate_error);
BacksteppingTorques backstepping_torques(const ModelParameters *c, const BacksteppingGainsParameters *gains,
                                         double theta, double u, double v, double w, double q, double r,
                                         const PathErrors *errors, const PathPoint *point,
                                         double d_q_estimate, double d_r_estimate);

#endif
