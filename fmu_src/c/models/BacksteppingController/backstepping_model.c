/* BacksteppingController: the backstepping path-following controller, the twin of
 * controller_fmu/BacksteppingController.py. The law's hooks are the backstepping law's glue
 * (backstepping_law.c). */
#include "model.h"

const StateField MODEL_INTERNAL_FIELDS[] = {PATH_CONTROLLER_STATE(GUIDANCE_STATE_FIELD)
                                            BACKSTEPPING_LAW_STATE(LAW_STATE_FIELD)};
const size_t MODEL_INTERNAL_FIELD_COUNT = sizeof MODEL_INTERNAL_FIELDS / sizeof MODEL_INTERNAL_FIELDS[0];

void law_initialize(ModelInstance *instance)
{
    backstepping_law_initialize(instance);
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
}

void law_advance(ModelInstance *instance, double step)
{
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

/* disturbance_estimate_rate of backstepping_torques: what law_advance steps with. */
void law_derivatives(ModelInstance *instance, double derivatives[])
{
    derivatives[0] = instance->s.internal.law.estimate_rates[0];
    derivatives[1] = instance->s.internal.law.estimate_rates[1];
}
