/* What a model file (auv_plant_model.c, path_controller.c with sp_controller_model.c,
 * sp_anti_windup_model.c or backstepping_model.c) provides to the FMI layer: the three hooks of slave.TableSlave.
 * Each returns false with the reason in ``why`` (Python's StepRefused / ValueError message). */
#ifndef AUV_MODEL_H
#define AUV_MODEL_H

#include "fmi_common.h"

/* Called when initialization ends, with every parameter and input valid. */
bool model_initialize(ModelInstance *instance, char *why, size_t why_size);
/* Set the outputs (and calculated parameters) from the inputs and the internal state. */
bool model_compute_outputs(ModelInstance *instance, char *why, size_t why_size);
/* Advance the internal state from ``time`` by ``step``. */
bool model_advance(ModelInstance *instance, double time, double step, char *why, size_t why_size);

#endif
