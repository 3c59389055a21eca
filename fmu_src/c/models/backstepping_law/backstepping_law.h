/* The backstepping law's FMU glue, shared by the controllers built on it (backstepping_model.c,
 * backstepping_anti_windup_model.c; the twin of BacksteppingController's methods, which
 * BacksteppingAntiWindupController inherits): the disturbance estimates, declared as
 * internal_state.h describes, and the law on them. Each model's ModelInternal holds it as ``law``. */
#ifndef AUV_BACKSTEPPING_LAW_H
#define AUV_BACKSTEPPING_LAW_H

#include "guidance.h"
#include "internal_state.h"

/* Integrator states of the law and their rates: extreme (finite) inputs can overflow them. */
#define BACKSTEPPING_LAW_STATE(FIELD)                                                              \
    FIELD(REAL, estimates, [2])      /* d_q, d_r estimates (N m), integrator states of the law */  \
    FIELD(REAL, estimate_rates, [2]) /* their rates at the last output evaluation (N m/s) */

typedef struct {
    BACKSTEPPING_LAW_STATE(STATE_MEMBER)
} BacksteppingLawState;

struct ModelInstance;
void backstepping_law_initialize(struct ModelInstance *instance);
void backstepping_law_apply(struct ModelInstance *instance, const PathPoint *point, const PathErrors *errors);
void backstepping_law_advance(struct ModelInstance *instance, double step);
/* The Model Exchange states: the estimates. */
void backstepping_law_get_states(const struct ModelInstance *instance, double states[]);
void backstepping_law_set_states(struct ModelInstance *instance, const double states[]);

#endif
