/* SpAntiWindupController's internal state (SpAntiWindupController.internal_fields): the SP
 * controller's, and the actuator model of its command limiting (actuator_model.h). */
#ifndef AUV_SP_ANTI_WINDUP_MODEL_H
#define AUV_SP_ANTI_WINDUP_MODEL_H

#include "actuator_model.h"
#include "path_controller.h"
#include "sp_law.h"

typedef struct {
    PathControllerState guidance;
    SpLawState law;
    ActuatorModelState actuators;
} ModelInternal;

#endif
