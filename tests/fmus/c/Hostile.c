/* A minimal FMI 2.0 co-simulation FMU that misbehaves in fmi2DoStep (or in fmi2GetReal or
 * fmi2SetReal) from t = misbehave_time on, as FMUs from other tools do, so the master's
 * guarantees when an FMU takes the process down can be tested: mode 0 behaves, 1 calls exit(0),
 * 2 calls abort(), 3 writes a field through a null pointer, 4 spins forever, 5 takes 0.1 s of
 * wall time, 6 refuses the call (misbehave.h).
 * Variables: 0 misbehave_time (parameter), 1 y = t (output), 2 mode (Integer parameter),
 * 3 misbehave_in (Integer parameter: 0 fmi2DoStep, 1 fmi2GetReal, 2 fmi2SetReal), 4 u (input,
 * kept: nothing depends on it), 5 warn_time (parameter: the first fmi2DoStep from then on logs
 * a warning; negative, the default: never), so that what an FMU logged before it took its
 * process down can be looked for. */
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"
#include "misbehave.h"

typedef struct {
    fmi2CallbackFunctions callbacks;
    fmi2String name;
    double time, misbehave_time, step, u, warn_time;
    int mode, misbehave_in, warned;
} Instance;

static fmi2Status log_status(Instance *self, fmi2Status status, const char *message) {
    if (self->callbacks.logger)
        self->callbacks.logger(self->callbacks.componentEnvironment, self->name, status,
                               "logStatusError", "%s", message);
    return status;
}

/* Whether the call ``in`` (IN_GET, IN_SET) refuses, after doing what the mode says. */
static int misbehaves_in(Instance *self, int in) {
    return self->misbehave_in == in && misbehaves_at(self->time, self->misbehave_time, self->step) &&
           misbehave(self->mode);
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) { return fmi2OK; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *callbacks, fmi2Boolean visible, fmi2Boolean logging) {
    Instance *self = calloc(1, sizeof(Instance));
    self->callbacks = *callbacks;
    self->name = strdup(name);
    self->misbehave_time = 0.5;
    self->warn_time = -1;
    self->mode = INITIAL_MODE;
    return self;
}

void fmi2FreeInstance(fmi2Component c) { Instance *self = c; free((void *)self->name); free(self); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol, fmi2Real start,
                               fmi2Boolean stopDefined, fmi2Real stop) {
    ((Instance *)c)->time = start;
    return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { return fmi2OK; }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    Instance *self = c;
    if (misbehaves_in(self, IN_GET)) return log_status(self, fmi2Error, "fmi2GetReal: refused from misbehave_time on");
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] == 0) value[i] = self->misbehave_time;
        else if (vr[i] == 1) value[i] = self->time;
        else if (vr[i] == 4) value[i] = self->u;
        else if (vr[i] == 5) value[i] = self->warn_time;
        else return log_status(self, fmi2Error, "fmi2GetReal: unknown value reference");
    }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    Instance *self = c;
    if (misbehaves_in(self, IN_SET)) return log_status(self, fmi2Error, "fmi2SetReal: refused from misbehave_time on");
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] == 0) self->misbehave_time = value[i];
        else if (vr[i] == 4) self->u = value[i];
        else if (vr[i] == 5) self->warn_time = value[i];
        else return log_status(self, fmi2Error, "fmi2SetReal: only misbehave_time, u and warn_time can be set");
    }
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    Instance *self = c;
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] == 2) value[i] = self->mode;
        else if (vr[i] == 3) value[i] = self->misbehave_in;
        else return log_status(self, fmi2Error, "fmi2GetInteger: unknown value reference");
    }
    return fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    Instance *self = c;
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] == 2) self->mode = value[i];
        else if (vr[i] == 3) self->misbehave_in = value[i];
        else return log_status(self, fmi2Error, "fmi2SetInteger: unknown value reference");
    }
    return fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) { return nvr ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) { return nvr ? fmi2Error : fmi2OK; }
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) { return nvr ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) { return nvr ? fmi2Error : fmi2OK; }

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    Instance *self = c;
    if (self->warn_time >= 0 && !self->warned && misbehaves_at(t, self->warn_time, h) && self->callbacks.logger) {
        self->warned = 1;
        self->callbacks.logger(self->callbacks.componentEnvironment, self->name, fmi2Warning, "logStatusWarning",
                               "fmi2DoStep: warned once at warn_time");
    }
    if (self->misbehave_in == IN_DO_STEP && misbehaves_at(t, self->misbehave_time, h) && misbehave(self->mode))
        return log_status(self, fmi2Error, "fmi2DoStep: refused from misbehave_time on");
    self->time = t + h;
    self->step = h;
    return fmi2OK;
}
fmi2Status fmi2CancelStep(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) { return fmi2Discard; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) { return fmi2Discard; }
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) { return fmi2Discard; }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) { return fmi2Discard; }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) { return fmi2Discard; }
