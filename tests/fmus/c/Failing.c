/* A minimal FMI 2.0 co-simulation FMU whose fmi2DoStep returns a chosen status (fmi2Error by
 * default) from t = fail_time on, so the master's handling of a failing FMU can be tested
 * with a status pythonfmu cannot produce.
 * Variables: 0 fail_time (parameter), 1 y = t (output), 2 fail_status (Integer parameter),
 * 3 u (input), 4 echo = u (output, direct feedthrough). Being C, it also serves to measure
 * the master's own overhead (tests/benchmark_master.py). */
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

typedef struct {
    fmi2CallbackFunctions callbacks;
    fmi2String name;
    double time, fail_time, u;
    int fail_status;
} Instance;

static fmi2Status log_status(Instance *self, fmi2Status status, const char *message) {
    if (self->callbacks.logger)
        self->callbacks.logger(self->callbacks.componentEnvironment, self->name, status,
                               "logStatusError", "%s", message);
    return status;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) { return fmi2OK; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *callbacks, fmi2Boolean visible, fmi2Boolean logging) {
    Instance *self = calloc(1, sizeof(Instance));
    self->callbacks = *callbacks;
    self->name = strdup(name);
    self->fail_time = 3.0;
    self->fail_status = fmi2Error;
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
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] == 0) value[i] = self->fail_time;
        else if (vr[i] == 1) value[i] = self->time;
        else if (vr[i] == 3 || vr[i] == 4) value[i] = self->u;
        else return log_status(self, fmi2Error, "fmi2GetReal: unknown value reference");
    }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    Instance *self = c;
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] == 0) self->fail_time = value[i];
        else if (vr[i] == 3) self->u = value[i];
        else return log_status(self, fmi2Error, "fmi2SetReal: only fail_time and u can be set");
    }
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    Instance *self = c;
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] == 2) value[i] = self->fail_status;
        else return log_status(self, fmi2Error, "fmi2GetInteger: unknown value reference");
    }
    return fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    Instance *self = c;
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] == 2) self->fail_status = value[i];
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
    if (t >= self->fail_time - 1e-9 * h)
        return log_status(self, (fmi2Status)self->fail_status, "fmi2DoStep: failing on purpose at fail_time");
    self->time = t + h;
    return fmi2OK;
}
fmi2Status fmi2CancelStep(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) { return fmi2Discard; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) { return fmi2Discard; }
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) { return fmi2Discard; }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) { return fmi2Discard; }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) { return fmi2Discard; }
