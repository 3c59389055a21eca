/* The worker: one FMU instance in a process of its own. It loads the FMU's binary and makes the
 * FMI calls the isolation proxy (proxy.c) sends, one request at a time (protocol.h says the
 * format), until the instance is freed or the stream closes.
 *
 *   worker --fd N [--shared M] <binary>
 *                              the stream is file descriptor N (the proxy's socket pair); M, a
 *                              memfd the messages go through (protocol.h), the stream then
 *                              kept for what does not fit and to see the peer end
 *   worker --listen HOST:PORT --description FILE --resources-uri URI --resources-path PATH
 *          [--token-file FILE] <binary>
 *                              a served FMU (orchestrate serve): the streams are TCP
 *                              connections, one master at a time (listen.h)
 *   worker --exports <binary> NAME...
 *                              print the NAMEs the binary does not export, one a line, and end
 *                              (orchestrate check's binary exports check of an isolated FMU:
 *                              the checker itself never loads the binary)
 *
 * A crash, exit() or abort() of the FMU ends this process only: the proxy sees the stream
 * close and names what happened. The worker ignores SIGINT (the master, not the worker,
 * decides when a run stops) and, on Linux, dies with the master.
 * Messages the FMU logs travel with the reply to the master's logger; what it prints goes to
 * this process's stdout / stderr, which the proxy points at the component's log file. */
#define _GNU_SOURCE
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#ifdef _WIN32
#include <winsock2.h>
#include <windows.h>
#else
#include <dlfcn.h>
#ifdef __linux__
#include <sys/prctl.h>
#endif
#endif

#include "protocol.h"

typedef void *Instance;
typedef int Status;
typedef unsigned int ValueReference;

/* fmi2CallbackFunctions */
typedef struct {
    void (*logger)(void *, const char *, Status, const char *, const char *, ...);
    void *(*allocate)(size_t, size_t);
    void (*release)(void *);
    void *step_finished;
    void *environment;
} Fmi2Callbacks;

static void *library;
static int fmi3;
static Instance instance;
static Buffer logs;
static uint32_t log_count;
static Fmi2Callbacks callbacks;
/* a served FMU's own resources, in place of the master's (which are on another machine) */
static const char *served_resources_uri, *served_resources_path;

static void *function(const char *name) {
#ifdef _WIN32
    return (void *)GetProcAddress((HMODULE)library, name);
#else
    return dlsym(library, name);
#endif
}

/* The FMU's function ``suffix`` (a text that lives as long as the program) of its FMI version
 * ("DoStep": fmi2DoStep or fmi3DoStep), looked up once: a lookup by name (snprintf, dlsym)
 * costs more than many an FMU's call. */
static void *fmi(const char *suffix) {
    static struct { const char *suffix; int fmi3; void *found; } known[48];
    static int nknown;
    for (int i = 0; i < nknown; i++)
        if (known[i].suffix == suffix && known[i].fmi3 == fmi3) return known[i].found;
    char name[96];
    snprintf(name, sizeof name, "%s%s", fmi3 ? "fmi3" : "fmi2", suffix);
    void *found = function(name);
    if (nknown < (int)(sizeof known / sizeof *known)) {
        known[nknown].suffix = suffix;
        known[nknown].fmi3 = fmi3;
        known[nknown++].found = found;
    }
    return found;
}

static void keep_log(Status status, const char *category, const char *message) {
    put_i32(&logs, status);
    put_text(&logs, category);
    put_text(&logs, message);
    log_count++;
}

static void fmi2_logger(void *environment, const char *name, Status status, const char *category,
                        const char *format, ...) {
    (void)environment; (void)name;
    char stack[1024];
    va_list args;
    va_start(args, format);
    int n = vsnprintf(stack, sizeof stack, format, args);
    va_end(args);
    if (n >= (int)sizeof stack) {
        char *whole = malloc((size_t)n + 1);
        if (whole) {
            va_start(args, format);
            vsnprintf(whole, (size_t)n + 1, format, args);
            va_end(args);
            keep_log(status, category, whole);
            free(whole);
            return;
        }
    }
    keep_log(status, category, stack);
}

static void fmi3_logger(void *environment, Status status, const char *category, const char *message) {
    (void)environment;
    keep_log(status, category, message);
}

static const char *SIMPLE_NAMES[SIMPLE_COUNT] = {"EnterInitializationMode", "ExitInitializationMode", "Terminate",
                                                  "Reset", "EnterEventMode", "EnterContinuousTimeMode"};

typedef Status Fmi2Access(Instance, const ValueReference *, size_t, void *);
typedef Status Fmi3Access(Instance, const ValueReference *, size_t, void *, size_t);

/* fmi<version><verb><type>: ``set`` 0 Get, 1 Set */
static void *accessor(int set, uint32_t kind) {
    static char suffixes[2][2][KIND_COUNT][32];
    if (kind >= KIND_COUNT || !KIND_NAMES[fmi3][kind]) return NULL;
    char *suffix = suffixes[fmi3][set][kind];
    if (!suffix[0]) snprintf(suffix, sizeof suffixes[0][0][0], "%s%s", set ? "Set" : "Get", KIND_NAMES[fmi3][kind]);
    return fmi(suffix);
}

static Status missing(const char *what) {
    char text[160];
    snprintf(text, sizeof text, "the FMU's binary has no %s%s", fmi3 ? "fmi3" : "fmi2", what);
    keep_log(3, "logStatusError", text);
    return 3;
}

/* An FMU that runs Python (pythonfmu's) takes the interpreter's lock around each call with
 * PyGILState_Ensure / Release: in a thread without a Python thread state of its own, as this
 * one, each pair makes and destroys one, its frame stack mapped and unmapped (a dozen system
 * calls per FMI call). One kept for good makes each pair a lock taken and given back, as in a
 * Python host. */
static void keep_python_thread_state(void) {
#ifndef _WIN32
    static int kept;
    int (*initialized)(void) = (int (*)(void))dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    int (*ensure)(void) = (int (*)(void))dlsym(RTLD_DEFAULT, "PyGILState_Ensure");
    void *(*save)(void) = (void *(*)(void))dlsym(RTLD_DEFAULT, "PyEval_SaveThread");
    if (kept || !initialized || !ensure || !save || !initialized()) return;
    ensure();
    save();
    kept = 1;
#endif
}

#ifdef _WIN32
/* A location the master (a Linux process) gave, as the Windows FMU under Wine needs it: a
 * Unix path is on Wine's Z: drive. ``uri``: a file:// URI (FMI 2.0's resourceLocation), else
 * a path (FMI 3.0's resourcePath). The result lives until the next call. */
static const char *on_wine_drive(const char *location, int uri) {
    static char converted[4096];
    if (!location) return NULL;
    const char *path = location;
    if (uri && !strncmp(location, "file://", 7)) path = location + 7;
    if (path[0] != '/') return location; /* a drive letter already, or not a local path */
    if (uri) {
        snprintf(converted, sizeof converted, "file:///Z:%s", path);
        return converted;
    }
    snprintf(converted, sizeof converted, "Z:%s", path);
    for (char *c = converted; *c; c++)
        if (*c == '/') *c = '\\';
    return converted;
}
#else
static const char *on_wine_drive(const char *location, int uri) { (void)uri; return location; }
#endif

/* A Model Exchange call (protocol.h's second table), as serve's. */
static Status serve_model_exchange(uint32_t op, Buffer *in, Buffer *out) {
    switch (op) {
    case OP_INSTANTIATE3_ME: {
        const char *name = take_text(in), *token = take_text(in), *resources = take_text(in);
        int32_t visible = take_i32(in), logging = take_i32(in);
        fmi3 = 1;
        typedef Instance Instantiate3(const char *, const char *, const char *, _Bool, _Bool, void *,
                                      void (*)(void *, Status, const char *, const char *));
        Instantiate3 *instantiate = (Instantiate3 *)function("fmi3InstantiateModelExchange");
        if (!instantiate) return missing("InstantiateModelExchange");
        if (served_resources_path) resources = served_resources_path;
        instance = instantiate(name, token, on_wine_drive(resources, 0), visible != 0, logging != 0, NULL, fmi3_logger);
        keep_python_thread_state();
        return instance ? 0 : 3;
    }
    case OP_SET_TIME: {
        double time = take_f64(in);
        Status (*set)(Instance, double) = (Status (*)(Instance, double))fmi("SetTime");
        return set ? set(instance, time) : missing("SetTime");
    }
    case OP_SET_STATES: {
        uint64_t n = take_u64(in);
        const double *states = take(in, n * sizeof(double));
        Status (*set)(Instance, const double *, size_t) = (Status (*)(Instance, const double *, size_t))fmi(
            "SetContinuousStates");
        if (!set) return missing("SetContinuousStates");
        return states || !n ? set(instance, states, n) : 3;
    }
    case OP_ME_GET: {
        static const char *names[2][ME_GET_COUNT] = {
            {"GetDerivatives", "GetEventIndicators", "GetContinuousStates", "GetNominalsOfContinuousStates"},
            {"GetContinuousStateDerivatives", "GetEventIndicators", "GetContinuousStates",
             "GetNominalsOfContinuousStates"}};
        uint32_t which = take_u32(in);
        uint64_t n = take_u64(in);
        if (which >= ME_GET_COUNT || in->short_read) return 3;
        Status (*get)(Instance, double *, size_t) = (Status (*)(Instance, double *, size_t))fmi(names[fmi3][which]);
        if (!get) return missing(names[fmi3][which]);
        double *values = calloc(n ? n : 1, sizeof *values);
        Status status = values ? get(instance, values, n) : 3;
        put_i32(out, status);
        put(out, values, status <= 1 ? n * sizeof *values : 0);
        free(values);
        return -1000 - status;
    }
    case OP_UPDATE_DISCRETE: {
        Fmi2EventInfo info = {0};
        Status status;
        if (fmi3) {
            _Bool flags[5] = {0};
            Status (*update)(Instance, _Bool *, _Bool *, _Bool *, _Bool *, _Bool *, double *) =
                (Status (*)(Instance, _Bool *, _Bool *, _Bool *, _Bool *, _Bool *, double *))fmi("UpdateDiscreteStates");
            status = update ? update(instance, &flags[0], &flags[1], &flags[2], &flags[3], &flags[4], &info.next)
                            : missing("UpdateDiscreteStates");
            info.needed = flags[0], info.terminate = flags[1], info.nominals_changed = flags[2];
            info.values_changed = flags[3], info.next_defined = flags[4];
        } else {
            Status (*update)(Instance, Fmi2EventInfo *) = (Status (*)(Instance, Fmi2EventInfo *))fmi("NewDiscreteStates");
            status = update ? update(instance, &info) : missing("NewDiscreteStates");
        }
        put_i32(out, status);
        put_i32(out, info.needed);
        put_i32(out, info.terminate);
        put_i32(out, info.nominals_changed);
        put_i32(out, info.values_changed);
        put_i32(out, info.next_defined);
        put_f64(out, info.next);
        return -1000 - status;
    }
    case OP_COMPLETED_STEP: {
        int32_t no_set_prior = take_i32(in);
        int enter = 0, terminate = 0;
        Status status;
        if (fmi3) {
            _Bool enter3 = 0, terminate3 = 0;
            Status (*completed)(Instance, _Bool, _Bool *, _Bool *) =
                (Status (*)(Instance, _Bool, _Bool *, _Bool *))fmi("CompletedIntegratorStep");
            status = completed ? completed(instance, no_set_prior != 0, &enter3, &terminate3)
                               : missing("CompletedIntegratorStep");
            enter = enter3, terminate = terminate3;
        } else {
            Status (*completed)(Instance, int, int *, int *) =
                (Status (*)(Instance, int, int *, int *))fmi("CompletedIntegratorStep");
            status = completed ? completed(instance, no_set_prior, &enter, &terminate) : missing("CompletedIntegratorStep");
        }
        put_i32(out, status);
        put_i32(out, enter);
        put_i32(out, terminate);
        return -1000 - status;
    }
    case OP_ME_COUNT: {
        static const char *names[2] = {"GetNumberOfContinuousStates", "GetNumberOfEventIndicators"};
        uint32_t which = take_u32(in);
        if (which > 1) return 3;
        Status (*count)(Instance, size_t *) = (Status (*)(Instance, size_t *))fmi(names[which]);
        size_t n = 0;
        Status status = count ? count(instance, &n) : missing(names[which]);
        put_i32(out, status);
        put_u64(out, n);
        return -1000 - status;
    }
    default:
        keep_log(3, "logStatusError", "the isolation worker got a call it does not know");
        return 3;
    }
}

/* One call of a request: its arguments from ``in``, its status and results to ``out``. */
static Status serve(uint32_t op, Buffer *in, Buffer *out, int *freed) {
    switch (op) {
    case OP_INSTANTIATE2: {
        const char *name = take_text(in);
        int32_t type = take_i32(in);
        const char *guid = take_text(in), *resources = take_text(in);
        int32_t visible = take_i32(in), logging = take_i32(in);
        fmi3 = 0;
        Instance (*instantiate)(const char *, int, const char *, const char *, const Fmi2Callbacks *, int, int) =
            (Instance (*)(const char *, int, const char *, const char *, const Fmi2Callbacks *, int, int))
                function("fmi2Instantiate");
        if (!instantiate) return missing("Instantiate");
        callbacks.logger = fmi2_logger;
        callbacks.allocate = calloc;
        callbacks.release = free;
        if (served_resources_uri) resources = served_resources_uri;
        instance = instantiate(name, type, guid, on_wine_drive(resources, 1), &callbacks, visible, logging);
        keep_python_thread_state();
        return instance ? 0 : 3;
    }
    case OP_INSTANTIATE3: {
        const char *name = take_text(in), *token = take_text(in), *resources = take_text(in);
        int32_t visible = take_i32(in), logging = take_i32(in);
        fmi3 = 1;
        typedef Instance Instantiate3(const char *, const char *, const char *, _Bool, _Bool, _Bool, _Bool,
                                      const ValueReference *, size_t, void *,
                                      void (*)(void *, Status, const char *, const char *), void *);
        Instantiate3 *instantiate = (Instantiate3 *)function("fmi3InstantiateCoSimulation");
        if (!instantiate) return missing("InstantiateCoSimulation");
        if (served_resources_path) resources = served_resources_path;
        instance = instantiate(name, token, on_wine_drive(resources, 0), visible != 0, logging != 0, 0, 0, NULL, 0, NULL,
                               fmi3_logger, NULL);
        keep_python_thread_state();
        return instance ? 0 : 3;
    }
    case OP_FREE: {
        void (*release)(Instance) = (void (*)(Instance))fmi("FreeInstance");
        if (release && instance) release(instance);
        instance = NULL;
        *freed = 1;
        return 0;
    }
    case OP_SIMPLE: {
        uint32_t which = take_u32(in);
        if (which >= SIMPLE_COUNT) return 3;
        Status (*call)(Instance) = (Status (*)(Instance))fmi(SIMPLE_NAMES[which]);
        return call ? call(instance) : missing(SIMPLE_NAMES[which]);
    }
    case OP_EXPERIMENT: {
        int32_t tolerance_defined = take_i32(in);
        double tolerance = take_f64(in), start = take_f64(in);
        int32_t stop_defined = take_i32(in);
        double stop = take_f64(in);
        if (fmi3) {
            Status (*enter)(Instance, _Bool, double, double, _Bool, double) =
                (Status (*)(Instance, _Bool, double, double, _Bool, double))fmi("EnterInitializationMode");
            return enter ? enter(instance, tolerance_defined != 0, tolerance, start, stop_defined != 0, stop)
                         : missing("EnterInitializationMode");
        }
        Status (*setup)(Instance, int, double, double, int, double) =
            (Status (*)(Instance, int, double, double, int, double))fmi("SetupExperiment");
        return setup ? setup(instance, tolerance_defined, tolerance, start, stop_defined, stop)
                     : missing("SetupExperiment");
    }
    case OP_GET:
    case OP_SET: {
        uint32_t kind = take_u32(in);
        uint64_t nvr = take_u64(in);
        const ValueReference *vr = take(in, nvr * sizeof(ValueReference));
        uint64_t nvalues = take_u64(in);
        void *call = accessor(op == OP_SET, kind);
        if (in->short_read || !call) return call ? 3 : missing(op == OP_GET ? "Get (of this type)" : "Set (of this type)");
        size_t size = KIND_SIZE[kind];
        void *values = NULL;
        const char **texts = NULL;
        if (op == OP_SET && kind == KIND_STRING) {
            texts = calloc(nvalues ? nvalues : 1, sizeof *texts);
            for (uint64_t i = 0; i < nvalues; i++) texts[i] = take_text(in);
            values = texts;
        } else if (op == OP_SET) {
            values = (void *)take(in, nvalues * size);
        } else {
            values = calloc(nvalues ? nvalues : 1, size);
        }
        Status status = fmi3 ? ((Fmi3Access *)call)(instance, vr, nvr, values, nvalues)
                             : ((Fmi2Access *)call)(instance, vr, nvr, values);
        if (op == OP_GET) {
            put_i32(out, status);
            put_values(out, kind, values, status <= 1 ? nvalues : 0);
            free(values);
            return -1000 - status; /* the status is written */
        }
        free(texts);
        return status;
    }
    case OP_DO_STEP: {
        double time = take_f64(in), step = take_f64(in);
        int32_t no_set_prior = take_i32(in);
        if (fmi3) {
            _Bool event = 0, terminate = 0, early = 0;
            double last = 0;
            Status (*do_step)(Instance, double, double, _Bool, _Bool *, _Bool *, _Bool *, double *) =
                (Status (*)(Instance, double, double, _Bool, _Bool *, _Bool *, _Bool *, double *))fmi("DoStep");
            Status status = do_step ? do_step(instance, time, step, no_set_prior != 0, &event, &terminate, &early, &last)
                                    : missing("DoStep");
            put_i32(out, status);
            put_i32(out, event);
            put_i32(out, terminate);
            put_i32(out, early);
            put_f64(out, last);
            return -1000 - status;
        }
        Status (*do_step)(Instance, double, double, int) = (Status (*)(Instance, double, double, int))fmi("DoStep");
        return do_step ? do_step(instance, time, step, no_set_prior) : missing("DoStep");
    }
    case OP_GET_STATE: {
        void *state = (void *)(uintptr_t)take_u64(in);
        Status (*get)(Instance, void **) = (Status (*)(Instance, void **))fmi(fmi3 ? "GetFMUState" : "GetFMUstate");
        Status status = get ? get(instance, &state) : missing("GetFMUstate");
        put_i32(out, status);
        put_u64(out, (uint64_t)(uintptr_t)state);
        return -1000 - status;
    }
    case OP_SET_STATE:
    case OP_FREE_STATE: {
        void *state = (void *)(uintptr_t)take_u64(in);
        if (op == OP_SET_STATE) {
            Status (*set)(Instance, void *) = (Status (*)(Instance, void *))fmi(fmi3 ? "SetFMUState" : "SetFMUstate");
            return set ? set(instance, state) : missing("SetFMUstate");
        }
        Status (*release)(Instance, void **) = (Status (*)(Instance, void **))fmi(fmi3 ? "FreeFMUState" : "FreeFMUstate");
        return release ? release(instance, &state) : missing("FreeFMUstate");
    }
    case OP_SERIALIZE: {
        void *state = (void *)(uintptr_t)take_u64(in);
        Status (*size_of)(Instance, void *, size_t *) =
            (Status (*)(Instance, void *, size_t *))fmi(fmi3 ? "SerializedFMUStateSize" : "SerializedFMUstateSize");
        Status (*serialize)(Instance, void *, unsigned char *, size_t) =
            (Status (*)(Instance, void *, unsigned char *, size_t))fmi(fmi3 ? "SerializeFMUState" : "SerializeFMUstate");
        if (!size_of || !serialize) return missing("SerializeFMUstate");
        size_t n = 0;
        Status status = size_of(instance, state, &n);
        unsigned char *bytes = NULL;
        if (status <= 1) {
            bytes = malloc(n ? n : 1);
            status = bytes ? serialize(instance, state, bytes, n) : 3;
        }
        put_i32(out, status);
        put_u64(out, status <= 1 ? n : 0);
        if (status <= 1) put(out, bytes, n);
        free(bytes);
        return -1000 - status;
    }
    case OP_DESERIALIZE: {
        uint64_t n = take_u64(in);
        const unsigned char *bytes = take(in, n);
        Status (*deserialize)(Instance, const unsigned char *, size_t, void **) =
            (Status (*)(Instance, const unsigned char *, size_t, void **))fmi(fmi3 ? "DeserializeFMUState"
                                                                                 : "DeSerializeFMUstate");
        void *state = NULL;
        Status status = deserialize && bytes ? deserialize(instance, bytes, n, &state) : missing("DeSerializeFMUstate");
        put_i32(out, status);
        put_u64(out, (uint64_t)(uintptr_t)state);
        return -1000 - status;
    }
    case OP_STATUS: {
        static const char *names[] = {"GetStatus", "GetRealStatus", "GetIntegerStatus", "GetBooleanStatus",
                                      "GetStringStatus"};
        uint32_t type = take_u32(in);
        int32_t which = take_i32(in);
        if (type > STATUS_STRING) return 3;
        void *call = fmi(names[type]);
        if (!call) return missing(names[type]);
        Status status;
        if (type == STATUS_REAL) {
            double value = 0;
            status = ((Status (*)(Instance, int, double *))call)(instance, which, &value);
            put_i32(out, status);
            put_f64(out, value);
        } else if (type == STATUS_STRING) {
            const char *value = NULL;
            status = ((Status (*)(Instance, int, const char **))call)(instance, which, &value);
            put_i32(out, status);
            put_text(out, value);
        } else {
            int value = 0;
            status = ((Status (*)(Instance, int, int *))call)(instance, which, &value);
            put_i32(out, status);
            put_i32(out, value);
        }
        return -1000 - status;
    }
    case OP_DEBUG_LOGGING: {
        int32_t on = take_i32(in);
        uint64_t n = take_u64(in);
        const char **categories = calloc(n ? n : 1, sizeof *categories);
        for (uint64_t i = 0; i < n && categories; i++) categories[i] = take_text(in);
        void *call = fmi("SetDebugLogging");
        Status status = !call ? missing("SetDebugLogging")
                        : fmi3 ? ((Status (*)(Instance, _Bool, size_t, const char **))call)(instance, on != 0, n, categories)
                               : ((Status (*)(Instance, int, size_t, const char **))call)(instance, on, n, categories);
        free(categories);
        return status;
    }
    case OP_CANCEL: {
        Status (*cancel)(Instance) = (Status (*)(Instance))fmi("CancelStep");
        return cancel ? cancel(instance) : missing("CancelStep");
    }
    default:
        return serve_model_exchange(op, in, out);
    }
}


/* Which call of the request is made now, in the shared region (protocol.h's Lane.making). */
static void note_making(Channel *channel, uint32_t call) {
#ifdef CHANNEL_SHARED
    if (channel->shared) __atomic_store_n(&channel->out->making, call, __ATOMIC_RELEASE);
#else
    (void)channel; (void)call;
#endif
}

/* Before a doStep asked right after gets (values the master records, deferred to the doStep),
 * and before the gets asked right after a doStep (the values the master got after the last):
 * the reply so far into the lane's body, so that the proxy has those values, and the doStep's
 * reply, even if the doStep or such a get crashes or hangs (protocol.h's Lane.checkpoint). */
static void checkpoint(Channel *channel, uint32_t done, const Buffer *replies) {
#ifdef CHANNEL_SHARED
    if (!channel->shared) return;
    size_t size = 8 + logs.size + replies->size;
    uint32_t at = ON_STREAM;
    if (size <= channel->shared->capacity) {
        unsigned char *body = channel->out_body;
        memcpy(body, &log_count, 4);
        if (logs.size) memcpy(body + 4, logs.data, logs.size);
        memcpy(body + 4 + logs.size, &done, 4);
        if (replies->size) memcpy(body + 8 + logs.size, replies->data, replies->size);
        at = (uint32_t)size;
    }
    __atomic_store_n(&channel->out->checkpoint, at, __ATOMIC_RELEASE);
#else
    (void)channel; (void)done; (void)replies;
#endif
}

#ifdef CHANNEL_SHARED
/* ---- the relay (relay.h): blocks of points run here, values passed to the other workers ---- */
#include "relay.h"

static struct {
    RelayPlan plan;
    void *region;
    size_t size;
    int place;         /* this FMU's place in the stepping order */
    int ring;          /* the reply just sent ends a block: ring the master's doorbell */
} relay;

/* A descriptor the proxy sent (SCM_RIGHTS) on the stream, or -1. */
static int receive_descriptor(int socket) {
    char byte;
    struct iovec part = {&byte, 1};
    union { struct cmsghdr header; char room[CMSG_SPACE(sizeof(int))]; } control;
    struct msghdr message = {0};
    message.msg_iov = &part;
    message.msg_iovlen = 1;
    message.msg_control = control.room;
    message.msg_controllen = sizeof control.room;
    ssize_t got;
    do got = recvmsg(socket, &message, MSG_CMSG_CLOEXEC); while (got < 0 && errno == EINTR);
    struct cmsghdr *header = got == 1 ? CMSG_FIRSTHDR(&message) : NULL;
    if (!header || header->cmsg_level != SOL_SOCKET || header->cmsg_type != SCM_RIGHTS) return -1;
    int fd;
    memcpy(&fd, CMSG_DATA(header), sizeof fd);
    return fd;
}

static void relay_forget(void) {
    if (relay.region) munmap(relay.region, relay.size);
    relay_plan_free(&relay.plan);
    relay.region = NULL;
}

/* RELAY_PLAN: the region (its descriptor on the stream), the plan in it, and this FMU's place. */
static Status relay_take_plan(Buffer *in, Channel *channel) {
    uint32_t me = take_u32(in);
    uint64_t at = take_u64(in), n = take_u64(in);
    int fd = receive_descriptor(channel->fd);
    relay_forget();
    struct stat about;
    void *region = MAP_FAILED;
    if (!in->short_read && fd >= 0 && !fstat(fd, &about) && at + n >= at && at + n <= (uint64_t)about.st_size)
        region = mmap(NULL, (size_t)about.st_size, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
    if (fd >= 0) close(fd);
    if (region == MAP_FAILED) {
        keep_log(3, "logStatusError", "the relay's region cannot be mapped");
        return 3;
    }
    relay.region = region;
    relay.size = (size_t)about.st_size;
    Buffer plan = {(unsigned char *)region + at, (size_t)n, (size_t)n, 0, 0};
    if (!relay_plan_decode(&plan, &relay.plan) || me >= (uint32_t)relay.plan.fmus || relay.plan.size > at) {
        relay_forget();
        keep_log(3, "logStatusError", "the relay's plan is not usable");
        return 3;
    }
    relay.plan.me = (int)me;
    relay.place = 0;
    while (relay.place < relay.plan.step_count && relay.plan.stepping_fmus[relay.place] != relay.plan.me) relay.place++;
    return 0;
}

typedef struct {       /* what a wait for another worker watches */
    const RelayWorker *other;
    Channel *channel;
    long long looked;
} Watch;

/* 1: the other worker stopped; 2: the master is gone (looked at every millisecond) */
static int gave_up(void *argument) {
    Watch *watch = argument;
    if (__atomic_load_n(&watch->other->stopped, __ATOMIC_ACQUIRE)) return 1;
    long long now = relay_now_ns();
    if (now - watch->looked < LIVENESS_NS) return 0;
    watch->looked = now;
    return peer_gone(watch->channel) ? 2 : 0;
}

/* What the FMU logged in this block so far, into the lane's body as a checkpoint (protocol.h's
 * Lane.checkpoint: what the proxy forwards of a worker that crashes before its reply); made
 * before a call only where something was logged since the last. */
static uint32_t relay_logged;
static void relay_checkpoint_logs(Channel *channel) {
    if (log_count == relay_logged) return;
    relay_logged = log_count;
    Buffer none = {0};
    checkpoint(channel, 0, &none);
}

static void relay_note(RelayWorker *self, Channel *channel, uint32_t call, int port, int phase, int at,
                       int64_t k) {
    relay_checkpoint_logs(channel);
    self->kind = port >= 0 ? (uint32_t)relay.plan.ports[port].kind : 0;
    self->port = port;
    self->phase = phase;
    self->at = at;
    self->k = k;
    self->since_ns = relay_now_ns();
    __atomic_store_n(&self->call, call + 1, __ATOMIC_RELEASE);
}

/* A get (set 0) or set (1) of one of this FMU's ports, noted as the kernel's phase and place. */
static Status relay_access(RelayWorker *self, Channel *channel, int set, int port, int phase, int at,
                           int64_t k) {
    RelayPort *p = &relay.plan.ports[port];
    void *call = accessor(set, (uint32_t)p->kind);
    relay_note(self, channel, set ? SET : GET, port, phase, at, k);
    Status status = !call ? missing(set ? "Set (of this type)" : "Get (of this type)")
                  : fmi3 ? ((Fmi3Access *)call)(instance, p->vr, p->size, p->values, p->size)
                         : ((Fmi2Access *)call)(instance, p->vr, p->size, p->values);
    __atomic_store_n(&self->call, 0, __ATOMIC_RELEASE);
    return status;
}

/* This worker's block ends in a failure the kernel would name so: the others stop at its point. */
static int relay_failed(RelayWorker *self, int kind, int function, Status status, int port, int move, int64_t k,
                        int phase, int at) {
    self->failure_kind = kind;
    self->fmu = relay.plan.me;
    self->function = function;
    self->status = status;
    self->failure_port = port;
    self->move = move;
    self->failure_k = k;
    self->failure_phase = phase;
    self->failure_at = at;
    relay_stop_at(relay.region, k);
    return 0;
}

/* Wait for ``want`` in a slot's word that the worker ``other`` writes: 0 there, else given up. */
static int relay_await(uint32_t *word, uint32_t want, uint32_t *asleep, int other, Channel *channel) {
    Watch watch = {relay_worker(relay.region, other), channel, relay_now_ns()};
    long long spin = (long long)channel->shared->spin_us * 1000;
    return relay_wait(word, want, asleep, spin, LIVENESS_NS, gave_up, &watch);
}

/* The part of point stage ``s`` of point k that is this FMU's: its gets, the moves from them
 * (into its own ports, or into the slots of other FMUs, then posted), the values other FMUs
 * posted for it, its sets. 0: the block ends here (a failure noted, or another stopped). */
static int relay_stage(RelayWorker *self, int s, int64_t k, Channel *channel) {
    const RelayPlan *plan = &relay.plan;
    const RelayStage *stage = &plan->stages[plan->point_stages[s]];
    int me = plan->me;
    uint32_t seq = (uint32_t)(k + 1);
    for (int r = stage->first_read; r < stage->first_read + stage->read_count; r++) {
        int port = plan->reads[r];
        if (plan->ports[port].fmu != me) continue;
        Status status = relay_access(self, channel, 0, port, POINT_TRANSFER, s, k);
        if (status > 1) return relay_failed(self, FMI_STATUS, GET, status, port, 0, k, POINT_TRANSFER, s);
    }
    for (int m = stage->first_move; m < stage->first_move + stage->move_count; m++) {
        const RelayMove *move = &plan->moves[m];
        const RelayPort *source = &plan->ports[move->source_port], *target = &plan->ports[move->target_port];
        if (source->fmu != me) continue;
        void *into = target->values;
        size_t j = (size_t)move->target_index;
        if (move->slot >= 0) {
            RelaySlot *slot = relay_slot(relay.region, plan, move->slot);
            /* the slot free: its consumer took the last point's values */
            uint32_t written = __atomic_load_n(&slot->written, __ATOMIC_ACQUIRE);
            if (relay_await(&slot->taken, written, &slot->producer_asleep, target->fmu, channel)) return 0;
            into = relay_cells(relay.region, plan, move->slot) + 8 * (size_t)move->cell;
            j = 0;
        }
        if (!move_element(source->kind, source->values, (size_t)move->source_index, target->kind, into, j, move->a,
                          move->b)) {
            size_t size = KIND_SIZE[source->kind];
            memcpy(self->moved, source->values + size * (size_t)move->source_index, size);
            return relay_failed(self, MOVED_VALUE_NOT_FINITE, 0, 0, 0, m, k, POINT_TRANSFER, s);
        }
    }
    for (int slot = 0; slot < plan->slot_count; slot++) {
        const RelaySlotPlace *place = &plan->slots[slot];
        if (place->stage_position != s) continue;
        RelaySlot *shared = relay_slot(relay.region, plan, slot);
        if (place->source == me) {
            relay_post(&shared->written, seq, &shared->consumer_asleep);
        } else if (place->target == me) {
            if (relay_await(&shared->written, seq, &shared->consumer_asleep, place->source, channel)) return 0;
            const unsigned char *cells = relay_cells(relay.region, plan, slot);
            for (int m = stage->first_move; m < stage->first_move + stage->move_count; m++) {
                const RelayMove *move = &plan->moves[m];
                if (move->slot != slot) continue;
                RelayPort *target = &plan->ports[move->target_port];
                size_t size = KIND_SIZE[target->kind];
                memcpy(target->values + size * (size_t)move->target_index, cells + 8 * (size_t)move->cell, size);
            }
            relay_post(&shared->taken, seq, &shared->producer_asleep);
        }
    }
    for (int w = stage->first_write; w < stage->first_write + stage->write_count; w++) {
        int port = plan->writes[w];
        if (plan->ports[port].fmu != me) continue;
        Status status = relay_access(self, channel, 1, port, POINT_TRANSFER, s, k);
        if (status > 1) return relay_failed(self, FMI_STATUS, SET, status, port, 0, k, POINT_TRANSFER, s);
    }
    return 1;
}

/* Point k's recorded gets of this FMU into its row area, the row counted, then its values
 * must go into a row (as the kernel's record and recorded_values_finite). */
static int relay_record(RelayWorker *self, int64_t k, Channel *channel) {
    const RelayPlan *plan = &relay.plan;
    int me = plan->me;
    unsigned char *row = relay_row(relay.region, plan, me, self->rows);
    for (int r = 0; r < plan->recorded_count; r++) {
        int port = plan->recorded[r];
        const RelayPort *p = &plan->ports[port];
        if (p->fmu != me) continue;
        Status status = relay_access(self, channel, 0, port, RECORDING, 0, k);
        if (status > 1) return relay_failed(self, FMI_STATUS, GET, status, port, 0, k, RECORDING, 0);
        memcpy(row + plan->recorded_offsets[r], p->values, p->size * KIND_SIZE[p->kind]);
    }
    __atomic_store_n(&self->rows, self->rows + 1, __ATOMIC_RELEASE);
    for (int r = 0; r < plan->recorded_count; r++) {
        int port = plan->recorded[r];
        const RelayPort *p = &plan->ports[port];
        if (p->fmu != me) continue;
        for (size_t i = 0; i < p->size; i++)
            if (recorded_element_refused(p->kind, p->values, i))
                return relay_failed(self, RECORDED_VALUE_NOT_FINITE, 0, 0, port, 0, k, RECORDED_FINITE, 0);
    }
    return 1;
}

/* Wait until every other worker has stepped from point k - 1 (relay.h); 0 if one stopped. */
static int relay_in_step(int64_t k, Channel *channel) {
    const RelayPlan *plan = &relay.plan;
    for (int f = 0; f < plan->fmus; f++) {
        if (f == plan->me) continue;
        const RelayWorker *other = relay_worker(relay.region, f);
        Watch watch = {other, channel, relay_now_ns()};
        long long start = relay_now_ns(), spin = (long long)channel->shared->spin_us * 1000;
        for (int round = 0; __atomic_load_n(&other->stepped, __ATOMIC_ACQUIRE) < k - 1; round++) {
            if (gave_up(&watch)) return __atomic_load_n(&other->stepped, __ATOMIC_ACQUIRE) >= k - 1;
            if (relay_now_ns() - start < spin) {
                sched_yield();
            } else {
                struct timespec pause = {0, 20000};
                nanosleep(&pause, NULL);
            }
        }
    }
    return 1;
}

static int relay_step(RelayWorker *self, double time, int64_t k, Channel *channel) {
    const RelayPlan *plan = &relay.plan;
    relay_note(self, channel, DO_STEP, -1, STEPPING, relay.place, k);
    Status status;
    _Bool terminate = 0;
    double last = time;
    if (fmi3) {
        _Bool event = 0, early = 0;
        Status (*do_step)(Instance, double, double, _Bool, _Bool *, _Bool *, _Bool *, double *) =
            (Status (*)(Instance, double, double, _Bool, _Bool *, _Bool *, _Bool *, double *))fmi("DoStep");
        status = do_step ? do_step(instance, time, plan->step_size, 1, &event, &terminate, &early, &last)
                         : missing("DoStep");
    } else {
        Status (*do_step)(Instance, double, double, int) = (Status (*)(Instance, double, double, int))fmi("DoStep");
        status = do_step ? do_step(instance, time, plan->step_size, 1) : missing("DoStep");
    }
    __atomic_store_n(&self->call, 0, __ATOMIC_RELEASE);
    if (status > 1 || terminate) { /* FMI 3: terminateSimulation ends the block as in the kernel */
        self->terminate = terminate;
        self->failure_reached = last;
        return relay_failed(self, FMI_STATUS, DO_STEP, status, -1, 0, k, STEPPING, relay.place);
    }
    __atomic_store_n(&self->stepped, k, __ATOMIC_RELEASE);
    return 1;
}

/* RELAY_RUN: points first .. last, as the kernel runs them, this FMU's calls only. */
static Status relay_run(Buffer *in, Channel *channel) {
    int64_t first = (int64_t)take_u64(in), last = (int64_t)take_u64(in);
    const RelayPlan *plan = &relay.plan;
    if (!relay.region || in->short_read) return 3;
    RelayWorker *self = relay_worker(relay.region, plan->me); /* the master made it ready for the block */
    RelayHeader *header = relay_header(relay.region);
    relay_logged = 0;
    __atomic_store_n(&channel->out->checkpoint, ON_STREAM, __ATOMIC_RELEASE); /* none yet */
    int64_t recording_points = 0;
    for (int64_t k = first; k <= last; k++) recording_points += point_is_recorded(k, plan->record_every, plan->steps);
    if (first < 0 || last > plan->steps || recording_points > plan->block_rows) return 3;
    int early = 0;
    for (int64_t k = first; k <= last; k++) {
        double time = plan->start_time + (double)k * plan->step_size;
        int going = 1;
        if (k > 0)
            for (int s = 0; s < plan->point_count && going; s++) going = relay_stage(self, s, k, channel);
        if (going && point_is_recorded(k, plan->record_every, plan->steps)) going = relay_record(self, k, channel);
        if (!going) { early = 1; break; }
        self->reached = k;
        if (k == plan->steps) break;
        if (__atomic_load_n(&header->interrupt, __ATOMIC_ACQUIRE)) relay_stop_at(relay.region, k);
        if (k >= __atomic_load_n(&header->stop_at, __ATOMIC_ACQUIRE)) {
            self->failure_kind = __atomic_load_n(&header->interrupt, __ATOMIC_ACQUIRE) ? INTERRUPTED : RELAY_STOPPED;
            self->failure_k = k;
            early = 1;
            break;
        }
        if (!relay_in_step(k, channel)) {
            self->failure_kind = RELAY_STOPPED;
            early = 1;
            break;
        }
        if (!relay_step(self, time, k, channel)) { early = 1; break; }
    }
    if (early) {
        if (self->failure_kind == NO_FAILURE) self->failure_kind = RELAY_STOPPED;
        relay_mark_stopped(relay.region, plan, plan->me);
    }
    relay.ring = 1;
    return 0;
}

/* After the reply to RELAY_RUN: the master, asleep on its doorbell, looks at the replies. */
static void relay_ring(void) {
    if (!relay.ring || !relay.region) return;
    relay.ring = 0;
    RelayHeader *header = relay_header(relay.region);
    __atomic_add_fetch(&header->doorbell, 1, __ATOMIC_SEQ_CST); /* workers may ring at once */
    if (__atomic_load_n(&header->master_asleep, __ATOMIC_SEQ_CST)) relay_wake(&header->doorbell);
}

static Status relay_serve(uint32_t op, Buffer *in, Channel *channel) {
    return op == OP_RELAY_PLAN ? relay_take_plan(in, channel) : relay_run(in, channel);
}
#endif

/* Answer requests until the instance is freed or the stream ends. */
static int serve_stream(Channel *channel) {
    Buffer in = {0}, out = {0}, replies = {0};
    for (;;) {
        if (channel_receive(channel, &in) != CHANNEL_OK) return instance ? 1 : 0;
        uint32_t count = take_u32(&in), done = 0, previous_op = 0;
        int freed = 0;
        buffer_clear(&logs);
        log_count = 0;
        buffer_clear(&replies);
        note_making(channel, 0);
        for (uint32_t i = 0; i < count; i++) {
            uint32_t op = take_u32(&in);
            if ((op == OP_DO_STEP && previous_op == OP_GET) || (op == OP_GET && previous_op == OP_DO_STEP))
                checkpoint(channel, done, &replies);
            note_making(channel, i + 1);
            previous_op = op;
            size_t mark = replies.size;
#ifdef CHANNEL_SHARED
            Status status = op == OP_RELAY_PLAN || op == OP_RELAY_RUN ? relay_serve(op, &in, channel)
                                                                      : serve(op, &in, &replies, &freed);
#else
            Status status = serve(op, &in, &replies, &freed);
#endif
            if (status <= -1000) { /* written with its results */
                status = -1000 - status;
            } else {
                replies.size = mark;
                put_i32(&replies, status);
            }
            done++;
            if (status >= 3 || freed) break;
        }
        buffer_clear(&out);
        put_u32(&out, log_count);
        put(&out, logs.data, logs.size);
        put_u32(&out, done);
        put(&out, replies.data, replies.size);
        if (channel_send(channel, &out) != CHANNEL_OK) return 1;
#ifdef CHANNEL_SHARED
        relay_ring();
#endif
        if (freed) return 0;
    }
}

/* Load the FMU's binary; false, with why on stderr, if it cannot be loaded. */
static int load(const char *binary) {
#ifndef _WIN32
    library = dlopen(binary, RTLD_NOW | RTLD_LOCAL);
    if (!library) fprintf(stderr, "cannot load %s: %s\n", binary, dlerror());
#else
    library = LoadLibraryA(binary);
    if (!library) fprintf(stderr, "cannot load %s: error %lu\n", binary, (unsigned long)GetLastError());
#endif
    return library != NULL;
}

#ifndef _WIN32
#include "listen.h"
#endif

#ifdef _WIN32
/* The stream as a TCP connection to host:port (a Windows worker under Wine cannot be handed a
 * Unix file descriptor). */
static int connect_to(const char *address, Channel *channel) {
    char host[256];
    const char *colon = strrchr(address, ':');
    if (!colon || colon - address >= (long)sizeof host) return -1;
    memcpy(host, address, (size_t)(colon - address));
    host[colon - address] = 0;
    WSADATA data;
    if (WSAStartup(MAKEWORD(2, 2), &data)) return -1;
    SOCKET s = socket(AF_INET, SOCK_STREAM, IPPROTO_TCP);
    if (s == INVALID_SOCKET) return -1;
    struct sockaddr_in to = {0};
    to.sin_family = AF_INET;
    to.sin_port = htons((unsigned short)atoi(colon + 1));
    to.sin_addr.s_addr = inet_addr(host);
    if (connect(s, (struct sockaddr *)&to, sizeof to)) return -1;
    BOOL on = TRUE;
    setsockopt(s, IPPROTO_TCP, TCP_NODELAY, (const char *)&on, sizeof on);
    channel->fd = s;
    return 0;
}
#endif

static int exports_main(int argc, char **argv) {
    if (!load(argv[2])) return UNLOADABLE;
    for (int i = 3; i < argc; i++)
        if (!function(argv[i])) printf("%s\n", argv[i]);
    return fflush(stdout) ? 1 : 0;
}

#ifdef CHANNEL_SHARED
/* The proxy's shared region (protocol.h), handed as descriptor ``fd``, as the channel's. */
static int share(Channel *channel, int fd) {
    struct stat about;
    if (fstat(fd, &about)) return -1;
    void *memory = mmap(NULL, (size_t)about.st_size, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
    close(fd);
    if (memory == MAP_FAILED) return -1;
    if ((size_t)about.st_size < shared_size(((SharedRegion *)memory)->capacity)) { errno = EINVAL; return -1; }
    channel_share(channel, memory, 1);
    return 0;
}
#endif

int main(int argc, char **argv) {
    Channel channel = {0};
    if (argc > 2 && !strcmp(argv[1], "--exports")) return exports_main(argc, argv);
#ifdef _WIN32
    if (argc != 4 || strcmp(argv[1], "--connect") != 0) {
        fprintf(stderr, "usage: %s --connect HOST:PORT <FMU binary>\n", argv[0]);
        return 2;
    }
    if (connect_to(argv[2], &channel)) {
        fprintf(stderr, "cannot connect to %s\n", argv[2]);
        return 2;
    }
    const char *binary = argv[3];
#else
    if (argc > 1 && !strcmp(argv[1], "--listen")) return listen_main(argc, argv);
    int shared = argc == 6 && !strcmp(argv[3], "--shared");
    if ((argc != 4 && !shared) || strcmp(argv[1], "--fd") != 0) {
        fprintf(stderr, "usage: %s --fd N [--shared M] <FMU binary>\n", argv[0]);
        return 2;
    }
    channel.fd = atoi(argv[2]);
#ifdef CHANNEL_SHARED
    if (shared && share(&channel, atoi(argv[4]))) {
        fprintf(stderr, "cannot map the shared region (descriptor %s): %s\n", argv[4], strerror(errno));
        return 2;
    }
#endif
    const char *binary = argv[argc - 1];
#endif
#ifndef _WIN32
    signal(SIGINT, SIG_IGN);
#ifdef __linux__
    prctl(PR_SET_PDEATHSIG, SIGKILL);
#endif
    if (getppid() == 1) return 1; /* the master is gone already */
#endif
    if (!load(binary)) return UNLOADABLE;
    return serve_stream(&channel);
}
