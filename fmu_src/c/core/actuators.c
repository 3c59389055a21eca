/* Actuator limits of the plant: see actuators.h. Each function is the twin of the Python
 * function of the same name in fmu_src/auv_core/actuators.py; keep their arithmetic in step. */
#include <math.h>

#include "actuators.h"

/* The torque an actuator of capability +/- ``max_torque`` delivers for ``command``: the
 * command clipped to [-max_torque, max_torque]. As Python's min(max(...)), a NaN command
 * passes through (the FMU refuses non-finite inputs before they get here). */
double saturated_torque(double command, double max_torque)
{
    const double above = command < -max_torque ? -max_torque : command;
    return max_torque < above ? max_torque : above;
}

/* The torque ``elapsed`` after a moment where it was ``start``, moving toward a held
 * ``target`` at most at ``max_rate``:
 *     start + clip(target - start, -max_rate elapsed, max_rate elapsed)
 * a ramp at the full rate that reaches the target after rate_limit_kink() and holds it. */
double rate_limited_torque(double start, double target, double max_rate, double elapsed)
{
    const double reach = max_rate * elapsed;
    const double change = target - start;
    const double above = change < -reach ? -reach : change;
    return start + (reach < above ? reach : above);
}

/* When (after its start) the ramp of rate_limited_torque() reaches its target. */
double rate_limit_kink(double start, double target, double max_rate)
{
    return fabs(target - start) / max_rate;
}

/* The torques the actuators head for: the commands, saturated if the limit is on. */
void actuator_targets(const ActuatorsParameters *a, double command_q, double command_r, double *target_q,
                      double *target_r)
{
    if (!a->torque_limit_enabled) {
        *target_q = command_q;
        *target_r = command_r;
        return;
    }
    *target_q = saturated_torque(command_q, a->max_pitch_torque);
    *target_r = saturated_torque(command_r, a->max_yaw_torque);
}

/* tau_q, tau_r applied ``elapsed`` into a communication step over which the commands are
 * held, the applied torques having been start_q, start_r at its start (used only with the
 * rate limit on). */
void applied_torques(const ActuatorsParameters *a, double start_q, double start_r, double command_q,
                     double command_r, double elapsed, double *tau_q, double *tau_r)
{
    double target_q, target_r;
    actuator_targets(a, command_q, command_r, &target_q, &target_r);
    if (!a->rate_limit_enabled) {
        *tau_q = target_q;
        *tau_r = target_r;
        return;
    }
    *tau_q = rate_limited_torque(start_q, target_q, a->max_pitch_torque_rate, elapsed);
    *tau_r = rate_limited_torque(start_r, target_r, a->max_yaw_torque_rate, elapsed);
}

/* The moments (after the step's start, ascending, inside (0, step)) where an applied torque
 * has a kink: where a rate-limited ramp reaches its target; written to ``kinks``, their
 * number returned. None without the rate limit; kinks within KINK_TOLERANCE * step of an end
 * of the step or of each other count once or not at all. */
size_t torque_kinks(const ActuatorsParameters *a, double start_q, double start_r, double command_q,
                    double command_r, double step, double kinks[MAX_TORQUE_KINKS])
{
    double target_q, target_r, candidates[MAX_TORQUE_KINKS];
    const double tolerance = KINK_TOLERANCE * step;
    size_t count = 0, i;
    if (!a->rate_limit_enabled) return 0;
    actuator_targets(a, command_q, command_r, &target_q, &target_r);
    candidates[0] = rate_limit_kink(start_q, target_q, a->max_pitch_torque_rate);
    candidates[1] = rate_limit_kink(start_r, target_r, a->max_yaw_torque_rate);
    if (candidates[1] < candidates[0]) {
        const double first = candidates[1];
        candidates[1] = candidates[0];
        candidates[0] = first;
    }
    for (i = 0; i < MAX_TORQUE_KINKS; i++) {
        const double kink = candidates[i];
        if (tolerance < kink && kink < step - tolerance && (count == 0 || kink - kinks[count - 1] > tolerance)) {
            kinks[count++] = kink;
        }
    }
    return count;
}
