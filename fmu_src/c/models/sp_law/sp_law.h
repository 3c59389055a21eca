/* The SP law's FMU glue, shared by the controllers built on it (sp_controller_model.c,
 * sp_anti_windup_model.c; the twin of SpController's methods, which SpAntiWindupController
 * inherits): the ESO's state, declared as internal_state.h describes, and the law on it. Each
 * model's ModelInternal holds it as ``law``. */
#ifndef AUV_SP_LAW_H
#define AUV_SP_LAW_H

#include "guidance.h"
#include "internal_state.h"

/* Integrator states of the law and their rates: extreme (finite) inputs can overflow them. */
#define SP_LAW_STATE(FIELD)                                                                        \
    FIELD(REAL, xi_q, )     /* ESO states (rad/s) */                                               \
    FIELD(REAL, xi_r, )                                                                            \
    FIELD(REAL, rates, [2]) /* their rates at the last output evaluation (rad/s^2) */

typedef struct {
    SP_LAW_STATE(STATE_MEMBER)
} SpLawState;

struct ModelInstance;
void sp_law_initialize(struct ModelInstance *instance);
void sp_law_calculated_parameters(struct ModelInstance *instance);
void sp_law_apply(struct ModelInstance *instance, const PathPoint *point, const PathErrors *errors,
                  double q_initial, double r_initial);
void sp_law_advance(struct ModelInstance *instance, double step);
/* Model Exchange: xi_q, xi_r as continuous states. */
void sp_law_get_states(const struct ModelInstance *instance, double states[]);
void sp_law_set_states(struct ModelInstance *instance, const double states[]);

#endif
