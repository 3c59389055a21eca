/* The Linux binary of a pythonfmu FMU, as orchestrate.fmi.pythonfmu_libpython builds it: the
 * FMI 2.0 entry points, forwarded to pythonfmu's own binary (REAL_LIBRARY, beside this one).
 *
 * pythonfmu's binary uses the Python C API without naming libpython: in a Python host the
 * symbols are in the process already, in any other host (C, JVM) its load fails ("undefined
 * symbol: _Py_NoneStruct"). This library's constructor, run when the host loads the FMU, looks
 * for the C API in the process; only where there is none it loads a libpython, globally, as
 * the interpreter's extension modules need it, the first of:
 *   1. $ORCHESTRATE_LIBPYTHON, when set: the user's choice, and then the only one tried (a
 *      choice that fails is reported, never replaced by another Python);
 *   2. PYTHON_LIBRARY, the absolute path of the building interpreter's libpython, recorded
 *      at build time: that interpreter has the packages the FMU's Python code imports, where
 *      another installation of the same version (a distribution's) may not;
 *   3. PYTHON_SONAME, found by the dynamic linker (LD_LIBRARY_PATH, its cache, the system's
 *      folders): the same Python version installed elsewhere, on another machine.
 * Then it loads pythonfmu's binary and resolves its FMI functions. So a Python host keeps
 * using its own interpreter, whichever it is; when none can be had, fmi2Instantiate says why
 * through the host's logger and returns NULL. */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#ifndef REAL_LIBRARY
#error "compile with -DREAL_LIBRARY=\"<modelIdentifier>.pythonfmu.so\""
#endif
#ifndef PYTHON_LIBRARY
#error "compile with -DPYTHON_LIBRARY=\"/path/to/libpython3.X.so.1.0\" -DPYTHON_SONAME=\"libpython3.X.so.1.0\""
#endif

/* name, return type, parameters, arguments, what to return when pythonfmu's binary is absent */
#define FORWARDED(X) \
    X(fmi2SetDebugLogging, fmi2Status, (fmi2Component c, fmi2Boolean on, size_t n, const fmi2String categories[]), (c, on, n, categories), fmi2Error) \
    X(fmi2SetupExperiment, fmi2Status, (fmi2Component c, fmi2Boolean defined, fmi2Real tolerance, fmi2Real start, fmi2Boolean stopDefined, fmi2Real stop), (c, defined, tolerance, start, stopDefined, stop), fmi2Error) \
    X(fmi2EnterInitializationMode, fmi2Status, (fmi2Component c), (c), fmi2Error) \
    X(fmi2ExitInitializationMode, fmi2Status, (fmi2Component c), (c), fmi2Error) \
    X(fmi2Terminate, fmi2Status, (fmi2Component c), (c), fmi2Error) \
    X(fmi2Reset, fmi2Status, (fmi2Component c), (c), fmi2Error) \
    X(fmi2GetReal, fmi2Status, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]), (c, vr, n, value), fmi2Error) \
    X(fmi2GetInteger, fmi2Status, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer value[]), (c, vr, n, value), fmi2Error) \
    X(fmi2GetBoolean, fmi2Status, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean value[]), (c, vr, n, value), fmi2Error) \
    X(fmi2GetString, fmi2Status, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String value[]), (c, vr, n, value), fmi2Error) \
    X(fmi2SetReal, fmi2Status, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]), (c, vr, n, value), fmi2Error) \
    X(fmi2SetInteger, fmi2Status, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer value[]), (c, vr, n, value), fmi2Error) \
    X(fmi2SetBoolean, fmi2Status, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean value[]), (c, vr, n, value), fmi2Error) \
    X(fmi2SetString, fmi2Status, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String value[]), (c, vr, n, value), fmi2Error) \
    X(fmi2GetFMUstate, fmi2Status, (fmi2Component c, fmi2FMUstate *state), (c, state), fmi2Error) \
    X(fmi2SetFMUstate, fmi2Status, (fmi2Component c, fmi2FMUstate state), (c, state), fmi2Error) \
    X(fmi2FreeFMUstate, fmi2Status, (fmi2Component c, fmi2FMUstate *state), (c, state), fmi2Error) \
    X(fmi2SerializedFMUstateSize, fmi2Status, (fmi2Component c, fmi2FMUstate state, size_t *size), (c, state, size), fmi2Error) \
    X(fmi2SerializeFMUstate, fmi2Status, (fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size), (c, state, bytes, size), fmi2Error) \
    X(fmi2DeSerializeFMUstate, fmi2Status, (fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state), (c, bytes, size, state), fmi2Error) \
    X(fmi2GetDirectionalDerivative, fmi2Status, (fmi2Component c, const fmi2ValueReference unknown[], size_t nUnknown, const fmi2ValueReference known[], size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[]), (c, unknown, nUnknown, known, nKnown, dvKnown, dvUnknown), fmi2Error) \
    X(fmi2SetRealInputDerivatives, fmi2Status, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[], const fmi2Real value[]), (c, vr, n, order, value), fmi2Error) \
    X(fmi2GetRealOutputDerivatives, fmi2Status, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[], fmi2Real value[]), (c, vr, n, order, value), fmi2Error) \
    X(fmi2DoStep, fmi2Status, (fmi2Component c, fmi2Real time, fmi2Real step, fmi2Boolean noSetPrior), (c, time, step, noSetPrior), fmi2Error) \
    X(fmi2CancelStep, fmi2Status, (fmi2Component c), (c), fmi2Error) \
    X(fmi2GetStatus, fmi2Status, (fmi2Component c, const fmi2StatusKind s, fmi2Status *value), (c, s, value), fmi2Error) \
    X(fmi2GetRealStatus, fmi2Status, (fmi2Component c, const fmi2StatusKind s, fmi2Real *value), (c, s, value), fmi2Error) \
    X(fmi2GetIntegerStatus, fmi2Status, (fmi2Component c, const fmi2StatusKind s, fmi2Integer *value), (c, s, value), fmi2Error) \
    X(fmi2GetBooleanStatus, fmi2Status, (fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value), (c, s, value), fmi2Error) \
    X(fmi2GetStringStatus, fmi2Status, (fmi2Component c, const fmi2StatusKind s, fmi2String *value), (c, s, value), fmi2Error)

static struct {
#define POINTER(name, type, parameters, arguments, absent) name##TYPE *name;
    FORWARDED(POINTER)
#undef POINTER
    fmi2InstantiateTYPE *fmi2Instantiate;
    fmi2FreeInstanceTYPE *fmi2FreeInstance;
} real;
static char failure[8192]; /* why pythonfmu's binary is not loaded; empty when it is */

static int own_folder(char *folder, size_t size)
{
    Dl_info info;
    if (!dladdr((void *)own_folder, &info) || !info.dli_fname) return 0;
    const char *slash = strrchr(info.dli_fname, '/');
    size_t length = slash ? (size_t)(slash - info.dli_fname) : 0;
    if (length + 1 > size) return 0;
    memcpy(folder, info.dli_fname, length);
    folder[length] = '\0';
    return 1;
}

__attribute__((constructor)) static void load_pythonfmu(void)
{
    char folder[4096], path[4200];
    /* a Python host's own interpreter, whichever it is; else the order of the comment above */
    const char *chosen = getenv("ORCHESTRATE_LIBPYTHON");
    if (!dlsym(RTLD_DEFAULT, "Py_IsInitialized")) {
        if (chosen && *chosen) {
            if (!dlopen(chosen, RTLD_NOW | RTLD_GLOBAL)) {
                snprintf(failure, sizeof failure, "the host is not a Python process, and the libpython "
                         "ORCHESTRATE_LIBPYTHON names cannot be loaded: %s", dlerror());
                return;
            }
        } else if (!dlopen(PYTHON_LIBRARY, RTLD_NOW | RTLD_GLOBAL) && !dlopen(PYTHON_SONAME, RTLD_NOW | RTLD_GLOBAL)) {
            snprintf(failure, sizeof failure, "the host is not a Python process, and the Python the FMU was "
                     "built with is not here (%s, %s): %s; set ORCHESTRATE_LIBPYTHON to the path of a "
                     "libpython of that version", PYTHON_LIBRARY, PYTHON_SONAME, dlerror());
            return;
        }
    }
    if (!own_folder(folder, sizeof folder)) {
        snprintf(failure, sizeof failure, "cannot find the folder of the FMU's binary");
        return;
    }
    snprintf(path, sizeof path, "%s/%s", folder, REAL_LIBRARY);
    /* kept loaded for the life of the process, as pythonfmu's binary cannot be unloaded anyway */
    void *library = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!library) {
        snprintf(failure, sizeof failure, "cannot load pythonfmu's binary: %s", dlerror());
        return;
    }
#define RESOLVE(name, type, parameters, arguments, absent) \
    if (!(real.name = (name##TYPE *)dlsym(library, #name))) { \
        snprintf(failure, sizeof failure, "%s exports no %s", path, #name); return; }
    FORWARDED(RESOLVE)
    RESOLVE(fmi2Instantiate, , , , )
    RESOLVE(fmi2FreeInstance, , , , )
#undef RESOLVE
}

FMI2_Export const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

FMI2_Export const char *fmi2GetVersion(void) { return fmi2Version; }

FMI2_Export fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                                          const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                                          fmi2Boolean loggingOn)
{
    if (failure[0] || !real.fmi2Instantiate) {
        if (functions && functions->logger)
            functions->logger(functions->componentEnvironment, name, fmi2Fatal, "logStatusFatal",
                              "fmi2Instantiate: %s", failure);
        return NULL;
    }
    return real.fmi2Instantiate(name, type, guid, resources, functions, visible, loggingOn);
}

FMI2_Export void fmi2FreeInstance(fmi2Component c)
{
    if (real.fmi2FreeInstance) real.fmi2FreeInstance(c);
}

#define DEFINE(name, type, parameters, arguments, absent) \
    FMI2_Export type name parameters { return real.name ? real.name arguments : absent; }
FORWARDED(DEFINE)
#undef DEFINE
