/* The FMI side shared by the FMI 2.0 and 3.0 wrappers: see fmi_common.h. The messages are
 * slave.py's, character for character (Python's ``{value!r}`` is format_repr, ``{t:g}`` is
 * format_g), so logs and tests read the same for both implementations. */
#include <ctype.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "model.h"

const char *const MODE_NAMES[] = {"instantiated", "initialization", "stepping", "terminated", "eventMode",
                                  "continuousTimeMode"};
const char *const CAUSALITY_NAMES[] = {"parameter", "calculatedParameter", "input", "output", "local"};
static const char *const VARIABILITY_NAMES[] = {"fixed", "tunable", "discrete", "continuous"};
static const char *const TYPE_NAMES[] = {"Real", "Integer", "Boolean"};
/* pythonfmu's log categories: logStatus<Status>, logAll for plain messages. */
static const char *const CATEGORIES[] = {"logAll", "logStatusWarning", "logStatusDiscard",
                                         "logStatusError", "logStatusFatal"};

/* ------------------------------------------------------------------ number formatting */

/* Python's repr(float): the shortest digits that read back to ``value``, in fixed notation
 * for decimal exponents -4 < decpt <= 16, else as 1.5e-05; "nan", "inf", "-inf". */
void format_repr(double value, char *text, size_t size)
{
    char scientific[40], digits[24], body[64];
    const char *cursor;
    int precision, count = 0, exponent, point;
    bool negative;
    if (isnan(value)) {
        snprintf(text, size, "nan");
        return;
    }
    if (isinf(value)) {
        snprintf(text, size, value > 0 ? "inf" : "-inf");
        return;
    }
    for (precision = 1; precision <= 17; precision++) {
        snprintf(scientific, sizeof scientific, "%.*e", precision - 1, value);
        if (strtod(scientific, NULL) == value) break;
    }
    cursor = scientific;
    negative = *cursor == '-';
    if (negative) cursor++;
    for (; *cursor != '\0' && *cursor != 'e'; cursor++) {
        if (isdigit((unsigned char)*cursor) && count < (int)sizeof digits - 1) digits[count++] = *cursor;
    }
    exponent = *cursor == 'e' ? atoi(cursor + 1) : 0;
    while (count > 1 && digits[count - 1] == '0') count--;
    digits[count] = '\0';
    point = exponent + 1; /* digits d1 d2 ... with the decimal point after ``point`` of them */
    if (point <= -4 || point > 16) {
        snprintf(body, sizeof body, "%c%s%se%+03d", digits[0], count > 1 ? "." : "", digits + 1, exponent);
    } else if (point <= 0) {
        snprintf(body, sizeof body, "0.%.*s%s", -point, "0000", digits);
    } else if (point >= count) {
        snprintf(body, sizeof body, "%s%.*s.0", digits, point - count, "0000000000000000");
    } else {
        snprintf(body, sizeof body, "%.*s.%s", point, digits, digits + point);
    }
    snprintf(text, size, "%s%s", negative ? "-" : "", body);
}

/* Python's ``{value:g}`` / ``{value:.3g}``: C's %g, but NaN of either sign is "nan". */
void format_g(double value, const char *format, char *text, size_t size)
{
    if (isnan(value)) {
        snprintf(text, size, "nan");
    } else {
        snprintf(text, size, format, value);
    }
}

void format_value(VariableType type, const void *value, char *text, size_t size)
{
    switch (type) {
    case TYPE_REAL: format_repr(*(const double *)value, text, size); break;
    case TYPE_INTEGER: snprintf(text, size, "%ld", (long)*(const int32_t *)value); break;
    case TYPE_BOOLEAN: snprintf(text, size, "%s", *(const bool *)value ? "True" : "False"); break;
    }
}

/* ------------------------------------------------------------------ instance and logging */

static void start_over(ModelInstance *instance)
{
    memset(&instance->s, 0, sizeof instance->s);
    instance->s.values = MODEL_START_VALUES;
    instance->s.mode = MODE_INSTANTIATED;
    instance->s.outputs_stale = true;
}

ModelInstance *instance_new(const char *instance_name, const char *fmi_prefix, LogFunction log, void *wrapper)
{
    ModelInstance *instance = calloc(1, sizeof *instance);
    const char *name = instance_name != NULL ? instance_name : "";
    if (instance == NULL) return NULL;
    instance->instance_name = malloc(strlen(name) + 1);
    if (instance->instance_name == NULL) {
        free(instance);
        return NULL;
    }
    strcpy(instance->instance_name, name);
    instance->fmi_prefix = fmi_prefix;
    instance->log = log;
    instance->wrapper = wrapper;
    start_over(instance);
    return instance;
}

void instance_free(ModelInstance *instance)
{
    if (instance == NULL) return;
    free(instance->instance_name);
    free(instance);
}

void instance_reset(ModelInstance *instance)
{
    start_over(instance);
}

/* Log "<instance name>: <message>" with ``status``, as TableSlave._refuse / self.log do. */
void log_status(ModelInstance *instance, Status status, const char *format, ...)
{
    char message[MESSAGE_SIZE], line[MESSAGE_SIZE + 256];
    va_list arguments;
    va_start(arguments, format);
    vsnprintf(message, sizeof message, format, arguments);
    va_end(arguments);
    snprintf(line, sizeof line, "%s: %s", instance->instance_name, message);
    if (instance->log != NULL) instance->log(instance, status, CATEGORIES[status], line);
}

/* Log an error now and keep the first refusal: the next doStep returns Discard with it. */
void refuse(ModelInstance *instance, const char *format, ...)
{
    char message[MESSAGE_SIZE];
    va_list arguments;
    va_start(arguments, format);
    vsnprintf(message, sizeof message, format, arguments);
    va_end(arguments);
    log_status(instance, STATUS_ERROR, "%s", message);
    if (!instance->s.refused) {
        instance->s.refused = true;
        snprintf(instance->s.refusal, sizeof instance->s.refusal, "%s", message);
    }
}

/* True if the instance is in one of ``states``; else logs which call came in which state. */
bool call_allowed(ModelInstance *instance, const char *function, unsigned states)
{
    char allowed[128] = "";
    int mode;
    if (states & (1u << instance->s.mode)) return true;
    /* the message names the states of the instance's own interface */
    states &= instance->model_exchange ? ~IN_STEPPING : ~(IN_EVENT | IN_CONTINUOUS_TIME);
    for (mode = MODE_INSTANTIATED; mode < MODE_COUNT; mode++) {
        if (states & (1u << mode)) {
            size_t used = strlen(allowed);
            snprintf(allowed + used, sizeof allowed - used, "%s'%s'", used ? ", " : "", MODE_NAMES[mode]);
        }
    }
    refuse(instance, "%s called in state '%s'; it is allowed in state %s only", function,
           MODE_NAMES[instance->s.mode], allowed);
    return false;
}

bool interface_allows(ModelInstance *instance, const char *function, bool model_exchange_call)
{
    static const char *const INTERFACES[] = {"co-simulation", "Model Exchange"};
    if (model_exchange_call == instance->model_exchange) return true;
    refuse(instance, "%s is a %s call, and the instance was instantiated for %s", function,
           INTERFACES[model_exchange_call], INTERFACES[instance->model_exchange]);
    return false;
}

bool is_running(const ModelInstance *instance)
{
    return ((1u << instance->s.mode) & IN_RUNNING) != 0;
}

/* ------------------------------------------------------------------ variables */

static const size_t VALUE_SIZES[] = {sizeof(double), sizeof(int32_t), sizeof(bool)};

static void *value_address(ModelInstance *instance, const VariableInfo *variable)
{
    return (char *)&instance->s.values + variable->offset;
}

#ifdef MODEL_TIME_REFERENCE
/* FMI 3.0 declares the independent variable ``time`` (value reference MODEL_TIME_REFERENCE,
 * after the table's rows; FMI 2.0 has none). A host may read it with fmi3GetFloat64: its
 * value is the current communication point. Only fmi3EnterInitializationMode and fmi3DoStep
 * set it. */
static bool is_time(ModelInstance *instance, const char *function, unsigned reference, VariableType type)
{
    if (reference != MODEL_TIME_REFERENCE) return false;
    if (type != TYPE_REAL) {
        refuse(instance, "%s: value reference %u is 'time' of type Real, not %s", function, reference,
               TYPE_NAMES[type]);
    }
    return true;
}
#endif

static const VariableInfo *variable_for(ModelInstance *instance, const char *function, unsigned reference,
                                        VariableType type)
{
    const VariableInfo *variable;
    if (reference >= MODEL_VARIABLE_COUNT) {
        refuse(instance, "%s: value reference %u is not a variable of %s", function, reference,
               MODEL_IDENTIFIER);
        return NULL;
    }
    variable = &MODEL_VARIABLES[reference];
    if (variable->type != type) {
        refuse(instance, "%s: value reference %u is '%s' of type %s, not %s", function, reference,
               variable->name, TYPE_NAMES[variable->type], TYPE_NAMES[type]);
        return NULL;
    }
    return variable;
}

/* Why ``value`` is not acceptable for ``variable`` (slave.Variable.problem), or false. */
bool problem_with(const VariableInfo *variable, double value, char *problem, size_t size)
{
    if (variable->type == TYPE_REAL && !isfinite(value)) {
        snprintf(problem, size, "is not finite");
        return true;
    }
    if (variable->has_min) {
        if (variable->exclusive_min && !(value > variable->min)) {
            snprintf(problem, size, "must be > %g", variable->min);
            return true;
        }
        if (!variable->exclusive_min && value < variable->min) {
            snprintf(problem, size, "must be >= %g", variable->min);
            return true;
        }
    }
    if (variable->has_max && value > variable->max) {
        snprintf(problem, size, "must be <= %g", variable->max);
        return true;
    }
    return false;
}

static double as_number(VariableType type, const void *value)
{
    switch (type) {
    case TYPE_INTEGER: return (double)*(const int32_t *)value;
    case TYPE_BOOLEAN: return *(const bool *)value ? 1.0 : 0.0;
    default: return *(const double *)value;
    }
}

/* TableSlave._checked_setter. */
Status set_value(ModelInstance *instance, const char *function, unsigned reference, VariableType type,
                 const void *value)
{
    char problem[128], value_text[48], previous_text[48], time_text[48];
    const VariableInfo *variable;
#ifdef MODEL_TIME_REFERENCE
    if (is_time(instance, function, reference, type)) {
        if (type == TYPE_REAL) {
            refuse(instance, "%s: value reference %u is 'time', the independent variable: only "
                   "%sEnterInitializationMode and %sDoStep set it", function, reference, instance->fmi_prefix,
                   instance->fmi_prefix);
        }
        return STATUS_ERROR;
    }
#endif
    variable = variable_for(instance, function, reference, type);
    if (variable == NULL) return STATUS_ERROR;
    if (variable->causality == CAUSALITY_OUTPUT || variable->causality == CAUSALITY_CALCULATED_PARAMETER
        || variable->causality == CAUSALITY_LOCAL) {
        refuse(instance, "%s: %s '%s' cannot be set", function, CAUSALITY_NAMES[variable->causality],
               variable->name);
        return STATUS_ERROR;
    }
    /* the time is formatted only for a refusal: this runs for every value a master sets */
    if (variable->causality != CAUSALITY_INPUT && is_running(instance)
        && variable->variability != VARIABILITY_TUNABLE) {
        format_g(instance->s.time, "%g", time_text, sizeof time_text);
        refuse(instance, "%s '%s' is %s and cannot be set after initialization (t = %s s)",
               CAUSALITY_NAMES[variable->causality], variable->name,
               VARIABILITY_NAMES[variable->variability], time_text);
        return STATUS_ERROR;
    }
    if (!problem_with(variable, as_number(type, value), problem, sizeof problem)) {
        memcpy(value_address(instance, variable), value, VALUE_SIZES[type]);
        instance->s.outputs_stale = true;
        return STATUS_OK;
    }
    format_g(instance->s.time, "%g", time_text, sizeof time_text);
    format_value(type, value, value_text, sizeof value_text);
    format_value(type, value_address(instance, variable), previous_text, sizeof previous_text);
    refuse(instance, "%s '%s' = %s refused at t = %s s: it %s; the previous value %s is kept",
           CAUSALITY_NAMES[variable->causality], variable->name, value_text, time_text, problem,
           previous_text);
    return STATUS_ERROR;
}

/* What the outputs are computed with: outputs, calculated parameters and the locals (the ME
 * states that are not outputs and the derivatives). */
static bool is_computed(const VariableInfo *variable)
{
    return variable->causality == CAUSALITY_OUTPUT || variable->causality == CAUSALITY_CALCULATED_PARAMETER
           || variable->causality == CAUSALITY_LOCAL;
}

/* TableSlave.zero_outputs: every output 0, a defined value where the model has none yet. */
void zero_outputs(ModelInstance *instance)
{
    size_t i;
    for (i = 0; i < MODEL_VARIABLE_COUNT; i++) {
        if (MODEL_VARIABLES[i].causality == CAUSALITY_OUTPUT && MODEL_VARIABLES[i].type == TYPE_REAL) {
            *(double *)value_address(instance, &MODEL_VARIABLES[i]) = 0.0;
        }
    }
}

/* TableSlave._refresh_outputs: Error if the outputs could not be computed now. */
static Status refresh_outputs(ModelInstance *instance)
{
    char why[MESSAGE_SIZE], time_text[48];
    bool failed = false;
    size_t i;
    instance->s.outputs_stale = false;
    if (instance->s.refused) return STATUS_OK;
    if (!model_compute_outputs(instance, why, sizeof why)) {
        format_g(instance->s.time, "%g", time_text, sizeof time_text);
        refuse(instance, "outputs at t = %s s: %s", time_text, why);
        failed = true;
    }
    if (instance->s.refused) {
        for (i = 0; i < MODEL_VARIABLE_COUNT; i++) {
            if ((MODEL_VARIABLES[i].causality == CAUSALITY_OUTPUT || MODEL_VARIABLES[i].causality == CAUSALITY_LOCAL)
                && MODEL_VARIABLES[i].type == TYPE_REAL) {
                *(double *)value_address(instance, &MODEL_VARIABLES[i]) = NAN;
            }
        }
    }
    return failed ? STATUS_ERROR : STATUS_OK;
}

static bool is_derivative(unsigned reference)
{
    size_t i;
    for (i = 0; i < MODEL_STATE_COUNT; i++) {
        if (MODEL_DERIVATIVE_REFERENCES[i] == reference) return true;
    }
    return false;
}

/* The derivative variables der(...) from model_derivatives, outputs fresh (NaN if refused). */
static Status refresh_derivatives(ModelInstance *instance)
{
    char why[MESSAGE_SIZE], time_text[48];
    double derivatives[MODEL_STATE_COUNT];
    Status status = instance->s.outputs_stale ? refresh_outputs(instance) : STATUS_OK;
    size_t i;
    if (!instance->s.refused && !model_derivatives(instance, derivatives, why, sizeof why)) {
        format_g(instance->s.time, "%g", time_text, sizeof time_text);
        refuse(instance, "derivatives at t = %s s: %s", time_text, why);
        status = STATUS_ERROR;
    }
    for (i = 0; i < MODEL_STATE_COUNT; i++) {
        *(double *)value_address(instance, &MODEL_VARIABLES[MODEL_DERIVATIVE_REFERENCES[i]]) =
            instance->s.refused ? NAN : derivatives[i];
    }
    return status;
}

Status get_value(ModelInstance *instance, const char *function, unsigned reference, VariableType type,
                 void *value)
{
    Status status = STATUS_OK;
    const VariableInfo *variable;
#ifdef MODEL_TIME_REFERENCE
    const bool time = is_time(instance, function, reference, type);
    if (time && type == TYPE_REAL) {
        *(double *)value = instance->s.time;
        return STATUS_OK;
    }
    variable = time ? NULL : variable_for(instance, function, reference, type);
#else
    variable = variable_for(instance, function, reference, type);
#endif
    if (variable == NULL) { /* a defined value all the same, as the Python FMU gives */
        switch (type) {
        case TYPE_REAL: *(double *)value = NAN; break;
        case TYPE_INTEGER: *(int32_t *)value = 0; break;
        case TYPE_BOOLEAN: *(bool *)value = false; break;
        }
        return STATUS_ERROR;
    }
    if (is_computed(variable) && instance->s.outputs_stale) status = refresh_outputs(instance);
    if (variable->causality == CAUSALITY_LOCAL && is_derivative(reference)) {
        const Status derivatives = refresh_derivatives(instance);
        if (derivatives > status) status = derivatives;
    }
    switch (type) {
    case TYPE_REAL: *(double *)value = *(const double *)value_address(instance, variable); break;
    case TYPE_INTEGER: *(int32_t *)value = *(const int32_t *)value_address(instance, variable); break;
    case TYPE_BOOLEAN: *(bool *)value = *(const bool *)value_address(instance, variable); break;
    }
    return status;
}

/* ------------------------------------------------------------------ life cycle */

/* TableSlave.setup_experiment (FMI 3.0: the start time of fmi3EnterInitializationMode). */
Status setup_experiment(ModelInstance *instance, double start_time)
{
    char start_text[48];
    if (!isfinite(start_time)) {
        format_repr(start_time, start_text, sizeof start_text);
        refuse(instance, "setupExperiment: start time %s is not finite", start_text);
        return STATUS_ERROR;
    }
    instance->s.time = start_time;
    return STATUS_OK;
}

Status enter_initialization_mode(ModelInstance *instance)
{
    instance->s.mode = MODE_INITIALIZATION;
    return STATUS_OK;
}

Status exit_initialization_mode(ModelInstance *instance)
{
    char why[MESSAGE_SIZE];
    Status status = STATUS_OK;
    /* FMI 2.0 and 3.0 alike: a Model Exchange instance leaves initialization in event mode */
    instance->s.mode = instance->model_exchange ? MODE_EVENT : MODE_STEPPING;
    if (!instance->s.refused && !model_initialize(instance, why, sizeof why)) {
        refuse(instance, "initialization: %s", why);
        status = STATUS_ERROR;
    }
    instance->s.outputs_stale = true;
    return status;
}

/* math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-12) */
static bool is_close(double a, double b)
{
    const double larger = fabs(a) > fabs(b) ? fabs(a) : fabs(b);
    const double tolerance = 1e-12 * larger > 1e-12 ? 1e-12 * larger : 1e-12;
    return a == b || fabs(a - b) <= tolerance;
}

/* TableSlave.do_step. */
Status do_step(ModelInstance *instance, double current_time, double step_size)
{
    char function[32], why[MESSAGE_SIZE], current_text[48], other_text[48];
    snprintf(function, sizeof function, "%sDoStep", instance->fmi_prefix);
    if (!interface_allows(instance, function, false)) return STATUS_ERROR;
    if (instance->s.mode == MODE_INSTANTIATED || instance->s.mode == MODE_INITIALIZATION) {
        refuse(instance, "%s called in state '%s'; initialization must be exited first", function,
               MODE_NAMES[instance->s.mode]);
        return STATUS_ERROR;
    }
    if (!call_allowed(instance, function, IN_STEPPING)) return STATUS_ERROR;
    if (!(isfinite(step_size) && step_size > 0.0)) {
        format_repr(current_time, current_text, sizeof current_text);
        format_repr(step_size, other_text, sizeof other_text);
        log_status(instance, STATUS_DISCARD, "%s at t = %s s: step size %s refused, it must be finite and > 0",
                   function, current_text, other_text);
        return STATUS_DISCARD;
    }
    if (!is_close(current_time, instance->s.time)) {
        format_repr(current_time, current_text, sizeof current_text);
        format_repr(instance->s.time, other_text, sizeof other_text);
        log_status(instance, STATUS_DISCARD, "%s from t = %s s, but the FMU is at t = %s s", function,
                   current_text, other_text);
        return STATUS_DISCARD;
    }
    if (instance->s.outputs_stale) refresh_outputs(instance);
    /* the time is formatted only for a message: this runs at every step */
    if (instance->s.refused) {
        format_g(current_time, "%g", current_text, sizeof current_text);
        log_status(instance, STATUS_DISCARD, "%s at t = %s s discarded: %s", function, current_text,
                   instance->s.refusal);
        return STATUS_DISCARD;
    }
    if (!model_advance(instance, current_time, step_size, why, sizeof why)) {
        format_g(current_time, "%g", current_text, sizeof current_text);
        log_status(instance, STATUS_DISCARD, "%s at t = %s s discarded: %s", function, current_text, why);
        return STATUS_DISCARD;
    }
    instance->s.time = current_time + step_size;
    instance->s.outputs_stale = true;
    return STATUS_OK;
}

/* ------------------------------------------------------------------ vectors */

Status get_values(ModelInstance *instance, const char *function, const unsigned *references, size_t count,
                  VariableType type, void *values)
{
    Status status = STATUS_OK;
    size_t i;
    for (i = 0; i < count; i++) {
        const Status element = get_value(instance, function, references[i], type,
                                         (char *)values + i * VALUE_SIZES[type]);
        if (element > status) status = element;
    }
    return status;
}

Status set_values(ModelInstance *instance, const char *function, const unsigned *references, size_t count,
                  VariableType type, const void *values)
{
    Status status = STATUS_OK;
    size_t i;
    for (i = 0; i < count; i++) {
        const Status element = set_value(instance, function, references[i], type,
                                         (const char *)values + i * VALUE_SIZES[type]);
        if (element > status) status = element;
    }
    return status;
}

/* A function the FMU does not provide (its capability flag says so): Error, and why. */
Status not_provided(ModelInstance *instance, const char *function, const char *reason)
{
    log_status(instance, STATUS_ERROR, "%s is not provided by %s: %s", function, MODEL_IDENTIFIER, reason);
    return STATUS_ERROR;
}

/* ------------------------------------------------------------------ Model Exchange */

/* The ME calls after a refusal return Error (a solver cannot go on from a refused state, nor
 * discard as a co-simulation step can): the refusal is logged again with the call. */
static bool refused_before(ModelInstance *instance, const char *function)
{
    if (!instance->s.refused) return false;
    log_status(instance, STATUS_ERROR, "%s: %s refused an earlier value or state: %s", function, MODEL_IDENTIFIER,
               instance->s.refusal);
    return true;
}

/* ``count`` is the modelDescription's count of ``what``: a master that gives another one has
 * read another FMU's description. */
static bool count_matches(ModelInstance *instance, const char *function, const char *what, const void *array,
                          size_t count, size_t expected)
{
    if (count == expected && (array != NULL || count == 0)) return true;
    if (count == expected) {
        log_status(instance, STATUS_ERROR, "%s: the array of %lu %s is NULL", function, (unsigned long)count, what);
    } else {
        log_status(instance, STATUS_ERROR, "%s: %lu %s given, %s has %lu", function, (unsigned long)count, what,
                   MODEL_IDENTIFIER, (unsigned long)expected);
    }
    return false;
}

/* The outputs are fresh and nothing was refused; else Error. */
static bool fresh(ModelInstance *instance, const char *function)
{
    if (instance->s.outputs_stale) refresh_outputs(instance);
    return !refused_before(instance, function);
}

/* A model hook's refusal, with the call and the time. */
static Status refused_by_model(ModelInstance *instance, const char *function, const char *why)
{
    char time_text[48];
    format_g(instance->s.time, "%g", time_text, sizeof time_text);
    refuse(instance, "%s at t = %s s: %s", function, time_text, why);
    return STATUS_ERROR;
}

Status enter_event_mode(ModelInstance *instance, const char *function)
{
    (void)function;
    instance->s.mode = MODE_EVENT;
    return STATUS_OK;
}

Status update_discrete_states(ModelInstance *instance, const char *function, EventInfo *info)
{
    char why[MESSAGE_SIZE];
    info->next_event_time_defined = false;
    info->next_event_time = 0.0;
    if (!fresh(instance, function)) return STATUS_ERROR;
    if (!model_update_discrete_states(instance, info, why, sizeof why)) return refused_by_model(instance, function, why);
    instance->s.outputs_stale = true;
    return STATUS_OK;
}

Status enter_continuous_time_mode(ModelInstance *instance, const char *function)
{
    (void)function;
    instance->s.mode = MODE_CONTINUOUS_TIME;
    return STATUS_OK;
}

Status completed_integrator_step(ModelInstance *instance, const char *function)
{
    char why[MESSAGE_SIZE];
    if (!fresh(instance, function)) return STATUS_ERROR;
    if (!model_completed_integrator_step(instance, why, sizeof why)) return refused_by_model(instance, function, why);
    instance->s.outputs_stale = true;
    return STATUS_OK;
}

Status set_time(ModelInstance *instance, const char *function, double time)
{
    char time_text[48];
    if (!isfinite(time)) {
        format_repr(time, time_text, sizeof time_text);
        refuse(instance, "%s: time %s is not finite", function, time_text);
        return STATUS_ERROR;
    }
    instance->s.time = time;
    instance->s.outputs_stale = true;
    return STATUS_OK;
}

Status set_continuous_states(ModelInstance *instance, const char *function, const double states[], size_t count)
{
    char why[MESSAGE_SIZE], value_text[48], time_text[48];
    size_t i;
    if (!count_matches(instance, function, "continuous states", states, count, MODEL_STATE_COUNT)) return STATUS_ERROR;
    for (i = 0; i < count; i++) {
        if (!isfinite(states[i])) {
            format_repr(states[i], value_text, sizeof value_text);
            format_g(instance->s.time, "%g", time_text, sizeof time_text);
            refuse(instance, "%s: state '%s' = %s refused at t = %s s: it is not finite", function,
                   MODEL_STATE_NAMES[i], value_text, time_text);
            return STATUS_ERROR;
        }
    }
    if (!model_set_states(instance, states, why, sizeof why)) return refused_by_model(instance, function, why);
    instance->s.outputs_stale = true;
    return STATUS_OK;
}

Status get_continuous_states(ModelInstance *instance, const char *function, double states[], size_t count)
{
    if (!count_matches(instance, function, "continuous states", states, count, MODEL_STATE_COUNT)) return STATUS_ERROR;
    model_get_states(instance, states);
    return STATUS_OK;
}

Status get_derivatives(ModelInstance *instance, const char *function, double derivatives[], size_t count)
{
    char why[MESSAGE_SIZE];
    if (!count_matches(instance, function, "derivatives", derivatives, count, MODEL_STATE_COUNT)) return STATUS_ERROR;
    if (!fresh(instance, function)) return STATUS_ERROR;
    if (!model_derivatives(instance, derivatives, why, sizeof why)) return refused_by_model(instance, function, why);
    return STATUS_OK;
}

Status get_nominals(ModelInstance *instance, const char *function, double nominals[], size_t count)
{
    size_t i;
    if (!count_matches(instance, function, "nominals", nominals, count, MODEL_STATE_COUNT)) return STATUS_ERROR;
    for (i = 0; i < count; i++) nominals[i] = MODEL_STATE_NOMINALS[i];
    return STATUS_OK;
}

Status get_event_indicators(ModelInstance *instance, const char *function, double indicators[], size_t count)
{
    if (!count_matches(instance, function, "event indicators", indicators, count, MODEL_EVENT_INDICATOR_COUNT)) {
        return STATUS_ERROR;
    }
    if (count == 0) return STATUS_OK;
    if (!fresh(instance, function)) return STATUS_ERROR;
    model_event_indicators(instance, indicators);
    return STATUS_OK;
}

Status terminate(ModelInstance *instance, const char *function)
{
    (void)function;
    instance->s.mode = MODE_TERMINATED;
    return STATUS_OK;
}
