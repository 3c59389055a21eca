/* What the SP and the backstepping controller FMUs share (the twin of
 * controller_fmu/path_controller.py): the guidance state and the law hooks each controller's
 * model file implements. */
#ifndef AUV_PATH_CONTROLLER_H
#define AUV_PATH_CONTROLLER_H

#include <stdbool.h>

#include "guidance.h"
#include "internal_state.h"

/* Helix angle unwrapping, the start of the arc length and the rates at the start time,
 * declared as internal_state.h describes; the has_* flags are Python's ``is not None``. The
 * angles come from finite inputs through the guidance, the rates are inputs: all finite. */
#define PATH_CONTROLLER_STATE(FIELD)                                                               \
    FIELD(FINITE_REAL, phi, )                                                                      \
    FIELD(FINITE_REAL, phi_previous, )                                                             \
    FIELD(FINITE_REAL, phi_0, )                                                                    \
    FIELD(FINITE_REAL, q_initial, )                                                                \
    FIELD(FINITE_REAL, r_initial, )                                                                \
    FIELD(FLAG, has_phi_previous, )                                                                \
    FIELD(FLAG, has_phi_0, )                                                                       \
    FIELD(FLAG, has_initial_rates, )                                                               \
    FIELD(FLAG, not_engaged, ) /* the last output evaluation, before start, had no path point */

typedef struct {
    PATH_CONTROLLER_STATE(STATE_MEMBER)
} PathControllerState;

/* The rows of MODEL_INTERNAL_FIELDS for a controller's ModelInternal {guidance, law}. */
#define GUIDANCE_STATE_FIELD(kind, name, dimensions) STATE_FIELD_IN(guidance, kind, name, dimensions)
#define LAW_STATE_FIELD(kind, name, dimensions) STATE_FIELD_IN(law, kind, name, dimensions)

struct ModelInstance;
void law_initialize(struct ModelInstance *instance);
/* The law's calculated parameters (SP: k8, k10), from parameters alone: set at every output
 * evaluation, engaged or not, refused or not. */
void law_calculated_parameters(struct ModelInstance *instance);
void law_apply(struct ModelInstance *instance, const PathPoint *point, const PathErrors *errors,
               double q_initial, double r_initial);
void law_advance(struct ModelInstance *instance, double step);
/* Model Exchange: the law's continuous states (the integrators law_advance steps in
 * co-simulation), in the order of the registry's continuous states, and their derivatives at
 * the last law_apply. */
void law_get_states(const struct ModelInstance *instance, double states[]);
void law_set_states(struct ModelInstance *instance, const double states[]);
void law_derivatives(struct ModelInstance *instance, double derivatives[]);

#endif
