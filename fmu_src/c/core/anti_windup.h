/* The saturation-aware SP controller's command limiting and applied-torque ESO
 * (docs/model.md#saturation-aware-sp-controller), and the saturation-aware backstepping
 * controller's back-calculated estimates: the C twin of fmu_src/auv_core/anti_windup.py.
 * Units: N m, N m/s, s, kg m^2, rad/s^2, 1/s. */
#ifndef AUV_ANTI_WINDUP_H
#define AUV_ANTI_WINDUP_H

double expected_applied_torque(double start, double target, double max_rate, double step);
double applied_torque_eso_rate(double eso_rate, double applied, double command, double inertia);
double limited_torque_step(double command, double start, double eso_rate, double max_torque, double max_rate,
                           double inertia, double step, double *rate);
double back_calculated_estimate_rate(double estimate_rate, double applied, double command, double integral_frequency);
double limited_estimate_step(double command, double start, double estimate_rate, double max_torque, double max_rate,
                             double integral_frequency, double step, double *rate);

#endif
