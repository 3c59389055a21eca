/* A fixture: the first-order lag of lag_model.h, x' = (u - x) / T, y = x + k u, as an FMI 2.0
 * Model Exchange FMU (the master integrates x), correct unless compiled with a BROKEN_* macro:
 *   BROKEN_NAN_DERIVATIVE    fmi2GetDerivatives gives NaN from t = 0.5 s on
 *   BROKEN_STATES_IGNORED    fmi2SetContinuousStates ignores the states it is given
 *   BROKEN_ZERO_NOMINAL      fmi2GetNominalsOfContinuousStates gives 0
 *   BROKEN_WRONG_DERIVATIVE  fmi2GetDerivatives gives twice what der(x) reads
 *   BROKEN_NO_CONTINUOUS_TIME fmi2EnterContinuousTimeMode refuses
 *   BROKEN_IDLE_EVENT_INDICATOR an event indicator x - 0.75 (LagME2_indicator.xml declares it) whose
 *                            crossing changes nothing: an indicator of no switching
 *   MISBEHAVE_IN_DERIVATIVES=M fmi2GetDerivatives from t = 0.5 s on does what mode M of
 *                            tests/fmus/c/misbehave.h does (EXIT, ABORT, NULL_WRITE, SPIN)
 * Variables (value references): 0 k, 4 x0, 5 T (parameters), 1 u (input), 2 x (the state),
 * 3 y (outputs), 6 der(x). */
#include "lag_model.h"
#include "fmi2Functions.h"
#ifdef MISBEHAVE_IN_DERIVATIVES
#include "misbehave.h"
#endif

typedef struct {
    fmi2CallbackFunctions callbacks;
    char *name;
    Mode mode;
    Values v;
} Instance;

static fmi2Status refuse(Instance *self, fmi2Status status, const char *message) {
    if (self->callbacks.logger)
        self->callbacks.logger(self->callbacks.componentEnvironment, self->name, status,
                               "logStatusError", "%s", message);
    return status;
}

static double derivative(const Values *v) { return (v->u - v->x) / v->T; }

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) { return fmi2OK; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *callbacks, fmi2Boolean visible, fmi2Boolean logging) {
    if (type != fmi2ModelExchange) return NULL;
    Instance *self = calloc(1, sizeof(Instance));
    self->callbacks = *callbacks;
    self->name = strdup(name);
    self->mode = INSTANTIATED;
    start_values(&self->v);
    return self;
}
void fmi2FreeInstance(fmi2Component c) { Instance *self = c; free(self->name); free(self); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol, fmi2Real start,
                               fmi2Boolean stopDefined, fmi2Real stop) {
    ((Instance *)c)->v.time = start;
    return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { ((Instance *)c)->mode = INITIALIZATION; return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance *self = c;
    self->v.x = self->v.x0;
    self->mode = STEPPING;
    return fmi2OK;
}
fmi2Status fmi2Terminate(fmi2Component c) { ((Instance *)c)->mode = TERMINATED; return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) {
    Instance *self = c;
    self->mode = INSTANTIATED;
    start_values(&self->v);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    Instance *self = c;
    double x = lag_x(self->mode, &self->v);
    for (size_t i = 0; i < nvr; i++) {
        switch (vr[i]) {
            case 0: value[i] = self->v.k; break;
            case 1: value[i] = self->v.u; break;
            case 2: value[i] = x; break;
            case 3: value[i] = x + self->v.k * self->v.u; break;
            case 4: value[i] = self->v.x0; break;
            case 5: value[i] = self->v.T; break;
            case 6: value[i] = (self->v.u - x) / self->v.T; break;
            default: return refuse(self, fmi2Error, "fmi2GetReal: unknown value reference");
        }
    }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    Instance *self = c;
    for (size_t i = 0; i < nvr; i++) {
        if (!isfinite(value[i])) return refuse(self, fmi2Error, "fmi2SetReal: the value is not finite");
        if (vr[i] != 1 && self->mode == STEPPING)
            return refuse(self, fmi2Error, "fmi2SetReal: parameters are fixed after initialization");
        switch (vr[i]) {
            case 0: self->v.k = value[i]; break;
            case 1: self->v.u = value[i]; break;
            case 4: self->v.x0 = value[i]; break;
            case 5:
                if (!(value[i] >= 0.001)) return refuse(self, fmi2Error, "fmi2SetReal: T must be >= 0.001");
                self->v.T = value[i]; break;
            default: return refuse(self, fmi2Error, "fmi2SetReal: only k, u, x0 and T can be set");
        }
    }
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) { return nvr ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) { return nvr ? fmi2Error : fmi2OK; }
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) { return nvr ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) { return nvr ? fmi2Error : fmi2OK; }
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) { return nvr ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) { return nvr ? fmi2Error : fmi2OK; }
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { return fmi2Error; }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { return fmi2Error; }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { return fmi2Error; }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *size) { return fmi2Error; }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t size) { return fmi2Error; }
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t size, fmi2FMUstate *s) { return fmi2Error; }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[]) { return fmi2Error; }

/* Model Exchange */
fmi2Status fmi2EnterEventMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2False;
    info->nextEventTimeDefined = fmi2False;
    info->nextEventTime = 0.0;
    return fmi2OK;
}
fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
#ifdef BROKEN_NO_CONTINUOUS_TIME
    return refuse(c, fmi2Error, "fmi2EnterContinuousTimeMode: refused");
#endif
    return fmi2OK;
}
fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetPrior, fmi2Boolean *enterEventMode,
                                       fmi2Boolean *terminateSimulation) {
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}
fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) { ((Instance *)c)->v.time = time; return fmi2OK; }
fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    Instance *self = c;
    if (nx != 1) return refuse(self, fmi2Error, "fmi2SetContinuousStates: the FMU has 1 state");
#ifndef BROKEN_STATES_IGNORED
    self->v.x = x[0];
#endif
    return fmi2OK;
}
fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t nx) {
    Instance *self = c;
    if (nx != 1) return refuse(self, fmi2Error, "fmi2GetDerivatives: the FMU has 1 state");
    dx[0] = derivative(&self->v);
#ifdef BROKEN_WRONG_DERIVATIVE
    dx[0] *= 2;
#endif
#ifdef BROKEN_NAN_DERIVATIVE
    if (self->v.time >= 0.5) dx[0] = NAN;
#endif
#ifdef MISBEHAVE_IN_DERIVATIVES
    if (self->v.time >= 0.5) misbehave(MISBEHAVE_IN_DERIVATIVES);
#endif
    return fmi2OK;
}
fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t nz) {
#ifdef BROKEN_IDLE_EVENT_INDICATOR
    if (nz == 1) { z[0] = ((Instance *)c)->v.x - 0.75; return fmi2OK; }
#endif
    return nz ? fmi2Error : fmi2OK;
}
fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    Instance *self = c;
    if (nx != 1) return refuse(self, fmi2Error, "fmi2GetContinuousStates: the FMU has 1 state");
    x[0] = self->v.x;
    return fmi2OK;
}
fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    if (nx != 1) return fmi2Error;
    x_nominal[0] = 1.0;
#ifdef BROKEN_ZERO_NOMINAL
    x_nominal[0] = 0.0;
#endif
    return fmi2OK;
}

/* co-simulation: not offered */
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) { return fmi2Error; }
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) { return fmi2Error; }
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) { return fmi2Error; }
fmi2Status fmi2CancelStep(fmi2Component c) { return fmi2Error; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) { return fmi2Discard; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) { return fmi2Discard; }
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) { return fmi2Discard; }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) { return fmi2Discard; }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) { return fmi2Discard; }
