/* BacksteppingAntiWindupController: the backstepping controller with command limiting and
 * back-calculated disturbance estimates, the twin of
 * controller_fmu/BacksteppingAntiWindupController.py. The backstepping law's glue
 * (backstepping_law.c), then the actuator model (actuator_model.c) with anti_windup.c's step
 * on its commands. */
#include "anti_windup.h"
#include "model.h"

const StateField MODEL_INTERNAL_FIELDS[] = {PATH_CONTROLLER_STATE(GUIDANCE_STATE_FIELD)
                                            BACKSTEPPING_LAW_STATE(LAW_STATE_FIELD)
                                            ACTUATOR_MODEL_STATE(ACTUATOR_STATE_FIELD)};
const size_t MODEL_INTERNAL_FIELD_COUNT = sizeof MODEL_INTERNAL_FIELDS / sizeof MODEL_INTERNAL_FIELDS[0];

void law_initialize(ModelInstance *instance)
{
    backstepping_law_initialize(instance);
    actuator_model_initialize(instance);
}

void law_calculated_parameters(ModelInstance *instance)
{
    (void)instance; /* the backstepping law has no calculated parameter */
}

void law_apply(ModelInstance *instance, const PathPoint *point, const PathErrors *errors,
               double q_initial, double r_initial)
{
    (void)q_initial;
    (void)r_initial;
    backstepping_law_apply(instance, point, errors);
    actuator_model_limit_commands(instance);
}

void law_advance(ModelInstance *instance, double step)
{
    const BacksteppingGainsParameters *gains = &instance->s.values.backstepping_gains;
    const double frequencies[2] = {gains->pitch_integral_frequency, gains->yaw_integral_frequency};
    actuator_model_integral_rates(instance, limited_estimate_step, instance->s.internal.law.estimate_rates,
                                  frequencies, step);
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

/* The estimates back-calculated from the applied torque (actuator_model_continuous_rates). */
void law_derivatives(ModelInstance *instance, double derivatives[])
{
    const BacksteppingGainsParameters *gains = &instance->s.values.backstepping_gains;
    const double frequencies[2] = {gains->pitch_integral_frequency, gains->yaw_integral_frequency};
    actuator_model_continuous_rates(instance, back_calculated_estimate_rate, instance->s.internal.law.estimate_rates,
                                    frequencies, derivatives);
}
