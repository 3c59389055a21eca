/* AuvPlant's internal state (AuvPlant.internal_fields): the integrator state and the rate
 * limiter's, the torques applied at the current time, and in Model Exchange the noise slot
 * held since the last event (its discrete state); declared as internal_state.h describes. */
#ifndef AUV_PLANT_MODEL_H
#define AUV_PLANT_MODEL_H

#include "internal_state.h"
#include "plant.h"

/* advance refuses a step whose state is not finite, so the state always is; the applied
 * torques are the finite commands, saturated and rate-limited */
#define AUV_PLANT_STATE(FIELD)                                                                     \
    FIELD(FINITE_REAL, state, [STATE_SIZE]) /* x, y, z, theta, psi, v, w, q, r */                  \
    FIELD(FINITE_REAL, applied_q, )         /* N m: tau_q, tau_r applied at the current time */     \
    FIELD(FINITE_REAL, applied_r, )                                                                \
    FIELD(FINITE_REAL, held_slot, ) /* Model Exchange: the noise slot (index) of the last event */

typedef struct {
    AUV_PLANT_STATE(STATE_MEMBER)
} ModelInternal;

#endif
