/* BacksteppingAntiWindupController: the backstepping controller with command limiting and
 * back-calculated disturbance estimates, the twin of
 * controller_fmu/BacksteppingAntiWindupController.py. The backstepping law's glue
 * (backstepping_law.c), then anti_windup.c on its commands. */
#include "actuators.h"
#include "anti_windup.h"
#include "model.h"

const StateField MODEL_INTERNAL_FIELDS[] = {PATH_CONTROLLER_STATE(GUIDANCE_STATE_FIELD)
                                            BACKSTEPPING_LAW_STATE(LAW_STATE_FIELD)
                                            ACTUATOR_MODEL_STATE(ACTUATOR_STATE_FIELD)};
const size_t MODEL_INTERNAL_FIELD_COUNT = sizeof MODEL_INTERNAL_FIELDS / sizeof MODEL_INTERNAL_FIELDS[0];

void law_initialize(ModelInstance *instance)
{
    backstepping_law_initialize(instance);
    /* the paper's tau_q(0) = tau_r(0) = 0, where the plant's limiter starts */
    instance->s.internal.actuators.applied[0] = instance->s.internal.actuators.applied[1] = 0.0;
}

void law_calculated_parameters(ModelInstance *instance)
{
    (void)instance; /* the backstepping law has no calculated parameter */
}

void law_apply(ModelInstance *instance, const PathPoint *point, const PathErrors *errors,
               double q_initial, double r_initial)
{
    ModelValues *values = &instance->s.values;
    ActuatorModelState *actuators = &instance->s.internal.actuators;
    (void)q_initial;
    (void)r_initial;
    backstepping_law_apply(instance, point, errors);
    actuators->law_commands[0] = values->tau_q_law = values->tau_q;
    actuators->law_commands[1] = values->tau_r_law = values->tau_r;
    values->tau_q = saturated_torque(values->tau_q, values->sp_anti_windup.pitch_torque_limit);
    values->tau_r = saturated_torque(values->tau_r, values->sp_anti_windup.yaw_torque_limit);
}

void law_advance(ModelInstance *instance, double step)
{
    const ModelValues *values = &instance->s.values;
    const SpAntiWindupParameters *limits = &values->sp_anti_windup;
    ActuatorModelState *actuators = &instance->s.internal.actuators;
    double *rates = instance->s.internal.law.estimate_rates;
    actuators->applied[0] = limited_estimate_step(actuators->law_commands[0], actuators->applied[0], rates[0],
                                                  limits->pitch_torque_limit, limits->pitch_torque_rate_limit,
                                                  values->backstepping_gains.pitch_integral_frequency, step,
                                                  &rates[0]);
    actuators->applied[1] = limited_estimate_step(actuators->law_commands[1], actuators->applied[1], rates[1],
                                                  limits->yaw_torque_limit, limits->yaw_torque_rate_limit,
                                                  values->backstepping_gains.yaw_integral_frequency, step,
                                                  &rates[1]);
    backstepping_law_advance(instance, step);
}

void law_get_states(const ModelInstance *instance, double states[])
{
    backstepping_law_get_states(instance, states);
}

void law_set_states(ModelInstance *instance, const double states[])
{
    backstepping_law_set_states(instance, states);
}

/* The estimates back-calculated from the applied torque, which in continuous time is the
 * limited command itself: the actuator model's rate limit needs a command held over a step,
 * which Model Exchange does not have (as for the saturation-aware SP controller). */
void law_derivatives(ModelInstance *instance, double derivatives[])
{
    const ModelValues *values = &instance->s.values;
    const SpAntiWindupParameters *limits = &values->sp_anti_windup;
    const double *commands = instance->s.internal.actuators.law_commands;
    const double *rates = instance->s.internal.law.estimate_rates;
    derivatives[0] = back_calculated_estimate_rate(rates[0], saturated_torque(commands[0], limits->pitch_torque_limit),
                                                   commands[0], values->backstepping_gains.pitch_integral_frequency);
    derivatives[1] = back_calculated_estimate_rate(rates[1], saturated_torque(commands[1], limits->yaw_torque_limit),
                                                   commands[1], values->backstepping_gains.yaw_integral_frequency);
}
