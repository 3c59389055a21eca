/* What the saturation-aware controllers add to their law: see actuator_model.h; the twin of
 * CommandLimiting in controller_fmu/path_controller.py. */
#include "actuators.h"
#include "model.h"

void actuator_model_initialize(ModelInstance *instance)
{
    /* the paper's tau_q(0) = tau_r(0) = 0, where the plant's limiter starts */
    instance->s.internal.actuators.applied[0] = instance->s.internal.actuators.applied[1] = 0.0;
}

void actuator_model_limit_commands(ModelInstance *instance)
{
    ModelValues *values = &instance->s.values;
    ActuatorModelState *actuators = &instance->s.internal.actuators;
    actuators->law_commands[0] = values->tau_q_law = values->tau_q;
    actuators->law_commands[1] = values->tau_r_law = values->tau_r;
    values->tau_q = saturated_torque(values->tau_q, values->sp_anti_windup.pitch_torque_limit);
    values->tau_r = saturated_torque(values->tau_r, values->sp_anti_windup.yaw_torque_limit);
}

void actuator_model_integral_rates(ModelInstance *instance, LimitedStep limited_step, double rates[2],
                                   const double scales[2], double step)
{
    const SpAntiWindupParameters *limits = &instance->s.values.sp_anti_windup;
    ActuatorModelState *actuators = &instance->s.internal.actuators;
    actuators->applied[0] = limited_step(actuators->law_commands[0], actuators->applied[0], rates[0],
                                         limits->pitch_torque_limit, limits->pitch_torque_rate_limit, scales[0], step,
                                         &rates[0]);
    actuators->applied[1] = limited_step(actuators->law_commands[1], actuators->applied[1], rates[1],
                                         limits->yaw_torque_limit, limits->yaw_torque_rate_limit, scales[1], step,
                                         &rates[1]);
}

void actuator_model_continuous_rates(const ModelInstance *instance, CorrectedRate corrected_rate, const double rates[2],
                                     const double scales[2], double derivatives[])
{
    const SpAntiWindupParameters *limits = &instance->s.values.sp_anti_windup;
    const double *commands = instance->s.internal.actuators.law_commands;
    derivatives[0] = corrected_rate(rates[0], saturated_torque(commands[0], limits->pitch_torque_limit), commands[0],
                                    scales[0]);
    derivatives[1] = corrected_rate(rates[1], saturated_torque(commands[1], limits->yaw_torque_limit), commands[1],
                                    scales[1]);
}
