/* SpController's internal state (SpController.internal_state): guidance and the ESO. */
#ifndef AUV_SP_CONTROLLER_MODEL_H
#define AUV_SP_CONTROLLER_MODEL_H

#include "path_controller.h"

typedef struct {
    double xi_q, xi_r;       /* ESO states (rad/s) */
    double rates[2];         /* their rates at the last output evaluation (rad/s^2) */
} SpLawState;

typedef struct {
    PathControllerState guidance;
    SpLawState law;
} ModelInternal;

#endif
