/* The singular perturbation controller (docs/model.md#sp-controller): an integral ESO [11]-[12] and the
 * three-time-scale stabilizing law [18], [28], [36], [37], [41], [45]. The C twin of
 * fmu_src/auv_core/sp_controller.py; where Python reads ``c`` (nominal MODEL plus SP_GAINS
 * attributes), C takes the two parameter structs ``c`` and ``gains``. Units: m, rad, m/s,
 * rad/s, kg, kg m^2, N m. */
#ifndef AUV_SP_CONTROLLER_H
#define AUV_SP_CONTROLLER_H

#include "guidance.h"
#include "parameters.h"

/* Total, stabilizing and integral torques (N m), and the ESO states' rates (rad/s^2) to
 * integrate over the next step. */
typedef struct {
    double tau_q, tau_r, tau_q1, tau_r1, tau_q2, tau_r2, xi_q_rate, xi_r_rate;
} SpTorques;

double pitch_cross_gain(double m11, double m33, double m55, double u);
double yaw_cross_gain(double m11, double m22, double m66, double u);
double pitch_error_target(double k1, double e_v, double alpha);
double yaw_error_target(double k2, double e_h, double beta_h);
double pitch_rate_target(double k3, double k5, double theta_e_target, double theta_e, double q_p);
double yaw_rate_target(double k4, double k6, double psi_e_target, double psi_e, double r_p, double theta);
double heave_target(double m11, double u, double q_bar, double d33);
double sway_target(double m11, double u, double r_bar, double d22);
double stabilizing_pitch_torque(const ModelParameters *c, const SpGainsParameters *gains, double k8,
                                double theta, double u, double w, double q, double q_bar, double w_bar);
double stabilizing_yaw_torque(const ModelParameters *c, const SpGainsParameters *gains, double k10,
                              double u, double v, double r, double r_bar, double v_bar);
double integral_torque(double xi, double rate, double initial_rate, double lam);
SpTorques sp_torques(const ModelParameters *c, const SpGainsParameters *gains, double k8, double k10,
                     double theta, double u, double v, double w, double q, double r,
                     const PathErrors *errors, const PathPoint *point, double xi_q, double xi_r,
                     double q_initial, double r_initial);

#endif
