/* The actuator model of the saturation-aware controllers (SpAntiWindupController,
 * BacksteppingAntiWindupController): their internal state beside their law's, declared as
 * internal_state.h describes. */
#ifndef AUV_ACTUATOR_MODEL_H
#define AUV_ACTUATOR_MODEL_H

#include "path_controller.h"

/* The applied torques the actuator model expects (saturated: finite) and the law's commands. */
#define ACTUATOR_MODEL_STATE(FIELD)                                                                \
    FIELD(FINITE_REAL, applied, [2])                                                               \
    FIELD(REAL, law_commands, [2])

typedef struct {
    ACTUATOR_MODEL_STATE(STATE_MEMBER)
} ActuatorModelState;

#define ACTUATOR_STATE_FIELD(kind, name, dimensions) STATE_FIELD_IN(actuators, kind, name, dimensions)

#endif
