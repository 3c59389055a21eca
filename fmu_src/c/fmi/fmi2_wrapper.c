/* The FMI 2.0 interfaces of the native FMUs, co-simulation and model exchange in one binary:
 * a thin layer over fmi_common.c, shared by all the models (as the modelica Reference-FMUs share one model core across FMI
 * versions). Every function checks the call sequence, converts FMI 2.0 types and calls the
 * common code; fmi_common.h describes the one behavioural difference to the Python FMUs. */
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "model.h"

#define INSTANCE ((ModelInstance *)c)
#define REQUIRE(function, states)                                                                  \
    do {                                                                                           \
        if (c == NULL) return fmi2Error;                                                           \
        if (!call_allowed(INSTANCE, function, states)) return fmi2Error;                           \
    } while (0)
#define GET_AND_SET_STATES (IN_INSTANTIATED | IN_INITIALIZATION | IN_RUNNING)
#define GET_STATES (IN_INITIALIZATION | IN_RUNNING | IN_TERMINATED)
/* A Model Exchange call: refused on a co-simulation instance. */
#define REQUIRE_ME(function, states)                                                               \
    do {                                                                                           \
        if (c == NULL) return fmi2Error;                                                           \
        if (!interface_allows(INSTANCE, function, true)) return fmi2Error;                         \
        if (!call_allowed(INSTANCE, function, states)) return fmi2Error;                           \
    } while (0)
/* a model-exchange instance after initialization */
#define ME_RUNNING (IN_EVENT | IN_CONTINUOUS_TIME)

typedef struct {
    fmi2CallbackFunctions callbacks;
} Fmi2Wrapper;

static void log_fmi2(ModelInstance *instance, Status status, const char *category, const char *message)
{
    const Fmi2Wrapper *wrapper = instance->wrapper;
    if (wrapper->callbacks.logger != NULL) {
        wrapper->callbacks.logger(wrapper->callbacks.componentEnvironment, instance->instance_name,
                                  (fmi2Status)status, category, "%s", message);
    }
}

/* ------------------------------------------------------------------ common functions */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    (void)loggingOn;
    (void)nCategories;
    (void)categories;
    REQUIRE("fmi2SetDebugLogging", IN_ANY_STATE);
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    Fmi2Wrapper *wrapper;
    ModelInstance *instance;
    (void)fmuResourceLocation;
    (void)visible;
    (void)loggingOn;
    if (functions == NULL) return NULL;
    wrapper = calloc(1, sizeof *wrapper);
    if (wrapper == NULL) return NULL;
    wrapper->callbacks = *functions;
    instance = instance_new(instanceName, "fmi2", log_fmi2, wrapper);
    if (instance == NULL) {
        free(wrapper);
        return NULL;
    }
    instance->model_exchange = fmuType == fmi2ModelExchange;
    if (fmuType != fmi2CoSimulation && fmuType != fmi2ModelExchange) {
        log_status(instance, STATUS_ERROR, "fmi2Instantiate: fmuType %d is neither fmi2ModelExchange (0) nor "
                   "fmi2CoSimulation (1)", (int)fmuType);
    } else if (fmuGUID == NULL || strcmp(fmuGUID, MODEL_INSTANTIATION_TOKEN) != 0) {
        log_status(instance, STATUS_ERROR, "fmi2Instantiate: GUID %s does not match %s's %s",
                   fmuGUID != NULL ? fmuGUID : "(null)", MODEL_IDENTIFIER, MODEL_INSTANTIATION_TOKEN);
    } else {
        return instance;
    }
    instance_free(instance);
    free(wrapper);
    return NULL;
}

void fmi2FreeInstance(fmi2Component c)
{
    if (c == NULL) return;
    free(INSTANCE->wrapper);
    instance_free(INSTANCE);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    REQUIRE("fmi2SetupExperiment", IN_INSTANTIATED);
    return (fmi2Status)setup_experiment(INSTANCE, startTime);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    REQUIRE("fmi2EnterInitializationMode", IN_INSTANTIATED);
    return (fmi2Status)enter_initialization_mode(INSTANCE);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    REQUIRE("fmi2ExitInitializationMode", IN_INITIALIZATION);
    return (fmi2Status)exit_initialization_mode(INSTANCE);
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    REQUIRE("fmi2Terminate", IN_RUNNING);
    return (fmi2Status)terminate(INSTANCE, "fmi2Terminate");
}

fmi2Status fmi2Reset(fmi2Component c)
{
    REQUIRE("fmi2Reset", IN_ANY_STATE);
    instance_reset(INSTANCE);
    return fmi2OK;
}

/* ------------------------------------------------------------------ variables */

/* fmi2Integer is int, 32 bits on every platform FMI 2.0 targets: the table's int32_t. */
typedef char fmi2_integer_is_32_bits[sizeof(fmi2Integer) == sizeof(int32_t) ? 1 : -1];

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    REQUIRE("fmi2GetReal", GET_STATES);
    return (fmi2Status)get_values(INSTANCE, "fmi2GetReal", vr, nvr, TYPE_REAL, value);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    REQUIRE("fmi2GetInteger", GET_STATES);
    return (fmi2Status)get_values(INSTANCE, "fmi2GetInteger", vr, nvr, TYPE_INTEGER, value);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    Status status = STATUS_OK;
    size_t i;
    REQUIRE("fmi2GetBoolean", GET_STATES);
    for (i = 0; i < nvr; i++) { /* fmi2Boolean is an int, the table's values are bool */
        bool flag = false;
        const Status element = get_value(INSTANCE, "fmi2GetBoolean", vr[i], TYPE_BOOLEAN, &flag);
        if (element > status) status = element;
        value[i] = flag ? fmi2True : fmi2False;
    }
    return (fmi2Status)status;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    (void)vr;
    (void)value;
    REQUIRE("fmi2GetString", GET_STATES);
    return nvr == 0 ? fmi2OK : (fmi2Status)not_provided(INSTANCE, "fmi2GetString", "it has no String variables");
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    REQUIRE("fmi2SetReal", GET_AND_SET_STATES);
    return (fmi2Status)set_values(INSTANCE, "fmi2SetReal", vr, nvr, TYPE_REAL, value);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    REQUIRE("fmi2SetInteger", GET_AND_SET_STATES);
    return (fmi2Status)set_values(INSTANCE, "fmi2SetInteger", vr, nvr, TYPE_INTEGER, value);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    Status status = STATUS_OK;
    size_t i;
    REQUIRE("fmi2SetBoolean", GET_AND_SET_STATES);
    for (i = 0; i < nvr; i++) {
        const bool flag = value[i] != fmi2False;
        const Status element = set_value(INSTANCE, "fmi2SetBoolean", vr[i], TYPE_BOOLEAN, &flag);
        if (element > status) status = element;
    }
    return (fmi2Status)status;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    (void)vr;
    (void)value;
    REQUIRE("fmi2SetString", GET_AND_SET_STATES);
    return nvr == 0 ? fmi2OK : (fmi2Status)not_provided(INSTANCE, "fmi2SetString", "it has no String variables");
}

/* ------------------------------------------------------------------ FMU state */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    REQUIRE("fmi2GetFMUstate", IN_ANY_STATE);
    return (fmi2Status)get_fmu_state(INSTANCE, "fmi2GetFMUstate", FMUstate);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    REQUIRE("fmi2SetFMUstate", IN_ANY_STATE);
    return (fmi2Status)set_fmu_state(INSTANCE, "fmi2SetFMUstate", FMUstate);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    REQUIRE("fmi2FreeFMUstate", IN_ANY_STATE);
    free_fmu_state(FMUstate);
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    (void)FMUstate;
    REQUIRE("fmi2SerializedFMUstateSize", IN_ANY_STATE);
    *size = serialized_state_size();
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size)
{
    REQUIRE("fmi2SerializeFMUstate", IN_ANY_STATE);
    return (fmi2Status)serialize_fmu_state(INSTANCE, "fmi2SerializeFMUstate", FMUstate,
                                           (unsigned char *)serializedState, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    REQUIRE("fmi2DeSerializeFMUstate", IN_ANY_STATE);
    return (fmi2Status)deserialize_fmu_state(INSTANCE, "fmi2DeSerializeFMUstate",
                                             (const unsigned char *)serializedState, size, FMUstate);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown_ref;
    (void)nUnknown;
    (void)vKnown_ref;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    REQUIRE("fmi2GetDirectionalDerivative", IN_ANY_STATE);
    return (fmi2Status)not_provided(INSTANCE, "fmi2GetDirectionalDerivative",
                                    "providesDirectionalDerivative is false");
}

/* ------------------------------------------------------------------ co-simulation */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    REQUIRE("fmi2SetRealInputDerivatives", IN_ANY_STATE);
    return (fmi2Status)not_provided(INSTANCE, "fmi2SetRealInputDerivatives", "canInterpolateInputs is false");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    REQUIRE("fmi2GetRealOutputDerivatives", IN_ANY_STATE);
    return (fmi2Status)not_provided(INSTANCE, "fmi2GetRealOutputDerivatives", "maxOutputDerivativeOrder is 0");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    if (c == NULL) return fmi2Error;
    return (fmi2Status)do_step(INSTANCE, currentCommunicationPoint, communicationStepSize);
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    REQUIRE("fmi2CancelStep", IN_ANY_STATE);
    return (fmi2Status)not_provided(INSTANCE, "fmi2CancelStep", "doStep never returns fmi2Pending");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s;
    (void)value;
    REQUIRE("fmi2GetStatus", IN_STEPPING | IN_TERMINATED);
    return fmi2Discard; /* no asynchronous doStep, so there is no status to ask for */
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    REQUIRE("fmi2GetRealStatus", IN_STEPPING | IN_TERMINATED);
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    *value = INSTANCE->s.time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s;
    (void)value;
    REQUIRE("fmi2GetIntegerStatus", IN_STEPPING | IN_TERMINATED);
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    REQUIRE("fmi2GetBooleanStatus", IN_STEPPING | IN_TERMINATED);
    if (s != fmi2Terminated) return fmi2Discard;
    *value = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)s;
    (void)value;
    REQUIRE("fmi2GetStringStatus", IN_STEPPING | IN_TERMINATED);
    return fmi2Discard;
}

/* ------------------------------------------------------------------ model exchange */

fmi2Status fmi2EnterEventMode(fmi2Component c)
{
    REQUIRE_ME("fmi2EnterEventMode", ME_RUNNING);
    return (fmi2Status)enter_event_mode(INSTANCE, "fmi2EnterEventMode");
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *fmi2eventInfo)
{
    EventInfo info;
    Status status;
    REQUIRE_ME("fmi2NewDiscreteStates", IN_EVENT);
    status = update_discrete_states(INSTANCE, "fmi2NewDiscreteStates", &info);
    if (fmi2eventInfo != NULL) {
        fmi2eventInfo->newDiscreteStatesNeeded = fmi2False;
        fmi2eventInfo->terminateSimulation = fmi2False;
        fmi2eventInfo->nominalsOfContinuousStatesChanged = fmi2False;
        fmi2eventInfo->valuesOfContinuousStatesChanged = fmi2False;
        fmi2eventInfo->nextEventTimeDefined = info.next_event_time_defined ? fmi2True : fmi2False;
        fmi2eventInfo->nextEventTime = info.next_event_time;
    }
    return (fmi2Status)status;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c)
{
    REQUIRE_ME("fmi2EnterContinuousTimeMode", IN_EVENT);
    return (fmi2Status)enter_continuous_time_mode(INSTANCE, "fmi2EnterContinuousTimeMode");
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    REQUIRE_ME("fmi2CompletedIntegratorStep", IN_CONTINUOUS_TIME);
    if (enterEventMode != NULL) *enterEventMode = fmi2False;
    if (terminateSimulation != NULL) *terminateSimulation = fmi2False;
    return (fmi2Status)completed_integrator_step(INSTANCE, "fmi2CompletedIntegratorStep");
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time)
{
    REQUIRE_ME("fmi2SetTime", ME_RUNNING);
    return (fmi2Status)set_time(INSTANCE, "fmi2SetTime", time);
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx)
{
    REQUIRE_ME("fmi2SetContinuousStates", ME_RUNNING);
    return (fmi2Status)set_continuous_states(INSTANCE, "fmi2SetContinuousStates", x, nx);
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx)
{
    REQUIRE_ME("fmi2GetDerivatives", GET_STATES);
    return (fmi2Status)get_derivatives(INSTANCE, "fmi2GetDerivatives", derivatives, nx);
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni)
{
    REQUIRE_ME("fmi2GetEventIndicators", GET_STATES);
    return (fmi2Status)get_event_indicators(INSTANCE, "fmi2GetEventIndicators", eventIndicators, ni);
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx)
{
    REQUIRE_ME("fmi2GetContinuousStates", GET_STATES);
    return (fmi2Status)get_continuous_states(INSTANCE, "fmi2GetContinuousStates", x, nx);
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx)
{
    REQUIRE_ME("fmi2GetNominalsOfContinuousStates", IN_ANY_STATE);
    return (fmi2Status)get_nominals(INSTANCE, "fmi2GetNominalsOfContinuousStates", x_nominal, nx);
}
