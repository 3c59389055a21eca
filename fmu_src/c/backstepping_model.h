/* BacksteppingController's internal state (its internal_state): guidance and the
 * disturbance estimates. */
#ifndef AUV_BACKSTEPPING_MODEL_H
#define AUV_BACKSTEPPING_MODEL_H

#include "path_controller.h"

typedef struct {
    double estimates[2];      /* d_q, d_r estimates (N m), integrator states of the law */
    double estimate_rates[2]; /* their rates at the last output evaluation (N m/s) */
} BacksteppingLawState;

typedef struct {
    PathControllerState guidance;
    BacksteppingLawState law;
} ModelInternal;

#endif
