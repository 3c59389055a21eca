/* A host without Python for the native FMUs: loads a plant and a controller FMU's shared
 * library with dlopen, runs the delay-free closed loop of tests/fmpy_loop.py (plant outputs
 * -> controller inputs -> controller torques -> plant inputs, then both step), saves,
 * serializes and restores both FMU states on the way, and sends one refused value. Used by
 * benchmarks/valgrind_native.py to run a full default run under valgrind memcheck.
 *
 * usage: native_closed_loop VERSION PLANT.so PLANT_ID PLANT_TOKEN CONTROLLER.so CONTROLLER_ID
 *            CONTROLLER_TOKEN STOP STEP  <10 plant output VRs> <10 controller input VRs>
 *            <2 controller torque VRs> <2 plant torque VRs>
 * The measured signals are x y z theta psi u v w q r, in that order. */
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2FunctionTypes.h"
#include "fmi3FunctionTypes.h"

#define MEASURED 10

typedef struct {
    int version;
    void *library, *instance;
    const char *name;
} Fmu;

typedef void (*AnyFunction)(void);

/* dlsym gives an object pointer; ISO C converts it to a function pointer only through memory. */
static AnyFunction symbol(Fmu *fmu, const char *function)
{
    char name[128];
    void *address;
    AnyFunction entry;
    snprintf(name, sizeof name, "fmi%d%s", fmu->version, function);
    address = dlsym(fmu->library, name);
    if (address == NULL) {
        fprintf(stderr, "%s: no symbol %s\n", fmu->name, name);
        exit(2);
    }
    memcpy(&entry, &address, sizeof entry);
    return entry;
}
/* The FMU's fmi<version><function>, as a pointer of the FMI header's function type. */
#define CALL(fmu, type, function) ((type *)symbol(fmu, function))

static void fmi2_logger(fmi2ComponentEnvironment environment, fmi2String name, fmi2Status status,
                        fmi2String category, fmi2String message, ...)
{
    va_list arguments;
    (void)environment;
    fprintf(stderr, "[%s %d %s] ", name, (int)status, category);
    va_start(arguments, message);
    vfprintf(stderr, message, arguments);
    va_end(arguments);
    fputc('\n', stderr);
}

static void fmi3_logger(fmi3InstanceEnvironment environment, fmi3Status status, fmi3String category,
                        fmi3String message)
{
    fprintf(stderr, "[%s %d %s] %s\n", (const char *)environment, (int)status, category, message);
}

static fmi2CallbackFunctions fmi2_callbacks = {fmi2_logger, calloc, free, NULL, NULL};

static void check(Fmu *fmu, const char *what, int status)
{
    if (status > 1) {
        fprintf(stderr, "%s: %s returned status %d\n", fmu->name, what, status);
        exit(3);
    }
}

static void open_fmu(Fmu *fmu, int version, const char *path, const char *name, const char *token)
{
    fmu->version = version;
    fmu->name = name;
    fmu->library = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (fmu->library == NULL) {
        fprintf(stderr, "%s: %s\n", path, dlerror());
        exit(2);
    }
    if (version == 2) {
        fmu->instance = CALL(fmu, fmi2InstantiateTYPE, "Instantiate")(name, fmi2CoSimulation, token, "",
                                                                      &fmi2_callbacks, fmi2False, fmi2True);
        if (fmu->instance == NULL) exit(3);
        check(fmu, "setupExperiment", CALL(fmu, fmi2SetupExperimentTYPE, "SetupExperiment")(
                                          fmu->instance, fmi2False, 0.0, 0.0, fmi2False, 0.0));
        check(fmu, "enterInitializationMode",
              CALL(fmu, fmi2EnterInitializationModeTYPE, "EnterInitializationMode")(fmu->instance));
        check(fmu, "exitInitializationMode",
              CALL(fmu, fmi2ExitInitializationModeTYPE, "ExitInitializationMode")(fmu->instance));
    } else {
        fmu->instance = CALL(fmu, fmi3InstantiateCoSimulationTYPE, "InstantiateCoSimulation")(
            name, token, "", fmi3False, fmi3True, fmi3False, fmi3False, NULL, 0, (void *)name, fmi3_logger, NULL);
        if (fmu->instance == NULL) exit(3);
        check(fmu, "enterInitializationMode", CALL(fmu, fmi3EnterInitializationModeTYPE, "EnterInitializationMode")(
                                                  fmu->instance, fmi3False, 0.0, 0.0, fmi3False, 0.0));
        check(fmu, "exitInitializationMode",
              CALL(fmu, fmi3ExitInitializationModeTYPE, "ExitInitializationMode")(fmu->instance));
    }
}

static int get_reals(Fmu *fmu, const unsigned *references, size_t count, double *values)
{
    if (fmu->version == 2) return CALL(fmu, fmi2GetRealTYPE, "GetReal")(fmu->instance, references, count, values);
    return CALL(fmu, fmi3GetFloat64TYPE, "GetFloat64")(fmu->instance, references, count, values, count);
}

static int set_reals(Fmu *fmu, const unsigned *references, size_t count, const double *values)
{
    if (fmu->version == 2) return CALL(fmu, fmi2SetRealTYPE, "SetReal")(fmu->instance, references, count, values);
    return CALL(fmu, fmi3SetFloat64TYPE, "SetFloat64")(fmu->instance, references, count, values, count);
}

static int do_step(Fmu *fmu, double time, double step)
{
    fmi3Boolean event, terminate, early;
    fmi3Float64 last;
    if (fmu->version == 2) return CALL(fmu, fmi2DoStepTYPE, "DoStep")(fmu->instance, time, step, fmi2True);
    return CALL(fmu, fmi3DoStepTYPE, "DoStep")(fmu->instance, time, step, fmi3True, &event, &terminate, &early, &last);
}

/* Get the FMU state, serialize it, free it, deserialize it into a new state and set that. */
static void round_trip_state(Fmu *fmu)
{
    void *state = NULL, *restored = NULL;
    unsigned char *bytes;
    size_t size = 0;
    if (fmu->version == 2) {
        check(fmu, "getFMUstate", CALL(fmu, fmi2GetFMUstateTYPE, "GetFMUstate")(fmu->instance, &state));
        check(fmu, "serializedSize", CALL(fmu, fmi2SerializedFMUstateSizeTYPE, "SerializedFMUstateSize")(
                                         fmu->instance, state, &size));
        bytes = malloc(size);
        check(fmu, "serialize", CALL(fmu, fmi2SerializeFMUstateTYPE, "SerializeFMUstate")(
                                    fmu->instance, state, (fmi2Byte *)bytes, size));
        check(fmu, "freeFMUstate", CALL(fmu, fmi2FreeFMUstateTYPE, "FreeFMUstate")(fmu->instance, &state));
        check(fmu, "deserialize", CALL(fmu, fmi2DeSerializeFMUstateTYPE, "DeSerializeFMUstate")(
                                      fmu->instance, (const fmi2Byte *)bytes, size, &restored));
        check(fmu, "setFMUstate", CALL(fmu, fmi2SetFMUstateTYPE, "SetFMUstate")(fmu->instance, restored));
        check(fmu, "freeFMUstate", CALL(fmu, fmi2FreeFMUstateTYPE, "FreeFMUstate")(fmu->instance, &restored));
    } else {
        check(fmu, "getFMUState", CALL(fmu, fmi3GetFMUStateTYPE, "GetFMUState")(fmu->instance, &state));
        check(fmu, "serializedSize", CALL(fmu, fmi3SerializedFMUStateSizeTYPE, "SerializedFMUStateSize")(
                                         fmu->instance, state, &size));
        bytes = malloc(size);
        check(fmu, "serialize", CALL(fmu, fmi3SerializeFMUStateTYPE, "SerializeFMUState")(
                                    fmu->instance, state, bytes, size));
        check(fmu, "freeFMUState", CALL(fmu, fmi3FreeFMUStateTYPE, "FreeFMUState")(fmu->instance, &state));
        check(fmu, "deserialize", CALL(fmu, fmi3DeserializeFMUStateTYPE, "DeserializeFMUState")(
                                      fmu->instance, bytes, size, &restored));
        check(fmu, "setFMUState", CALL(fmu, fmi3SetFMUStateTYPE, "SetFMUState")(fmu->instance, restored));
        check(fmu, "freeFMUState", CALL(fmu, fmi3FreeFMUStateTYPE, "FreeFMUState")(fmu->instance, &restored));
    }
    free(bytes);
}

static void close_fmu(Fmu *fmu)
{
    if (fmu->version == 2) {
        check(fmu, "terminate", CALL(fmu, fmi2TerminateTYPE, "Terminate")(fmu->instance));
        CALL(fmu, fmi2FreeInstanceTYPE, "FreeInstance")(fmu->instance);
    } else {
        check(fmu, "terminate", CALL(fmu, fmi3TerminateTYPE, "Terminate")(fmu->instance));
        CALL(fmu, fmi3FreeInstanceTYPE, "FreeInstance")(fmu->instance);
    }
    dlclose(fmu->library);
}

int main(int argc, char **argv)
{
    Fmu plant, controller;
    unsigned plant_outputs[MEASURED], controller_inputs[MEASURED], torques_out[2], torques_in[2];
    double measured[MEASURED], torques[2], stop, step, refused = NAN;
    long k, steps, save_at;
    int i, version;
    if (argc != 10 + 2 * MEASURED + 4) {
        fprintf(stderr, "usage: see the head of native_closed_loop.c (%d arguments given)\n", argc - 1);
        return 2;
    }
    version = atoi(argv[1]);
    stop = atof(argv[8]);
    step = atof(argv[9]);
    for (i = 0; i < MEASURED; i++) {
        plant_outputs[i] = (unsigned)atol(argv[10 + i]);
        controller_inputs[i] = (unsigned)atol(argv[10 + MEASURED + i]);
    }
    for (i = 0; i < 2; i++) {
        torques_out[i] = (unsigned)atol(argv[10 + 2 * MEASURED + i]);
        torques_in[i] = (unsigned)atol(argv[12 + 2 * MEASURED + i]);
    }
    open_fmu(&plant, version, argv[2], "plant", argv[4]);
    open_fmu(&controller, version, argv[5], "controller", argv[7]);
    steps = lround(stop / step);
    save_at = steps / 6;
    for (k = 0; k <= steps; k++) {
        const double time = (double)k * step;
        check(&plant, "get outputs", get_reals(&plant, plant_outputs, MEASURED, measured));
        check(&controller, "set inputs", set_reals(&controller, controller_inputs, MEASURED, measured));
        check(&controller, "get torques", get_reals(&controller, torques_out, 2, torques));
        check(&plant, "set torques", set_reals(&plant, torques_in, 2, torques));
        if (k == save_at) {
            round_trip_state(&plant);
            round_trip_state(&controller);
        }
        if (k == steps) break;
        check(&plant, "doStep", do_step(&plant, time, step));
        check(&controller, "doStep", do_step(&controller, time, step));
    }
    printf("t = %g s: x = %.6f y = %.6f z = %.6f tau_q = %.6f tau_r = %.6f\n", (double)steps * step, measured[0],
           measured[1], measured[2], torques[0], torques[1]);
    /* A refused value: Error with a message, and the FMU frees cleanly afterwards. */
    if (set_reals(&plant, torques_in, 1, &refused) != 3) {
        fprintf(stderr, "a NaN torque was not refused\n");
        return 4;
    }
    close_fmu(&plant);
    close_fmu(&controller);
    return 0;
}
