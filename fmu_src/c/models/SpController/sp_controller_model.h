/* SpController's internal state (SpController.internal_fields): guidance and the ESO,
 * declared as internal_state.h describes. */
#ifndef AUV_SP_CONTROLLER_MODEL_H
#define AUV_SP_CONTROLLER_MODEL_H

#include "path_controller.h"

/* Integrator states of the law and their rates: extreme (finite) inputs can overflow them. */
#define SP_LAW_STATE(FIELD)                                                                        \
    FIELD(REAL, xi_q, )     /* ESO states (rad/s) */                                               \
    FIELD(REAL, xi_r, )                                                                            \
    FIELD(REAL, rates, [2]) /* their rates at the last output evaluation (rad/s^2) */

typedef struct {
    SP_LAW_STATE(STATE_MEMBER)
} SpLawState;

typedef struct {
    PathControllerState guidance;
    SpLawState law;
} ModelInternal;

#endif
