/* SpController's internal state (SpController.internal_fields): guidance and the ESO,
 * declared as internal_state.h describes. */
#ifndef AUV_SP_CONTROLLER_MODEL_H
#define AUV_SP_CONTROLLER_MODEL_H

#include "path_controller.h"
#include "sp_law.h"

typedef struct {
    PathControllerState guidance;
    SpLawState law;
} ModelInternal;

#endif
