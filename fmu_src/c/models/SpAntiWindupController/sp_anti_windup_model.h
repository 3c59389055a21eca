/* SpAntiWindupController's internal state (SpAntiWindupController.internal_fields): the SP
 * controller's, and the actuator model of its command limiting, declared as internal_state.h
 * describes. */
#ifndef AUV_SP_ANTI_WINDUP_MODEL_H
#define AUV_SP_ANTI_WINDUP_MODEL_H

#include "path_controller.h"
#include "sp_law.h"

/* The applied torques the actuator model expects (saturated: finite) and the law's commands. */
#define ACTUATOR_MODEL_STATE(FIELD)                                                                \
    FIELD(FINITE_REAL, applied, [2])                                                               \
    FIELD(REAL, law_commands, [2])

typedef struct {
    ACTUATOR_MODEL_STATE(STATE_MEMBER)
} ActuatorModelState;

typedef struct {
    PathControllerState guidance;
    SpLawState law;
    ActuatorModelState actuators;
} ModelInternal;

#define ACTUATOR_STATE_FIELD(kind, name, dimensions) STATE_FIELD_IN(actuators, kind, name, dimensions)

#endif
