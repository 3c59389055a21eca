/* BacksteppingAntiWindupController's internal state (its internal_fields): the backstepping
 * controller's, and the actuator model of its command limiting (actuator_model.h). */
#ifndef AUV_BACKSTEPPING_ANTI_WINDUP_MODEL_H
#define AUV_BACKSTEPPING_ANTI_WINDUP_MODEL_H

#include "actuator_model.h"
#include "backstepping_law.h"
#include "path_controller.h"

typedef struct {
    PathControllerState guidance;
    BacksteppingLawState law;
    ActuatorModelState actuators;
} ModelInternal;

#endif
