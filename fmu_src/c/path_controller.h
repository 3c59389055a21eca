/* What the SP and the backstepping controller FMUs share (the twin of
 * controller_fmu/path_controller.py): the guidance state and the law hooks each controller's
 * model file implements. */
#ifndef AUV_PATH_CONTROLLER_H
#define AUV_PATH_CONTROLLER_H

#include <stdbool.h>

#include "guidance.h"

/* Helix angle unwrapping, the start of the arc length and the rates at the start time;
 * the has_* flags are Python's ``is not None``. */
typedef struct {
    double phi, phi_previous, phi_0, q_initial, r_initial;
    bool has_phi_previous, has_phi_0, has_initial_rates;
    bool not_engaged; /* the last output evaluation, before start, had no path point */
} PathControllerState;

struct ModelInstance;
void law_initialize(struct ModelInstance *instance);
/* The law's calculated parameters (SP: k8, k10), from parameters alone: set at every output
 * evaluation, engaged or not, refused or not. */
void law_calculated_parameters(struct ModelInstance *instance);
void law_apply(struct ModelInstance *instance, const PathPoint *point, const PathErrors *errors,
               double q_initial, double r_initial);
void law_advance(struct ModelInstance *instance, double step);

#endif
