/* AuvPlant: the 5-DOF underactuated AUV of Lei, Li & Pang (2021), the twin of
 * plant_fmu/AuvPlant.py. Maps the FMI variables (model_variables.h, generated from that
 * class's ``variables``) onto plant.c and integrator.c; the math lives there.
 *
 * In Model Exchange the nine states are the solver's and plant_derivatives, the function the
 * co-simulation's RK4 integrates, is the right-hand side. The noise is a discrete state there:
 * the slot's values held from one time event to the next, an event at every slot boundary. The
 * rate limit is refused: it ramps toward a command held over a communication step, which Model
 * Exchange does not have. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "actuators.h"
#include "integrator.h"
#include "model.h"

const StateField MODEL_INTERNAL_FIELDS[] = {AUV_PLANT_STATE(STATE_FIELD)};
const size_t MODEL_INTERNAL_FIELD_COUNT = sizeof MODEL_INTERNAL_FIELDS / sizeof MODEL_INTERNAL_FIELDS[0];

static bool noise_active(const ModelValues *values)
{
    return values->disturbances.disturbance_enabled && values->disturbances.noise_enabled;
}

/* n_q, n_r of noise slot ``slot`` (zero when the noise is off). */
static void noise_of_slot(const ModelValues *values, int64_t slot, double *noise_q, double *noise_r)
{
    if (!noise_active(values)) {
        *noise_q = *noise_r = 0.0;
        return;
    }
    noise_values(values->disturbances.noise_distribution, values->disturbances.noise_seed, slot, noise_q,
                 noise_r);
}

/* n_q, n_r of the noise slot holding ``time`` (zero when the noise is off). */
static void noise_at(const ModelValues *values, double time, double *noise_q, double *noise_r)
{
    noise_of_slot(values, noise_active(values) ? noise_slot_index(time, values->disturbances.noise_slot) : 0,
                  noise_q, noise_r);
}

/* The noise acting now: in Model Exchange after initialization the slot held since the last
 * event (at a slot's end, before its event, the solver still integrates that slot), else the
 * slot of the current time. */
static void current_noise(const ModelInstance *instance, double *noise_q, double *noise_r)
{
    if (instance->model_exchange && is_running(instance)) {
        noise_of_slot(&instance->s.values, (int64_t)instance->s.internal.held_slot, noise_q, noise_r);
    } else {
        noise_at(&instance->s.values, instance->s.time, noise_q, noise_r);
    }
}

static void initial_state(const ModelValues *values, double state[STATE_SIZE])
{
    const InitialStateParameters *initial = &values->initial_state;
    state[STATE_X] = initial->x0;
    state[STATE_Y] = initial->y0;
    state[STATE_Z] = initial->z0;
    state[STATE_THETA] = initial->theta0;
    state[STATE_PSI] = initial->psi0;
    state[STATE_V] = initial->v0;
    state[STATE_W] = initial->w0;
    state[STATE_Q] = initial->q0;
    state[STATE_R] = initial->r0;
}

/* The kinematics [1] are singular at |cos theta| -> 0: refuse below plant_min_cos_theta. */
static bool check_pitch(const ModelValues *values, const double state[STATE_SIZE], double time,
                        char *why, size_t why_size)
{
    const double theta = state[STATE_THETA];
    char theta_text[48], time_text[48], cos_text[48], bound_text[48];
    if (!(fabs(cos(theta)) < values->plant_numerics.plant_min_cos_theta)) return true;
    format_repr(theta, theta_text, sizeof theta_text);
    format_g(time, "%g", time_text, sizeof time_text);
    format_g(fabs(cos(theta)), "%.3g", cos_text, sizeof cos_text);
    format_g(values->plant_numerics.plant_min_cos_theta, "%g", bound_text, sizeof bound_text);
    snprintf(why, why_size, "pitch theta = %s rad at t = %s s: |cos theta| = %s is below "
             "plant_min_cos_theta = %s (the kinematics [1] are singular)",
             theta_text, time_text, cos_text, bound_text);
    return false;
}

bool model_initialize(ModelInstance *instance, char *why, size_t why_size)
{
    const ModelValues *values = &instance->s.values;
    initial_state(values, instance->s.internal.state);
    instance->s.internal.applied_q = instance->s.internal.applied_r = 0.0; /* tau_q(0) = tau_r(0) = 0 */
    instance->s.internal.held_slot = 0.0;
    if (instance->model_exchange && values->actuators.rate_limit_enabled) {
        snprintf(why, why_size, "rate_limit_enabled is true, and the rate limit ramps the applied torque toward "
                 "a command held over a communication step: in Model Exchange there is none (use the "
                 "co-simulation interface, or the saturation alone)");
        return false;
    }
    if (noise_active(values)) {
        if (noise_slot_problem(instance->s.time, values->disturbances.noise_slot, why, why_size)) return false;
        instance->s.internal.held_slot = (double)noise_slot_index(instance->s.time, values->disturbances.noise_slot);
    }
    return check_pitch(values, instance->s.internal.state, instance->s.time, why, why_size);
}

bool model_compute_outputs(ModelInstance *instance, char *why, size_t why_size)
{
    ModelValues *values = &instance->s.values;
    double state[STATE_SIZE], noise_q, noise_r;
    if (noise_active(values) && noise_slot_problem(instance->s.time, values->disturbances.noise_slot, why, why_size)) {
        return false;
    }
    /* In initialization mode the outputs follow the initial-state parameters as set. */
    if (is_running(instance)) {
        memcpy(state, instance->s.internal.state, sizeof state);
    } else {
        initial_state(values, state);
    }
    values->x = state[STATE_X];
    values->y = state[STATE_Y];
    values->z = state[STATE_Z];
    values->theta = state[STATE_THETA];
    values->psi = state[STATE_PSI];
    values->v = state[STATE_V];
    values->w = state[STATE_W];
    values->q = state[STATE_Q];
    values->r = state[STATE_R];
    values->u = values->model.surge_speed;
    current_noise(instance, &noise_q, &noise_r);
    plant_disturbances(&values->model, &values->disturbances, instance->s.time, state, noise_q, noise_r,
                       &values->d_q, &values->d_r);
    applied_torques(&values->actuators, instance->s.internal.applied_q, instance->s.internal.applied_r,
                    values->tau_q, values->tau_r, 0.0, &values->tau_q_applied, &values->tau_r_applied);
    return true;
}

/* The right-hand side of one integration piece: the commands held over the step, the
 * applied torques at its start (held ones, if they do not ramp), the noise of the piece. */
typedef struct {
    const ModelValues *values;
    double step_start, command_q, command_r, start_q, start_r, held_q, held_r, noise_q, noise_r;
} PieceContext;

static void enter_piece(void *context, double piece_start, double piece_length)
{
    PieceContext *piece = context;
    noise_at(piece->values, piece_start + 0.5 * piece_length, &piece->noise_q, &piece->noise_r);
}

static void derivatives(void *context, double time, const double *state, double *rate)
{
    const PieceContext *piece = context;
    double tau_q = piece->held_q, tau_r = piece->held_r;
    if (piece->values->actuators.rate_limit_enabled) {
        applied_torques(&piece->values->actuators, piece->start_q, piece->start_r, piece->command_q,
                        piece->command_r, time - piece->step_start, &tau_q, &tau_r);
    }
    plant_derivatives(&piece->values->model, &piece->values->disturbances, time, state, tau_q, tau_r,
                      piece->noise_q, piece->noise_r, rate);
}

bool model_advance(ModelInstance *instance, double time, double step, char *why, size_t why_size)
{
    static const char *const NAMES[STATE_SIZE] = {"x", "y", "z", "theta", "psi", "v", "w", "q", "r"};
    const ModelValues *values = &instance->s.values;
    ModelInternal *internal = &instance->s.internal;
    const double *slot = noise_active(values) ? &values->disturbances.noise_slot : NULL;
    PieceContext piece;
    DerivativesInPiece derivatives_in_piece;
    double state[STATE_SIZE], kinks[MAX_TORQUE_KINKS], applied_q, applied_r;
    size_t kink_count;
    int i;
    if (integration_work_problem(step, values->plant_numerics.integration_step, slot, why, why_size)
        || (slot != NULL && (noise_slot_problem(time, *slot, why, why_size)
                             || noise_slot_problem(time + step, *slot, why, why_size)))) {
        return false;
    }
    memset(&piece, 0, sizeof piece);
    piece.values = values;
    piece.step_start = time;
    piece.command_q = values->tau_q;
    piece.command_r = values->tau_r;
    piece.start_q = internal->applied_q;
    piece.start_r = internal->applied_r;
    /* the torques if they do not ramp */
    applied_torques(&values->actuators, piece.start_q, piece.start_r, piece.command_q, piece.command_r, 0.0,
                    &piece.held_q, &piece.held_r);
    kink_count = torque_kinks(&values->actuators, piece.start_q, piece.start_r, piece.command_q,
                              piece.command_r, step, kinks);
    derivatives_in_piece.enter_piece = enter_piece;
    derivatives_in_piece.derivatives = derivatives;
    derivatives_in_piece.context = &piece;
    memcpy(state, internal->state, sizeof state);
    integrate_state(state, STATE_SIZE, &derivatives_in_piece, time, step, values->plant_numerics.integration_step,
                    slot, kinks, kink_count);
    for (i = 0; i < STATE_SIZE; i++) {
        if (!isfinite(state[i])) {
            char start_text[48], end_text[48], value_text[48];
            size_t used;
            format_g(time, "%g", start_text, sizeof start_text);
            format_g(time + step, "%g", end_text, sizeof end_text);
            used = (size_t)snprintf(why, why_size, "the state became non-finite in [%s, %s] s: ",
                                    start_text, end_text);
            for (i = 0; i < STATE_SIZE && used < why_size; i++) {
                format_repr(state[i], value_text, sizeof value_text);
                used += (size_t)snprintf(why + used, why_size - used, "%s%s = %s", i ? ", " : "", NAMES[i],
                                         value_text);
            }
            return false;
        }
    }
    if (!check_pitch(values, state, time + step, why, why_size)) return false;
    applied_torques(&values->actuators, piece.start_q, piece.start_r, piece.command_q, piece.command_r, step,
                    &applied_q, &applied_r);
    memcpy(internal->state, state, sizeof state);
    internal->applied_q = applied_q;
    internal->applied_r = applied_r;
    return true;
}

/* ------------------------------------------------------------------ Model Exchange */

void model_get_states(const ModelInstance *instance, double states[])
{
    if (is_running(instance) || instance->s.mode == MODE_TERMINATED) {
        memcpy(states, instance->s.internal.state, sizeof instance->s.internal.state);
    } else {
        initial_state(&instance->s.values, states);
    }
}

bool model_set_states(ModelInstance *instance, const double states[], char *why, size_t why_size)
{
    (void)why;
    (void)why_size;
    memcpy(instance->s.internal.state, states, sizeof instance->s.internal.state);
    return true;
}

/* Eqs. [1], [2] with the disturbances: plant_derivatives under the torques applied now. */
bool model_derivatives(ModelInstance *instance, double derivatives[], char *why, size_t why_size)
{
    const ModelValues *values = &instance->s.values;
    double state[STATE_SIZE], noise_q, noise_r;
    (void)why;
    (void)why_size;
    model_get_states(instance, state);
    current_noise(instance, &noise_q, &noise_r);
    plant_derivatives(&values->model, &values->disturbances, instance->s.time, state, values->tau_q_applied,
                      values->tau_r_applied, noise_q, noise_r, derivatives);
    return true;
}

void model_event_indicators(ModelInstance *instance, double indicators[])
{
    (void)instance; /* none: the saturation is continuous, the noise's switching is in time */
    (void)indicators;
}

/* An event takes the noise slot of its time; the next event is the slot's end. */
bool model_update_discrete_states(ModelInstance *instance, EventInfo *info, char *why, size_t why_size)
{
    const ModelValues *values = &instance->s.values;
    double slot;
    if (!check_pitch(values, instance->s.internal.state, instance->s.time, why, why_size)) return false;
    if (!noise_active(values)) return true;
    if (noise_slot_problem(instance->s.time, values->disturbances.noise_slot, why, why_size)) return false;
    slot = (double)noise_slot_index(instance->s.time, values->disturbances.noise_slot);
    instance->s.internal.held_slot = slot;
    info->next_event_time_defined = true;
    info->next_event_time = (slot + 1.0) * values->disturbances.noise_slot;
    return true;
}

/* The co-simulation's refusal at a step's end, at an accepted step's. */
bool model_completed_integrator_step(ModelInstance *instance, char *why, size_t why_size)
{
    return check_pitch(&instance->s.values, instance->s.internal.state, instance->s.time, why, why_size);
}
