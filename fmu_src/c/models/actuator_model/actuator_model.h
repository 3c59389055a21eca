/* What the saturation-aware controllers (SpAntiWindupController, BacksteppingAntiWindupController)
 * add to their law, the twin of CommandLimiting in controller_fmu/path_controller.py: the
 * state of their actuator model, declared as internal_state.h describes (each model's
 * ModelInternal holds it as ``actuators``), the command limiting and the integral's correction. */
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

/* One channel's step of anti_windup.h (limited_torque_step, limited_estimate_step): the applied
 * torque returned, the corrected rate in its last argument. */
typedef double (*LimitedStep)(double command, double start, double rate, double max_torque, double max_rate,
                              double scale, double step, double *corrected);

/* The correction of anti_windup.h (applied_torque_eso_rate, back_calculated_estimate_rate) of one
 * channel's integral rate by the applied torque. */
typedef double (*CorrectedRate)(double rate, double applied, double command, double scale);

struct ModelInstance;
void actuator_model_initialize(struct ModelInstance *instance);
/* The law's torques kept as tau_q_law, tau_r_law and saturated at the controller's limits. */
void actuator_model_limit_commands(struct ModelInstance *instance);
/* The law's integral ``rates`` corrected by ``limited_step`` with its per-channel ``scales``. */
void actuator_model_integral_rates(struct ModelInstance *instance, LimitedStep limited_step, double rates[2],
                                   const double scales[2], double step);
/* Model Exchange: the law's integral ``rates`` corrected by ``corrected_rate`` for the applied
 * torque, which in continuous time is the limited command itself (the actuator model's rate
 * limit needs a command held over a step, which Model Exchange does not have; the plant refuses
 * its rate limit there for the same reason). */
void actuator_model_continuous_rates(const struct ModelInstance *instance, CorrectedRate corrected_rate,
                                     const double rates[2], const double scales[2], double derivatives[]);

#endif
