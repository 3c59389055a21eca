/* Actuator limits of the plant: the torque the vehicle applies for the torque commanded; the
 * C twin of fmu_src/auv_core/actuators.py, function for function (its module docstring says
 * how the rate limit meets the communication and RK4 steps). ``a`` is the generated
 * ActuatorsParameters struct (parameters.h). Torques in N m, rates in N m/s, times in s. */
#ifndef AUV_ACTUATORS_H
#define AUV_ACTUATORS_H

#include <stddef.h>

#include "parameters.h"

/* A kink closer than this fraction of the step to an end of the step, or to the other
 * channel's kink, is not cut at (Python's KINK_TOLERANCE). */
#define KINK_TOLERANCE 1e-9
/* At most one kink per channel. */
#define MAX_TORQUE_KINKS 2

double saturated_torque(double command, double max_torque);
double rate_limited_torque(double start, double target, double max_rate, double elapsed);
double rate_limit_kink(double start, double target, double max_rate);
void actuator_targets(const ActuatorsParameters *a, double command_q, double command_r, double *target_q,
                      double *target_r);
void applied_torques(const ActuatorsParameters *a, double start_q, double start_r, double command_q,
                     double command_r, double elapsed, double *tau_q, double *tau_r);
size_t torque_kinks(const ActuatorsParameters *a, double start_q, double start_r, double command_q,
                    double command_r, double step, double kinks[MAX_TORQUE_KINKS]);

#endif
