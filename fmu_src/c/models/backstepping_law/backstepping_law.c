/* The backstepping law's FMU glue: see backstepping_law.h. Maps the FMI variables onto
 * backstepping.c. */
#include "backstepping.h"
#include "model.h"

void backstepping_law_initialize(ModelInstance *instance)
{
    instance->s.internal.law.estimates[0] = instance->s.internal.law.estimates[1] = 0.0;
}

void backstepping_law_apply(ModelInstance *instance, const PathPoint *point, const PathErrors *errors)
{
    ModelValues *values = &instance->s.values;
    BacksteppingLawState *law = &instance->s.internal.law;
    BacksteppingTorques torques;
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

void backstepping_law_advance(ModelInstance *instance, double step)
{
    /* The controller samples its inputs: the estimates integrate them held over the step. */
    BacksteppingLawState *law = &instance->s.internal.law;
    law->estimates[0] = law->estimates[0] + step * law->estimate_rates[0];
    law->estimates[1] = law->estimates[1] + step * law->estimate_rates[1];
}

void backstepping_law_get_states(const ModelInstance *instance, double states[])
{
    states[0] = instance->s.internal.law.estimates[0];
    states[1] = instance->s.internal.law.estimates[1];
}

void backstepping_law_set_states(ModelInstance *instance, const double states[])
{
    instance->s.internal.law.estimates[0] = states[0];
    instance->s.internal.law.estimates[1] = states[1];
}
