/* The controllers' common FMU behaviour, the twin of PathFollowingController in
 * controller_fmu/path_controller.py: the law's region of validity, guidance with helix angle
 * unwrapping, the start-time references; the law itself is behind the law_* hooks.
 *
 * In co-simulation the law is sampled: evaluated at each communication point, its integrators
 * stepped over the step with the rates of that point. In Model Exchange it is continuous in
 * time: the torques follow the states and inputs at every instant, the law's integrators are
 * the solver's states with the same rates as derivatives; the start-time references latch at
 * the first event with a path point, and the helix angle unwraps from one accepted step to
 * the next (fmi2CompletedIntegratorStep), as from one communication point to the next. */
#include <math.h>
#include <stdio.h>

#include "model.h"

bool model_initialize(ModelInstance *instance, char *why, size_t why_size)
{
    PathControllerState *guidance = &instance->s.internal.guidance;
    (void)why;
    (void)why_size;
    guidance->has_phi_previous = guidance->has_phi_0 = guidance->has_initial_rates = false;
    guidance->not_engaged = false;
    law_initialize(instance);
    return true;
}

bool model_compute_outputs(ModelInstance *instance, char *why, size_t why_size)
{
    ModelValues *values = &instance->s.values;
    PathControllerState *guidance = &instance->s.internal.guidance;
    PathPoint point;
    PathErrors errors;
    double phi;
    law_calculated_parameters(instance);
    if (fabs(cos(values->theta)) < values->controller_numerics.min_cos_theta) {
        char theta_text[48], cos_text[48], bound_text[48];
        format_repr(values->theta, theta_text, sizeof theta_text);
        format_g(fabs(cos(values->theta)), "%.3g", cos_text, sizeof cos_text);
        format_g(values->controller_numerics.min_cos_theta, "%g", bound_text, sizeof bound_text);
        snprintf(why, why_size, "input theta = %s rad: |cos theta| = %s is outside the law's region "
                 "|cos theta| > min_cos_theta = %s", theta_text, cos_text, bound_text);
        return false;
    }
    /* Before its first step with a measurable state the controller is not engaged: a master
     * that starts its connectors at zero (fmpy's simulate_ssp) puts the vehicle on the helix
     * axis at speed 0, which is "nothing measured yet", not a state to refuse. Once engaged,
     * the same inputs are refused by the guidance as before. */
    guidance->not_engaged = !guidance->has_phi_0
        && path_point_undefined(&values->path, values->x, values->y, values->u, values->w, why, why_size);
    if (guidance->not_engaged) {
        char time_text[48];
        format_g(instance->s.time, "%g", time_text, sizeof time_text);
        log_status(instance, STATUS_WARNING, "inputs at t = %s s give no path point (%s): the controller is "
                   "not engaged yet, torques are 0 and its references latch at the first step with a "
                   "measurable state", time_text, why);
        zero_outputs(instance);
        values->yaw_error_wrap = 1.0; /* no yaw error yet: nowhere near its jump */
        return true;
    }
    if (!follow_path(&values->path, values->x, values->y, values->z, values->theta, values->psi, values->u,
                     values->v, values->w, values->q, values->r,
                     guidance->has_phi_previous ? &guidance->phi_previous : NULL,
                     guidance->has_phi_0 ? &guidance->phi_0 : NULL, &point, &errors, &phi, why, why_size)) {
        return false;
    }
    guidance->phi = phi;
    values->e_v = errors.e_v;
    values->e_h = errors.e_h;
    values->theta_e = errors.theta_e;
    values->psi_e = errors.psi_e;
    values->yaw_error_wrap = yaw_error_wrap_indicator(values->psi - point.psi);
    /* Before the first step, the start-time references are the current inputs. */
    law_apply(instance, &point, &errors, guidance->has_initial_rates ? guidance->q_initial : values->q,
              guidance->has_initial_rates ? guidance->r_initial : values->r);
    return true;
}

/* The point of the last output evaluation is the one the controller moves on from: the start
 * references latch at the first (the controller engages), phi unwraps from it. False if the
 * controller is not engaged yet (nothing latched). */
static bool accept_point(ModelInstance *instance)
{
    PathControllerState *guidance = &instance->s.internal.guidance;
    if (guidance->not_engaged) {
        return false; /* nothing latched, no law state integrated: it engages at a later step */
    }
    if (!guidance->has_phi_0) {
        guidance->phi_0 = guidance->phi;
        guidance->q_initial = instance->s.values.q;
        guidance->r_initial = instance->s.values.r;
        guidance->has_phi_0 = guidance->has_initial_rates = true;
    }
    guidance->phi_previous = guidance->phi;
    guidance->has_phi_previous = true;
    return true;
}

bool model_advance(ModelInstance *instance, double time, double step, char *why, size_t why_size)
{
    (void)time;
    (void)why;
    (void)why_size;
    if (accept_point(instance)) law_advance(instance, step);
    return true;
}

/* ------------------------------------------------------------------ Model Exchange */

void model_get_states(const ModelInstance *instance, double states[])
{
    law_get_states(instance, states);
}

bool model_set_states(ModelInstance *instance, const double states[], char *why, size_t why_size)
{
    (void)why;
    (void)why_size;
    law_set_states(instance, states);
    return true;
}

/* The law's rates; none before it engages (its integrators wait, as in co-simulation). */
bool model_derivatives(ModelInstance *instance, double derivatives[], char *why, size_t why_size)
{
    size_t i;
    (void)why;
    (void)why_size;
    if (instance->s.internal.guidance.not_engaged) {
        for (i = 0; i < MODEL_STATE_COUNT; i++) derivatives[i] = 0.0;
        return true;
    }
    law_derivatives(instance, derivatives);
    return true;
}

/* The one switching of the law: psi_e, wrapped into (-pi, pi], jumps by 2 pi where psi - psi_p
 * passes an odd multiple of pi, and with it the yaw torque. */
void model_event_indicators(ModelInstance *instance, double indicators[])
{
    indicators[0] = instance->s.values.yaw_error_wrap;
}

bool model_update_discrete_states(ModelInstance *instance, EventInfo *info, char *why, size_t why_size)
{
    (void)info; /* no time events: the law is continuous in time */
    (void)why;
    (void)why_size;
    accept_point(instance);
    return true;
}

bool model_completed_integrator_step(ModelInstance *instance, char *why, size_t why_size)
{
    (void)why;
    (void)why_size;
    accept_point(instance);
    return true;
}
