/* BacksteppingController's internal state (its internal_fields): guidance and the
 * disturbance estimates, declared as internal_state.h describes. */
#ifndef AUV_BACKSTEPPING_MODEL_H
#define AUV_BACKSTEPPING_MODEL_H

#include "backstepping_law.h"
#include "path_controller.h"

typedef struct {
    PathControllerState guidance;
    BacksteppingLawState law;
} ModelInternal;

#endif
