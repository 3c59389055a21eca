/* BacksteppingController's internal state (its internal_fields): guidance and the
 * disturbance estimates, declared as internal_state.h describes. */
#ifndef AUV_BACKSTEPPING_MODEL_H
#define AUV_BACKSTEPPING_MODEL_H

#include "path_controller.h"

/* Integrator states of the law and their rates: extreme (finite) inputs can overflow them. */
#define BACKSTEPPING_LAW_STATE(FIELD)                                                              \
    FIELD(REAL, estimates, [2])      /* d_q, d_r estimates (N m), integrator states of the law */  \
    FIELD(REAL, estimate_rates, [2]) /* their rates at the last output evaluation (N m/s) */

typedef struct {
    BACKSTEPPING_LAW_STATE(STATE_MEMBER)
} BacksteppingLawState;

typedef struct {
    PathControllerState guidance;
    BacksteppingLawState law;
} ModelInternal;

#endif
