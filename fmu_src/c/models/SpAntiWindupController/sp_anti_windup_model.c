/* SpAntiWindupController: the SP controller with command limiting and an ESO fed the applied
 * torque, the twin of controller_fmu/SpAntiWindupController.py. The SP law's glue (sp_law.c),
 * then the actuator model (actuator_model.c) with anti_windup.c's step on its commands. */
#include "anti_windup.h"
#include "model.h"

const StateField MODEL_INTERNAL_FIELDS[] = {PATH_CONTROLLER_STATE(GUIDANCE_STATE_FIELD)
                                            SP_LAW_STATE(LAW_STATE_FIELD)
                                            ACTUATOR_MODEL_STATE(ACTUATOR_STATE_FIELD)};
const size_t MODEL_INTERNAL_FIELD_COUNT = sizeof MODEL_INTERNAL_FIELDS / sizeof MODEL_INTERNAL_FIELDS[0];

void law_initialize(ModelInstance *instance)
{
    sp_law_initialize(instance);
    actuator_model_initialize(instance);
}

void law_calculated_parameters(ModelInstance *instance)
{
    sp_law_calculated_parameters(instance);
}

void law_apply(ModelInstance *instance, const PathPoint *point, const PathErrors *errors,
               double q_initial, double r_initial)
{
    sp_law_apply(instance, point, errors, q_initial, r_initial);
    actuator_model_limit_commands(instance);
}

void law_advance(ModelInstance *instance, double step)
{
    const double inertias[2] = {instance->s.values.model.m55, instance->s.values.model.m66};
    actuator_model_integral_rates(instance, limited_torque_step, instance->s.internal.law.rates, inertias, step);
    sp_law_advance(instance, step);
}

void law_get_states(const ModelInstance *instance, double states[])
{
    sp_law_get_states(instance, states);
}

void law_set_states(ModelInstance *instance, const double states[])
{
    sp_law_set_states(instance, states);
}

/* The ESO fed the applied torque (actuator_model_continuous_rates). */
void law_derivatives(ModelInstance *instance, double derivatives[])
{
    const double inertias[2] = {instance->s.values.model.m55, instance->s.values.model.m66};
    actuator_model_continuous_rates(instance, applied_torque_eso_rate, instance->s.internal.law.rates, inertias,
                                    derivatives);
}
