/* The FMI side shared by the FMI 2.0 and FMI 3.0 wrappers and all three models: the C twin of
 * orchestrate/python_fmu/slave.py (variables as data, validation messages, call-order checks,
 * lazily computed direct-feedthrough outputs, FMU state).
 *
 * The one difference to the pythonfmu twins: pythonfmu cannot return fmi2Error, so a Python
 * FMU logs a refusal with status error and only discards at the next doStep. Here the call
 * that meets the refusal returns Error at once, with the same log message, and the refusal is
 * kept as in Python, so a master that goes on anyway gets the same Discard from doStep.
 * Refusals are: a NaN/Inf or out-of-range value, any value set on an output or a calculated
 * parameter, a value reference that is not a variable of the call's type, a call in a state
 * where the FMI state machine does not allow it (the message names the call and the state),
 * a non-finite start time, a failed initialization or output evaluation, a refused FMU state
 * (fmu_state.c). A function the FMU does not provide returns Error and is not kept, as
 * pythonfmu's own C side answers those. */
#ifndef AUV_FMI_COMMON_H
#define AUV_FMI_COMMON_H

#include <stdbool.h>
#include <stddef.h>

#include "model_variables.h"

/* Numbered as fmi2Status and fmi3Status. */
typedef enum { STATUS_OK, STATUS_WARNING, STATUS_DISCARD, STATUS_ERROR, STATUS_FATAL } Status;

/* The life-cycle states; the first four names are slave.py's ``_mode`` values (co-simulation),
 * the last two Model Exchange's event mode and continuous-time mode, where an ME instance is
 * after initialization (a CS instance is stepping). */
typedef enum {
    MODE_INSTANTIATED, MODE_INITIALIZATION, MODE_STEPPING, MODE_TERMINATED, MODE_EVENT, MODE_CONTINUOUS_TIME,
    MODE_COUNT
} Mode;
#define IN_INSTANTIATED (1u << MODE_INSTANTIATED)
#define IN_INITIALIZATION (1u << MODE_INITIALIZATION)
#define IN_STEPPING (1u << MODE_STEPPING)
#define IN_TERMINATED (1u << MODE_TERMINATED)
#define IN_EVENT (1u << MODE_EVENT)
#define IN_CONTINUOUS_TIME (1u << MODE_CONTINUOUS_TIME)
/* after initialization, before termination: stepping (CS), event or continuous-time mode (ME) */
#define IN_RUNNING (IN_STEPPING | IN_EVENT | IN_CONTINUOUS_TIME)
#define IN_ANY_STATE (IN_INSTANTIATED | IN_INITIALIZATION | IN_RUNNING | IN_TERMINATED)

#define MESSAGE_SIZE 2048

/* Everything that makes up the FMU's state: FMU state get/set copies it whole, serialization
 * writes its bytes. No pointers in it. */
typedef struct {
    ModelValues values;
    ModelInternal internal;
    double time;
    Mode mode;
    bool outputs_stale;
    bool refused;
    char refusal[MESSAGE_SIZE];
} ModelSnapshot;

typedef struct ModelInstance ModelInstance;
typedef void (*LogFunction)(ModelInstance *instance, Status status, const char *category, const char *message);

struct ModelInstance {
    ModelSnapshot s;
    char *instance_name;
    const char *fmi_prefix; /* "fmi2" or "fmi3": the function names in messages */
    bool model_exchange;    /* instantiated for Model Exchange, else co-simulation */
    LogFunction log;
    void *wrapper; /* the FMI version's callbacks */
};

ModelInstance *instance_new(const char *instance_name, const char *fmi_prefix, LogFunction log, void *wrapper);
void instance_free(ModelInstance *instance);
void instance_reset(ModelInstance *instance);

void log_status(ModelInstance *instance, Status status, const char *format, ...);
void refuse(ModelInstance *instance, const char *format, ...);
void zero_outputs(ModelInstance *instance);
bool call_allowed(ModelInstance *instance, const char *function, unsigned states);
/* True if ``function``, a Model Exchange call if ``model_exchange_call`` else a co-simulation
 * one, is a call of the interface the instance was instantiated for; else refused, saying so. */
bool interface_allows(ModelInstance *instance, const char *function, bool model_exchange_call);
/* After initialization and before termination (stepping, event or continuous-time mode). */
bool is_running(const ModelInstance *instance);

void format_repr(double value, char *text, size_t size);
void format_g(double value, const char *format, char *text, size_t size);
/* A value of ``type`` as Python's repr writes it (True/False for a Boolean). */
void format_value(VariableType type, const void *value, char *text, size_t size);
/* Why ``value`` is not acceptable for ``variable`` (what a set refuses), or false. */
bool problem_with(const VariableInfo *variable, double value, char *problem, size_t size);

extern const char *const MODE_NAMES[];     /* by Mode */
extern const char *const CAUSALITY_NAMES[]; /* by Causality */

Status set_value(ModelInstance *instance, const char *function, unsigned reference, VariableType type,
                 const void *value);
Status get_value(ModelInstance *instance, const char *function, unsigned reference, VariableType type,
                 void *value);

Status setup_experiment(ModelInstance *instance, double start_time);
Status enter_initialization_mode(ModelInstance *instance);
Status exit_initialization_mode(ModelInstance *instance);
Status do_step(ModelInstance *instance, double current_time, double step_size);

/* Vector get/set: ``values`` is an array of double, int32_t or bool after ``type``; the
 * status is the worst of the elements'. */
Status get_values(ModelInstance *instance, const char *function, const unsigned *references, size_t count,
                  VariableType type, void *values);
Status set_values(ModelInstance *instance, const char *function, const unsigned *references, size_t count,
                  VariableType type, const void *values);

/* FMU state (fmu_state.c): a heap copy of the ModelSnapshot, which only the FMU that made it
 * takes back; serialized, a header and one record per field, each checked on the way in. */
Status get_fmu_state(ModelInstance *instance, const char *function, void **state);
Status set_fmu_state(ModelInstance *instance, const char *function, const void *state);
void free_fmu_state(void **state);
size_t serialized_state_size(void);
Status serialize_fmu_state(ModelInstance *instance, const char *function, const void *state,
                           unsigned char *bytes, size_t size);
Status deserialize_fmu_state(ModelInstance *instance, const char *function, const unsigned char *bytes,
                             size_t size, void **state);
Status not_provided(ModelInstance *instance, const char *function, const char *reason);

/* Model Exchange (model.h's model_* hooks of the continuous states and events); ``function``
 * names the FMI call in messages. The counts are the modelDescription's, checked here. */
typedef struct {
    bool next_event_time_defined;
    double next_event_time;
} EventInfo;
Status enter_event_mode(ModelInstance *instance, const char *function);
Status update_discrete_states(ModelInstance *instance, const char *function, EventInfo *info);
Status enter_continuous_time_mode(ModelInstance *instance, const char *function);
Status completed_integrator_step(ModelInstance *instance, const char *function);
Status set_time(ModelInstance *instance, const char *function, double time);
Status set_continuous_states(ModelInstance *instance, const char *function, const double states[], size_t count);
Status get_continuous_states(ModelInstance *instance, const char *function, double states[], size_t count);
Status get_derivatives(ModelInstance *instance, const char *function, double derivatives[], size_t count);
Status get_nominals(ModelInstance *instance, const char *function, double nominals[], size_t count);
Status get_event_indicators(ModelInstance *instance, const char *function, double indicators[], size_t count);
Status terminate(ModelInstance *instance, const char *function);

#endif
