/* The FMI 3.0 interfaces of the native FMUs, co-simulation and model exchange in one binary:
 * a thin layer over fmi_common.c, shared by all the models, the twin of fmi2_wrapper.c.
 * Float64, Int32 and Boolean are the only variable types; every other type's getter and
 * setter exists (a host may look them up) and refuses any value reference. No event mode in
 * co-simulation, no clocks, no intermediate update. */
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "model.h"

#define INSTANCE ((ModelInstance *)instance)
#define REQUIRE(function, states)                                                                  \
    do {                                                                                           \
        if (instance == NULL) return fmi3Error;                                                    \
        if (!call_allowed(INSTANCE, function, states)) return fmi3Error;                           \
    } while (0)
#define SET_STATES (IN_INSTANTIATED | IN_INITIALIZATION | IN_RUNNING)
#define GET_STATES (IN_INITIALIZATION | IN_RUNNING | IN_TERMINATED)
/* A Model Exchange call: refused on a co-simulation instance. */
#define REQUIRE_ME(function, states)                                                               \
    do {                                                                                           \
        if (instance == NULL) return fmi3Error;                                                    \
        if (!interface_allows(INSTANCE, function, true)) return fmi3Error;                         \
        if (!call_allowed(INSTANCE, function, states)) return fmi3Error;                           \
    } while (0)
/* a model-exchange instance after initialization */
#define ME_RUNNING (IN_EVENT | IN_CONTINUOUS_TIME)

typedef struct {
    fmi3InstanceEnvironment environment;
    fmi3LogMessageCallback log_message;
} Fmi3Wrapper;

static void free_instance(ModelInstance *instance)
{
    free(instance->wrapper);
    instance_free(instance);
}

static void log_fmi3(ModelInstance *instance, Status status, const char *category, const char *message)
{
    const Fmi3Wrapper *wrapper = instance->wrapper;
    if (wrapper->log_message != NULL) wrapper->log_message(wrapper->environment, (fmi3Status)status, category, message);
}

/* A vector call must give one value per value reference: every variable is a scalar. */
static bool scalar_values(ModelInstance *instance, const char *function, size_t references, size_t values)
{
    if (references == values) return true;
    log_status(instance, STATUS_ERROR, "%s: %lu value references but %lu values; %s has scalar variables only",
               function, (unsigned long)references, (unsigned long)values, MODEL_IDENTIFIER);
    return false;
}

/* ------------------------------------------------------------------ life cycle */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    (void)loggingOn;
    (void)nCategories;
    (void)categories;
    REQUIRE("fmi3SetDebugLogging", IN_ANY_STATE);
    return fmi3OK;
}

/* A new instance, or NULL with why logged: the token is not this FMU's. */
static ModelInstance *new_instance(const char *function, fmi3String instanceName, fmi3String instantiationToken,
                                   fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage)
{
    Fmi3Wrapper *wrapper = calloc(1, sizeof *wrapper);
    ModelInstance *instance;
    if (wrapper == NULL) return NULL;
    wrapper->environment = instanceEnvironment;
    wrapper->log_message = logMessage;
    instance = instance_new(instanceName, "fmi3", log_fmi3, wrapper);
    if (instance == NULL) {
        free(wrapper);
        return NULL;
    }
    if (instantiationToken == NULL || strcmp(instantiationToken, MODEL_INSTANTIATION_TOKEN) != 0) {
        log_status(instance, STATUS_ERROR, "%s: instantiation token %s does not match %s's %s", function,
                   instantiationToken != NULL ? instantiationToken : "(null)", MODEL_IDENTIFIER,
                   MODEL_INSTANTIATION_TOKEN);
        free_instance(instance);
        return NULL;
    }
    return instance;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    ModelInstance *instance;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    instance = new_instance("fmi3InstantiateModelExchange", instanceName, instantiationToken, instanceEnvironment,
                            logMessage);
    if (instance != NULL) instance->model_exchange = true;
    return instance;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    ModelInstance *instance;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables;
    (void)intermediateUpdate;
    instance = new_instance("fmi3InstantiateCoSimulation", instanceName, instantiationToken, instanceEnvironment,
                            logMessage);
    if (instance == NULL) return NULL;
    if (eventModeUsed) {
        log_status(instance, STATUS_ERROR, "fmi3InstantiateCoSimulation: %s has no event mode "
                   "(hasEventMode is false)", MODEL_IDENTIFIER);
    } else if (nRequiredIntermediateVariables > 0) {
        log_status(instance, STATUS_ERROR, "fmi3InstantiateCoSimulation: %s provides no intermediate update",
                   MODEL_IDENTIFIER);
    } else {
        return instance;
    }
    free_instance(instance);
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instanceName;
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    (void)clockUpdate;
    (void)lockPreemption;
    (void)unlockPreemption;
    if (logMessage != NULL) {
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   MODEL_IDENTIFIER " provides co-simulation and model exchange, not scheduled execution");
    }
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance)
{
    if (instance == NULL) return;
    free_instance(INSTANCE);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    REQUIRE("fmi3EnterInitializationMode", IN_INSTANTIATED);
    if (setup_experiment(INSTANCE, startTime) != STATUS_OK) return fmi3Error;
    return (fmi3Status)enter_initialization_mode(INSTANCE);
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    REQUIRE("fmi3ExitInitializationMode", IN_INITIALIZATION);
    return (fmi3Status)exit_initialization_mode(INSTANCE);
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance)
{
    if (instance != NULL && !INSTANCE->model_exchange) {
        return (fmi3Status)not_provided(INSTANCE, "fmi3EnterEventMode", "it has no event mode in co-simulation "
                                        "(hasEventMode is false)");
    }
    REQUIRE("fmi3EnterEventMode", ME_RUNNING);
    return (fmi3Status)enter_event_mode(INSTANCE, "fmi3EnterEventMode");
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    REQUIRE("fmi3Terminate", IN_RUNNING);
    return (fmi3Status)terminate(INSTANCE, "fmi3Terminate");
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    REQUIRE("fmi3Reset", IN_ANY_STATE);
    instance_reset(INSTANCE);
    return fmi3OK;
}

/* ------------------------------------------------------------------ variables */

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          fmi3Float64 values[], size_t nValues)
{
    REQUIRE("fmi3GetFloat64", GET_STATES);
    if (!scalar_values(INSTANCE, "fmi3GetFloat64", nValueReferences, nValues)) return fmi3Error;
    return (fmi3Status)get_values(INSTANCE, "fmi3GetFloat64", valueReferences, nValueReferences, TYPE_REAL, values);
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Int32 values[], size_t nValues)
{
    REQUIRE("fmi3GetInt32", GET_STATES);
    if (!scalar_values(INSTANCE, "fmi3GetInt32", nValueReferences, nValues)) return fmi3Error;
    return (fmi3Status)get_values(INSTANCE, "fmi3GetInt32", valueReferences, nValueReferences, TYPE_INTEGER, values);
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          fmi3Boolean values[], size_t nValues)
{
    REQUIRE("fmi3GetBoolean", GET_STATES);
    if (!scalar_values(INSTANCE, "fmi3GetBoolean", nValueReferences, nValues)) return fmi3Error;
    return (fmi3Status)get_values(INSTANCE, "fmi3GetBoolean", valueReferences, nValueReferences, TYPE_BOOLEAN, values);
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          const fmi3Float64 values[], size_t nValues)
{
    REQUIRE("fmi3SetFloat64", SET_STATES);
    if (!scalar_values(INSTANCE, "fmi3SetFloat64", nValueReferences, nValues)) return fmi3Error;
    return (fmi3Status)set_values(INSTANCE, "fmi3SetFloat64", valueReferences, nValueReferences, TYPE_REAL, values);
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Int32 values[], size_t nValues)
{
    REQUIRE("fmi3SetInt32", SET_STATES);
    if (!scalar_values(INSTANCE, "fmi3SetInt32", nValueReferences, nValues)) return fmi3Error;
    return (fmi3Status)set_values(INSTANCE, "fmi3SetInt32", valueReferences, nValueReferences, TYPE_INTEGER, values);
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          const fmi3Boolean values[], size_t nValues)
{
    REQUIRE("fmi3SetBoolean", SET_STATES);
    if (!scalar_values(INSTANCE, "fmi3SetBoolean", nValueReferences, nValues)) return fmi3Error;
    return (fmi3Status)set_values(INSTANCE, "fmi3SetBoolean", valueReferences, nValueReferences, TYPE_BOOLEAN, values);
}

/* The variable types this FMU does not have: any value reference is refused. */
#define NO_SUCH_TYPE(function, value_type, states)                                                        \
    fmi3Status function(fmi3Instance instance, const fmi3ValueReference valueReferences[],                \
                        size_t nValueReferences, value_type values[], size_t nValues)                      \
    {                                                                                                      \
        (void)valueReferences;                                                                             \
        (void)values;                                                                                      \
        (void)nValues;                                                                                     \
        REQUIRE(#function, states);                                                                        \
        return nValueReferences == 0 ? fmi3OK                                                              \
                                     : (fmi3Status)not_provided(INSTANCE, #function, "it has no such variables"); \
    }

NO_SUCH_TYPE(fmi3GetFloat32, fmi3Float32, GET_STATES)
NO_SUCH_TYPE(fmi3GetInt8, fmi3Int8, GET_STATES)
NO_SUCH_TYPE(fmi3GetUInt8, fmi3UInt8, GET_STATES)
NO_SUCH_TYPE(fmi3GetInt16, fmi3Int16, GET_STATES)
NO_SUCH_TYPE(fmi3GetUInt16, fmi3UInt16, GET_STATES)
NO_SUCH_TYPE(fmi3GetUInt32, fmi3UInt32, GET_STATES)
NO_SUCH_TYPE(fmi3GetInt64, fmi3Int64, GET_STATES)
NO_SUCH_TYPE(fmi3GetUInt64, fmi3UInt64, GET_STATES)
NO_SUCH_TYPE(fmi3GetString, fmi3String, GET_STATES)
NO_SUCH_TYPE(fmi3SetFloat32, const fmi3Float32, SET_STATES)
NO_SUCH_TYPE(fmi3SetInt8, const fmi3Int8, SET_STATES)
NO_SUCH_TYPE(fmi3SetUInt8, const fmi3UInt8, SET_STATES)
NO_SUCH_TYPE(fmi3SetInt16, const fmi3Int16, SET_STATES)
NO_SUCH_TYPE(fmi3SetUInt16, const fmi3UInt16, SET_STATES)
NO_SUCH_TYPE(fmi3SetUInt32, const fmi3UInt32, SET_STATES)
NO_SUCH_TYPE(fmi3SetInt64, const fmi3Int64, SET_STATES)
NO_SUCH_TYPE(fmi3SetUInt64, const fmi3UInt64, SET_STATES)
NO_SUCH_TYPE(fmi3SetString, const fmi3String, SET_STATES)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues)
{
    (void)valueSizes;
    return fmi3GetUInt64(instance, valueReferences, nValueReferences, (fmi3UInt64 *)(void *)values, nValues);
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues)
{
    (void)valueSizes;
    return fmi3SetUInt64(instance, valueReferences, nValueReferences, (const fmi3UInt64 *)(const void *)values,
                         nValues);
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Clock values[])
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)values;
    REQUIRE("fmi3GetClock", IN_ANY_STATE);
    return (fmi3Status)not_provided(INSTANCE, "fmi3GetClock", "it has no clocks");
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Clock values[])
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)values;
    REQUIRE("fmi3SetClock", IN_ANY_STATE);
    return (fmi3Status)not_provided(INSTANCE, "fmi3SetClock", "it has no clocks");
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies)
{
    (void)valueReference;
    (void)nDependencies;
    REQUIRE("fmi3GetNumberOfVariableDependencies", IN_ANY_STATE);
    return (fmi3Status)not_provided(INSTANCE, "fmi3GetNumberOfVariableDependencies",
                                    "the dependencies are in the modelDescription's ModelStructure");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies)
{
    (void)dependent;
    (void)elementIndicesOfDependent;
    (void)independents;
    (void)elementIndicesOfIndependents;
    (void)dependencyKinds;
    (void)nDependencies;
    REQUIRE("fmi3GetVariableDependencies", IN_ANY_STATE);
    return (fmi3Status)not_provided(INSTANCE, "fmi3GetVariableDependencies",
                                    "the dependencies are in the modelDescription's ModelStructure");
}

/* ------------------------------------------------------------------ FMU state */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    REQUIRE("fmi3GetFMUState", IN_ANY_STATE);
    return (fmi3Status)get_fmu_state(INSTANCE, "fmi3GetFMUState", FMUState);
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    REQUIRE("fmi3SetFMUState", IN_ANY_STATE);
    return (fmi3Status)set_fmu_state(INSTANCE, "fmi3SetFMUState", FMUState);
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    REQUIRE("fmi3FreeFMUState", IN_ANY_STATE);
    free_fmu_state(FMUState);
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size)
{
    (void)FMUState;
    REQUIRE("fmi3SerializedFMUStateSize", IN_ANY_STATE);
    *size = serialized_state_size();
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size)
{
    REQUIRE("fmi3SerializeFMUState", IN_ANY_STATE);
    return (fmi3Status)serialize_fmu_state(INSTANCE, "fmi3SerializeFMUState", FMUState, serializedState, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState)
{
    REQUIRE("fmi3DeserializeFMUState", IN_ANY_STATE);
    return (fmi3Status)deserialize_fmu_state(INSTANCE, "fmi3DeserializeFMUState", serializedState, size, FMUState);
}

/* ------------------------------------------------------------------ what co-simulation without
 * events, clocks or derivatives does not provide */

#define NOT_PROVIDED(function, reason, ...)                                                               \
    fmi3Status function(fmi3Instance instance, __VA_ARGS__)                                                \
    {                                                                                                      \
        REQUIRE(#function, IN_ANY_STATE);                                                                  \
        return (fmi3Status)not_provided(INSTANCE, #function, reason);                                      \
    }
#define NOT_PROVIDED_0(function, reason)                                                                  \
    fmi3Status function(fmi3Instance instance)                                                             \
    {                                                                                                      \
        REQUIRE(#function, IN_ANY_STATE);                                                                  \
        return (fmi3Status)not_provided(INSTANCE, #function, reason);                                      \
    }

#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-parameter"
#endif
NOT_PROVIDED(fmi3GetDirectionalDerivative, "providesDirectionalDerivative is false",
             const fmi3ValueReference unknowns[], size_t nUnknowns, const fmi3ValueReference knowns[],
             size_t nKnowns, const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
NOT_PROVIDED(fmi3GetAdjointDerivative, "providesAdjointDerivatives is false",
             const fmi3ValueReference unknowns[], size_t nUnknowns, const fmi3ValueReference knowns[],
             size_t nKnowns, const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
NOT_PROVIDED_0(fmi3EnterConfigurationMode, "it has no structural parameters")
NOT_PROVIDED_0(fmi3ExitConfigurationMode, "it has no structural parameters")
NOT_PROVIDED(fmi3GetIntervalDecimal, "it has no clocks", const fmi3ValueReference valueReferences[],
             size_t nValueReferences, fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[])
NOT_PROVIDED(fmi3GetIntervalFraction, "it has no clocks", const fmi3ValueReference valueReferences[],
             size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
             fmi3IntervalQualifier qualifiers[])
NOT_PROVIDED(fmi3GetShiftDecimal, "it has no clocks", const fmi3ValueReference valueReferences[],
             size_t nValueReferences, fmi3Float64 shifts[])
NOT_PROVIDED(fmi3GetShiftFraction, "it has no clocks", const fmi3ValueReference valueReferences[],
             size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[])
NOT_PROVIDED(fmi3SetIntervalDecimal, "it has no clocks", const fmi3ValueReference valueReferences[],
             size_t nValueReferences, const fmi3Float64 intervals[])
NOT_PROVIDED(fmi3SetIntervalFraction, "it has no clocks", const fmi3ValueReference valueReferences[],
             size_t nValueReferences, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
NOT_PROVIDED(fmi3SetShiftDecimal, "it has no clocks", const fmi3ValueReference valueReferences[],
             size_t nValueReferences, const fmi3Float64 shifts[])
NOT_PROVIDED(fmi3SetShiftFraction, "it has no clocks", const fmi3ValueReference valueReferences[],
             size_t nValueReferences, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
NOT_PROVIDED_0(fmi3EvaluateDiscreteStates, "it has no clocks")
NOT_PROVIDED_0(fmi3EnterStepMode, "it has no event mode, so it never leaves step mode")
NOT_PROVIDED(fmi3GetOutputDerivatives, "maxOutputDerivativeOrder is 0", const fmi3ValueReference valueReferences[],
             size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues)
NOT_PROVIDED(fmi3ActivateModelPartition, "it is not a scheduled-execution FMU", fmi3ValueReference clockReference,
             fmi3Float64 activationTime)
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif

/* ------------------------------------------------------------------ co-simulation */

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime)
{
    Status status;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (instance == NULL) return fmi3Error;
    status = do_step(INSTANCE, currentCommunicationPoint, communicationStepSize);
    if (eventHandlingNeeded != NULL) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation != NULL) *terminateSimulation = fmi3False;
    if (earlyReturn != NULL) *earlyReturn = fmi3False;
    if (lastSuccessfulTime != NULL) *lastSuccessfulTime = INSTANCE->s.time;
    return (fmi3Status)status;
}

/* ------------------------------------------------------------------ model exchange */

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime)
{
    EventInfo info;
    Status status;
    REQUIRE_ME("fmi3UpdateDiscreteStates", IN_EVENT);
    status = update_discrete_states(INSTANCE, "fmi3UpdateDiscreteStates", &info);
    if (discreteStatesNeedUpdate != NULL) *discreteStatesNeedUpdate = fmi3False;
    if (terminateSimulation != NULL) *terminateSimulation = fmi3False;
    if (nominalsOfContinuousStatesChanged != NULL) *nominalsOfContinuousStatesChanged = fmi3False;
    if (valuesOfContinuousStatesChanged != NULL) *valuesOfContinuousStatesChanged = fmi3False;
    if (nextEventTimeDefined != NULL) *nextEventTimeDefined = info.next_event_time_defined ? fmi3True : fmi3False;
    if (nextEventTime != NULL) *nextEventTime = info.next_event_time;
    return (fmi3Status)status;
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance)
{
    REQUIRE_ME("fmi3EnterContinuousTimeMode", IN_EVENT);
    return (fmi3Status)enter_continuous_time_mode(INSTANCE, "fmi3EnterContinuousTimeMode");
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    REQUIRE_ME("fmi3CompletedIntegratorStep", IN_CONTINUOUS_TIME);
    if (enterEventMode != NULL) *enterEventMode = fmi3False;
    if (terminateSimulation != NULL) *terminateSimulation = fmi3False;
    return (fmi3Status)completed_integrator_step(INSTANCE, "fmi3CompletedIntegratorStep");
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time)
{
    REQUIRE_ME("fmi3SetTime", ME_RUNNING);
    return (fmi3Status)set_time(INSTANCE, "fmi3SetTime", time);
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    REQUIRE_ME("fmi3SetContinuousStates", ME_RUNNING);
    return (fmi3Status)set_continuous_states(INSTANCE, "fmi3SetContinuousStates", continuousStates,
                                             nContinuousStates);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates)
{
    REQUIRE_ME("fmi3GetContinuousStateDerivatives", GET_STATES);
    return (fmi3Status)get_derivatives(INSTANCE, "fmi3GetContinuousStateDerivatives", derivatives,
                                       nContinuousStates);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators)
{
    REQUIRE_ME("fmi3GetEventIndicators", GET_STATES);
    return (fmi3Status)get_event_indicators(INSTANCE, "fmi3GetEventIndicators", eventIndicators, nEventIndicators);
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates)
{
    REQUIRE_ME("fmi3GetContinuousStates", GET_STATES);
    return (fmi3Status)get_continuous_states(INSTANCE, "fmi3GetContinuousStates", continuousStates,
                                             nContinuousStates);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[], size_t nContinuousStates)
{
    REQUIRE_ME("fmi3GetNominalsOfContinuousStates", IN_ANY_STATE);
    return (fmi3Status)get_nominals(INSTANCE, "fmi3GetNominalsOfContinuousStates", nominals, nContinuousStates);
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators)
{
    REQUIRE_ME("fmi3GetNumberOfEventIndicators", IN_ANY_STATE);
    if (nEventIndicators == NULL) {
        log_status(INSTANCE, STATUS_ERROR, "fmi3GetNumberOfEventIndicators: the pointer for the count is NULL");
        return fmi3Error;
    }
    *nEventIndicators = MODEL_EVENT_INDICATOR_COUNT;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates)
{
    REQUIRE_ME("fmi3GetNumberOfContinuousStates", IN_ANY_STATE);
    if (nContinuousStates == NULL) {
        log_status(INSTANCE, STATUS_ERROR, "fmi3GetNumberOfContinuousStates: the pointer for the count is NULL");
        return fmi3Error;
    }
    *nContinuousStates = MODEL_STATE_COUNT;
    return fmi3OK;
}
