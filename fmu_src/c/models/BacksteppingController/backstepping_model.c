/* BacksteppingController: the backstepping path-following controller, the twin of
 * controller_fmu/BacksteppingController.py. Maps the FMI variables onto backstepping.c. */
#include "backstepping.h"
#include "model.h"

const StateField MODEL_INTERNAL_FIELDS[] = {PATH_CONTROLLER_STATE(GUIDANCE_STATE_FIELD)
                                            BACKSTEPPING_LAW_STATE(LAW_STATE_FIELD)};
const size_t MODEL_INTERNAL_FIELD_COUNT = sizeof MODEL_INTERNAL_FIELDS / sizeof MODEL_INTERNAL_FIELDS[0];

void law_initialize(ModelInstance *instance)
{
    instance->s.internal.law.estimates[0] = instance->s.internal.law.estimates[1] = 0.0;
}

void law_calculated_parameters(ModelInstance *instance)
{
    (void)instance; /* the backstepping law has no calculated parameter */
}

void law_apply(ModelInstance *instance, const PathPoint *point, const PathErrors *errors,
               double q_initial, double r_initial)
{
    ModelValues *values = &instance->s.values;
    BacksteppingLawState *law = &instance->s.internal.law;
    BacksteppingTorques torques;
    (void)q_initial;
    (void)r_initial;
    torques = backstepping_torques(&values->model, &values->backstepping_gains, values->theta, values->u,
                                   values->v, values->w, values->q, values->r, errors, point, law->estimates[0],
                                   law->estimates[1]);
    values->tau_q = torques.tau_q;
    values->tau_r = torques.tau_r;
    values->d_q_estimate = law->estimates[0];
    values->d_r_estimate = law->estimates[1];
    law->estimate_rates[0] = torques.d_q_estimate_rate;
    law->estimate_rates[1] = torques.d_r_estimate_rate;
}

void law_advance(ModelInstance *instance, double step)
{
    /* The controller samples its inputs: the estimates integrate them held over the step. */
    BacksteppingLawState *law = &instance->s.internal.law;
    law->estimates[0] = law->estimates[0] + step * law->estimate_rates[0];
    law->estimates[1] = law->estimates[1] + step * law->estimate_rates[1];
}

void law_get_states(const ModelInstance *instance, double states[])
{
    states[0] = instance->s.internal.law.estimates[0];
    states[1] = instance->s.internal.law.estimates[1];
}

void law_set_states(ModelInstance *instance, const double states[])
{
    instance->s.internal.law.estimates[0] = states[0];
    instance->s.internal.law.estimates[1] = states[1];
}

/* disturbance_estimate_rate of backstepping_torques: what law_advance steps with. */
void law_derivatives(ModelInstance *instance, double derivatives[])
{
    derivatives[0] = instance->s.internal.law.estimate_rates[0];
    derivatives[1] = instance->s.internal.law.estimate_rates[1];
}
