/* An FMI 2.0 co-simulation FMU of String variables, for the master's String connections and
 * terminate requests.
 *
 * text = prefix followed by n, the FMU's time in periods (n = floor(t / period + 0.5)), as a
 * decimal number; echo = text_in and length = its length in bytes (direct feedthrough).
 * From t = bad_from on, text is refused: bytes that are not UTF-8 (bad_kind 1) or a null
 * pointer (bad_kind 2). A step that would reach t = terminate_at returns fmi2Discard, and
 * fmi2GetBooleanStatus(fmi2Terminated) answers true after it: a terminate request, or with explain a
 * refusal it explains in the log (as a pythonfmu 0.7 FMU does). log_terminate: fmi2Terminate
 * logs a warning with the time, so a test sees that it was called.
 *
 * fmi2GetString hands out fresh copies, which the FMU overwrites and frees at its next call
 * (FMI 2.0.3 §2.1.7: the strings are valid until then): a master that keeps a pointer past
 * that reads garbage. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

enum { PREFIX, TEXT, PERIOD, TEXT_IN, ECHO, LENGTH, BAD_FROM, BAD_KIND, LOG_TERMINATE, TERMINATE_AT, EXPLAIN };
#define HANDED_OUT_MAX 64

typedef struct {
    fmi2CallbackFunctions callbacks;
    char *name, *prefix, *text_in;
    double time, period, bad_from, terminate_at;
    int bad_kind, log_terminate, explain, asked_to_terminate;
    char *handed_out[HANDED_OUT_MAX];
    int handed_out_count;
} Instance;

typedef struct { double time; char *text_in; int asked_to_terminate; } State;

static void log_status(Instance *self, fmi2Status status, const char *message) {
    if (self->callbacks.logger)
        self->callbacks.logger(self->callbacks.componentEnvironment, self->name, status,
                               status == fmi2Warning ? "logStatusWarning" : "logStatusError", "%s", message);
}

/* The texts handed out by the last fmi2GetString die now: overwritten, then freed. */
static void retire(Instance *self) {
    for (int i = 0; i < self->handed_out_count; i++) {
        memset(self->handed_out[i], '#', strlen(self->handed_out[i]));
        free(self->handed_out[i]);
    }
    self->handed_out_count = 0;
}

static const char *hand_out(Instance *self, const char *text) {
    if (!text || self->handed_out_count == HANDED_OUT_MAX) return text;
    char *copy = strdup(text);
    self->handed_out[self->handed_out_count++] = copy;
    return copy;
}

static void replace(char **slot, const char *text) {
    char *copy = strdup(text);
    free(*slot);
    *slot = copy;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) { return fmi2OK; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *callbacks, fmi2Boolean visible, fmi2Boolean logging) {
    Instance *self = calloc(1, sizeof(Instance));
    self->callbacks = *callbacks;
    self->name = strdup(name);
    self->prefix = strdup("tick ");
    self->text_in = strdup("");
    self->period = 0.1;
    self->bad_from = self->terminate_at = 1e300;
    self->bad_kind = 1;
    return self;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *self = c;
    retire(self);
    free(self->name);
    free(self->prefix);
    free(self->text_in);
    free(self);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol, fmi2Real start,
                               fmi2Boolean stopDefined, fmi2Real stop) {
    retire(c);
    ((Instance *)c)->time = start;
    return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { retire(c); return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { retire(c); return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) {
    Instance *self = c;
    retire(self);
    if (self->log_terminate) {
        char message[80];
        snprintf(message, sizeof message, "fmi2Terminate at t = %.17g", self->time);
        log_status(self, fmi2Warning, message);
    }
    return fmi2OK;
}
fmi2Status fmi2Reset(fmi2Component c) { retire(c); return fmi2Error; }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    Instance *self = c;
    retire(self);
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] == PERIOD) value[i] = self->period;
        else if (vr[i] == BAD_FROM) value[i] = self->bad_from;
        else if (vr[i] == TERMINATE_AT) value[i] = self->terminate_at;
        else { log_status(self, fmi2Error, "fmi2GetReal: not a Real"); return fmi2Error; }
    }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    Instance *self = c;
    retire(self);
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] == PERIOD) self->period = value[i];
        else if (vr[i] == BAD_FROM) self->bad_from = value[i];
        else if (vr[i] == TERMINATE_AT) self->terminate_at = value[i];
        else { log_status(self, fmi2Error, "fmi2SetReal: not a Real parameter"); return fmi2Error; }
    }
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    Instance *self = c;
    retire(self);
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] == LENGTH) value[i] = (fmi2Integer)strlen(self->text_in);
        else if (vr[i] == BAD_KIND) value[i] = self->bad_kind;
        else { log_status(self, fmi2Error, "fmi2GetInteger: not an Integer"); return fmi2Error; }
    }
    return fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    Instance *self = c;
    retire(self);
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] == BAD_KIND) self->bad_kind = value[i];
        else { log_status(self, fmi2Error, "fmi2SetInteger: not an Integer parameter"); return fmi2Error; }
    }
    return fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    Instance *self = c;
    retire(self);
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] == LOG_TERMINATE) value[i] = self->log_terminate;
        else if (vr[i] == EXPLAIN) value[i] = self->explain;
        else { log_status(self, fmi2Error, "fmi2GetBoolean: not a Boolean"); return fmi2Error; }
    }
    return fmi2OK;
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    Instance *self = c;
    retire(self);
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] == LOG_TERMINATE) self->log_terminate = value[i] != 0;
        else if (vr[i] == EXPLAIN) self->explain = value[i] != 0;
        else { log_status(self, fmi2Error, "fmi2SetBoolean: not a Boolean parameter"); return fmi2Error; }
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    Instance *self = c;
    retire(self);
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] == PREFIX) value[i] = hand_out(self, self->prefix);
        else if (vr[i] == TEXT_IN || vr[i] == ECHO) value[i] = hand_out(self, self->text_in);
        else if (vr[i] == TEXT) {
            if (self->time >= self->bad_from) {
                value[i] = self->bad_kind == 2 ? NULL : hand_out(self, "\xff tick");
                continue;
            }
            size_t size = strlen(self->prefix) + 32;
            char *text = malloc(size);
            snprintf(text, size, "%s%.0f", self->prefix, floor(self->time / self->period + 0.5));
            value[i] = hand_out(self, text);
            free(text);
        } else { log_status(self, fmi2Error, "fmi2GetString: not a String"); return fmi2Error; }
    }
    return fmi2OK;
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    Instance *self = c;
    retire(self);
    for (size_t i = 0; i < nvr; i++) {
        if (!value[i]) { log_status(self, fmi2Error, "fmi2SetString: a null pointer"); return fmi2Error; }
        if (vr[i] == PREFIX) replace(&self->prefix, value[i]);
        else if (vr[i] == TEXT_IN) replace(&self->text_in, value[i]);
        else { log_status(self, fmi2Error, "fmi2SetString: not a String parameter or input"); return fmi2Error; }
    }
    return fmi2OK;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) {
    Instance *self = c;
    retire(self);
    State *state = *s ? *s : calloc(1, sizeof(State));
    state->time = self->time;
    state->asked_to_terminate = self->asked_to_terminate;
    replace(&state->text_in, self->text_in);
    *s = state;
    return fmi2OK;
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) {
    Instance *self = c;
    State *state = s;
    retire(self);
    self->time = state->time;
    self->asked_to_terminate = state->asked_to_terminate;
    replace(&self->text_in, state->text_in);
    return fmi2OK;
}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) {
    State *state = *s;
    retire(c);
    if (state) { free(state->text_in); free(state); }
    *s = NULL;
    return fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    Instance *self = c;
    retire(self);
    if (t + h > self->terminate_at - 1e-9 * h) {
        self->asked_to_terminate = 1;
        if (self->explain)
            log_status(self, fmi2Discard, "fmi2DoStep: refused on purpose at terminate_at");
        return fmi2Discard;
    }
    self->time = t + h;
    return fmi2OK;
}
fmi2Status fmi2CancelStep(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) { return fmi2Discard; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    retire(c);
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    *value = ((Instance *)c)->time;
    return fmi2OK;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) { return fmi2Discard; }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    retire(c);
    if (s != fmi2Terminated) return fmi2Discard;
    *value = ((Instance *)c)->asked_to_terminate;
    return fmi2OK;
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) { return fmi2Discard; }
