/* Command limiting and the ESO fed the applied torque: see anti_windup.h. Each function is
 * the twin of the Python function of the same name in fmu_src/auv_core/anti_windup.py. */
#include <math.h>

#include "actuators.h"
#include "anti_windup.h"

/* The torque (N m) a rate-limited actuator applies at the end of a ``step`` (s) over which it
 * heads for a held ``target`` from ``start`` at most at ``max_rate`` (N m/s): the target itself
 * when the ramp reaches it within the step (so that a command within the limits is the applied
 * torque exactly), else ``start`` moved by max_rate step toward it. */
double expected_applied_torque(double start, double target, double max_rate, double step)
{
    const double reach = max_rate * step;
    if (fabs(target - start) <= reach) {
        return target;
    }
    return start + copysign(reach, target - start);
}

/* The ESO state's rate (rad/s^2) fed the applied torque: the SP rate (F + tau_1) / m55 plus
 * (applied - command) / m55. ``inertia``: m55 for pitch, m66 for yaw (kg m^2). */
double applied_torque_eso_rate(double eso_rate, double applied, double command, double inertia)
{
    return eso_rate + (applied - command) / inertia;
}

/* One channel over a communication step: the SP law's ``command`` saturated at +/- max_torque,
 * the torque the actuator is expected to apply at the step's end from ``start`` (returned), and
 * the ESO rate fed with it (in ``rate``). */
double limited_torque_step(double command, double start, double eso_rate, double max_torque, double max_rate,
                           double inertia, double step, double *rate)
{
    const double applied = expected_applied_torque(start, saturated_torque(command, max_torque), max_rate, step);
    *rate = applied_torque_eso_rate(eso_rate, applied, command, inertia);
    return applied;
}

/* The backstepping disturbance estimate's rate (N m/s) with back-calculation: its own rate
 * plus w (command - applied), a tracking time of 1 / ``integral_frequency`` w (1/s). */
double back_calculated_estimate_rate(double estimate_rate, double applied, double command, double integral_frequency)
{
    return estimate_rate + integral_frequency * (command - applied);
}

/* One backstepping channel over a communication step: the law's ``command`` saturated at
 * +/- max_torque, the torque the actuator is expected to apply at the step's end from ``start``
 * (returned), and the estimate's back-calculated rate (in ``rate``). */
double limited_estimate_step(double command, double start, double estimate_rate, double max_torque, double max_rate,
                             double integral_frequency, double step, double *rate)
{
    const double applied = expected_applied_torque(start, saturated_torque(command, max_torque), max_rate, step);
    *rate = back_calculated_estimate_rate(estimate_rate, applied, command, integral_frequency);
    return applied;
}
