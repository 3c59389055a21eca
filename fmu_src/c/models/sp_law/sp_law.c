/* The SP law's FMU glue: see sp_law.h. Maps the FMI variables onto sp_controller.c. */
#include "model.h"
#include "sp_controller.h"

void sp_law_initialize(ModelInstance *instance)
{
    instance->s.internal.law.xi_q = instance->s.internal.law.xi_r = 0.0;
}

void sp_law_calculated_parameters(ModelInstance *instance)
{
    ModelValues *values = &instance->s.values;
    values->k8 = pitch_cross_gain(values->model.m11, values->model.m33, values->model.m55,
                                  values->model.surge_speed);
    values->k10 = yaw_cross_gain(values->model.m11, values->model.m22, values->model.m66,
                                 values->model.surge_speed);
}

void sp_law_apply(ModelInstance *instance, const PathPoint *point, const PathErrors *errors,
                  double q_initial, double r_initial)
{
    ModelValues *values = &instance->s.values;
    SpLawState *law = &instance->s.internal.law;
    SpTorques torques;
    torques = sp_torques(&values->model, &values->sp_gains, values->k8, values->k10, values->theta,
                         values->u, values->v, values->w, values->q, values->r, errors, point, law->xi_q,
                         law->xi_r, q_initial, r_initial);
    values->tau_q = torques.tau_q;
    values->tau_r = torques.tau_r;
    values->tau_q2 = torques.tau_q2;
    values->tau_r2 = torques.tau_r2;
    law->rates[0] = torques.xi_q_rate;
    law->rates[1] = torques.xi_r_rate;
    values->xi_q = law->xi_q;
    values->xi_r = law->xi_r;
}

void sp_law_advance(ModelInstance *instance, double step)
{
    /* The controller samples its inputs: the ESO integrates them held over the step. */
    SpLawState *law = &instance->s.internal.law;
    law->xi_q += step * law->rates[0];
    law->xi_r += step * law->rates[1];
}

void sp_law_get_states(const ModelInstance *instance, double states[])
{
    states[0] = instance->s.internal.law.xi_q;
    states[1] = instance->s.internal.law.xi_r;
}

void sp_law_set_states(ModelInstance *instance, const double states[])
{
    instance->s.internal.law.xi_q = states[0];
    instance->s.internal.law.xi_r = states[1];
}
