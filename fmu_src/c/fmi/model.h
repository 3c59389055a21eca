/* What a model file (auv_plant_model.c, path_controller.c with sp_controller_model.c,
 * sp_anti_windup_model.c or backstepping_model.c) provides to the FMI layer: the three hooks of
 * slave.TableSlave, and those of Model Exchange. Each returns false with the reason in ``why``
 * (Python's StepRefused / ValueError message). */
#ifndef AUV_MODEL_H
#define AUV_MODEL_H

#include "fmi_common.h"

/* Called when initialization ends, with every parameter and input valid. */
bool model_initialize(ModelInstance *instance, char *why, size_t why_size);
/* Set the outputs (and calculated parameters) from the inputs and the internal state. */
bool model_compute_outputs(ModelInstance *instance, char *why, size_t why_size);
/* Advance the internal state from ``time`` by ``step``. */
bool model_advance(ModelInstance *instance, double time, double step, char *why, size_t why_size);

/* Model Exchange. The continuous states, MODEL_STATE_COUNT of them in the order of the
 * modelDescription's Derivatives (model_variables.h): their values (before initialization has
 * ended, the values initialization will start them from), set by the solver, and their
 * derivatives at the current time, states and inputs (the FMI layer has refreshed the outputs
 * first, model_compute_outputs). */
void model_get_states(const ModelInstance *instance, double states[]);
bool model_set_states(ModelInstance *instance, const double states[], char *why, size_t why_size);
bool model_derivatives(ModelInstance *instance, double derivatives[], char *why, size_t why_size);
/* The event indicators, MODEL_EVENT_INDICATOR_COUNT of them (outputs refreshed first). */
void model_event_indicators(ModelInstance *instance, double indicators[]);
/* Event mode: take the discrete states the current time and inputs give, and the next time
 * event if there is one. */
bool model_update_discrete_states(ModelInstance *instance, EventInfo *info, char *why, size_t why_size);
/* The solver accepted a step (states and inputs are the step's end's): what a model follows
 * from step to step without an event (outputs refreshed first). */
bool model_completed_integrator_step(ModelInstance *instance, char *why, size_t why_size);

#endif
