/* SpController: the singular perturbation path-following controller, the twin of
 * controller_fmu/SpController.py. The law's hooks are the SP law's glue (sp_law.c). */
#include "model.h"

const StateField MODEL_INTERNAL_FIELDS[] = {PATH_CONTROLLER_STATE(GUIDANCE_STATE_FIELD)
                                            SP_LAW_STATE(LAW_STATE_FIELD)};
const size_t MODEL_INTERNAL_FIELD_COUNT = sizeof MODEL_INTERNAL_FIELDS / sizeof MODEL_INTERNAL_FIELDS[0];

void law_initialize(ModelInstance *instance)
{
    sp_law_initialize(instance);
}

void law_calculated_parameters(ModelInstance *instance)
{
    sp_law_calculated_parameters(instance);
}

void law_apply(ModelInstance *instance, const PathPoint *point, const PathErrors *errors,
               double q_initial, double r_initial)
{
    sp_law_apply(instance, point, errors, q_initial, r_initial);
}

void law_advance(ModelInstance *instance, double step)
{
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

/* The ESO's rates, sp_torques' xi_q_rate and xi_r_rate: what sp_law_advance steps with. */
void law_derivatives(ModelInstance *instance, double derivatives[])
{
    derivatives[0] = instance->s.internal.law.rates[0];
    derivatives[1] = instance->s.internal.law.rates[1];
}
