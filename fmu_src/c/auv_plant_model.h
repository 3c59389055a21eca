/* AuvPlant's internal state (AuvPlant.internal_state): the integrator state. */
#ifndef AUV_PLANT_MODEL_H
#define AUV_PLANT_MODEL_H

#include "plant.h"

typedef struct {
    double state[STATE_SIZE]; /* x, y, z, theta, psi, v, w, q, r */
} ModelInternal;

#endif
