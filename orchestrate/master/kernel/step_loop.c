/* The fixed-step loop of orchestrate.master.simulate in C: it runs every coupling scheme whose
 * points are stages moved at the point and stages moved right before an FMU steps
 * (orchestrate/master/schemes: Scheme.point_stages, Scheme.stepping_order).
 *
 * Python prepares everything (orchestrate/master/kernel/__init__.py): it loads and instantiates the FMUs
 * with fmpy, applies parameters, initializes, resolves the plan, and hands this file the
 * FMUs' function pointers and component handles, the value-reference arrays and value
 * buffers of every port (the same ctypes arrays the Python loop uses), the moves with their
 * factor and offset, and a row buffer. This file only runs communication points, step for
 * step as master.simulate does, and on a failure says where (FMU, function, status, point,
 * variable): Python turns that into the same error message as its own loop gives, with the
 * same functions.
 *
 * Compiled with -ffp-contract=off: a * x + b must round twice, as in Python, so that both
 * loops give bit-identical results.
 *
 * A port holds values of one FMI type (its value kind, master.steps.VALUE_KINDS), got and set
 * with that type's functions: a Real move goes through a * x + b in double (a Float32 end
 * converts as Python's memoryview does: to and from the nearest float), an integer move is
 * exact through 64 bits, a Boolean move carries true or false.
 *
 * A String port's values are char pointers. What fmi2GetString / fmi3GetString hand back is
 * valid only until the next call into that FMU, so a get copies each text at once into the
 * port's own buffers (Port.owned, grown with realloc, freed by orchestrate_free_texts) and
 * points the values at them; a text that is a null pointer or not UTF-8 ends the block
 * (TEXT_REFUSED), as master.steps.text_getter does in Python. A String move copies the text
 * into the target port's buffer; a recorded text goes into the block's arena (Texts) and its
 * row cell holds its offset there, which Python turns into the text.
 *
 * Threads, two ways. Where the system falls into groups of FMUs that no connection joins
 * (a fleet's vehicles), each thread runs whole blocks of points for its groups
 * (orchestrate_run_groups): one System per thread, sharing the FMUs, the ports and the row
 * buffer (each writes its own columns), and the threads meet once a block, not once a point.
 * Otherwise, where nothing moves between the steps of a point (no inflows: every scheme but
 * gauss-seidel), the FMUs' doStep calls of a point are independent, and a pool of threads
 * (orchestrate_pool_start) may make them: each thread, the caller's included, steps a fixed
 * slice of the stepping order, and two barriers a point bracket the steps. Each FMU call gets
 * the same arguments either way, so the results are bit-identical; each failure says where in
 * a point it happened (Failure.phase, .at), so that the one the sequential loop meets first
 * is the one reported.
 *
 * Pacing (orchestrate/master/pacing.py says what it promises): with System.pace set, each
 * point first waits for its deadline on CLOCK_MONOTONIC (pace_point), with clock_nanosleep
 * to an absolute time, and notes its lateness in a preallocated array; a paced run is never
 * run by groups. */
#define _GNU_SOURCE /* memfd_create, the futex (the relay) */
#include <errno.h>
#include <pthread.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "../isolation/relay.h"

/* FMI 2: fmi2Get/SetReal, Integer, Boolean; fmi2DoStep */
typedef int (*Fmi2Values)(void *component, const unsigned *references, size_t size, void *values);
typedef int (*Fmi2DoStep)(void *component, double time, double step, int no_set_state_prior);
/* FMI 3: fmi3Get/Set of every numeric type and Boolean; fmi3DoStep */
typedef int (*Fmi3Values)(void *component, const unsigned *references, size_t size, void *values,
                          size_t value_count);
typedef int (*Fmi3DoStep)(void *component, double time, double step, bool no_set_state_prior,
                          bool *event_handling_needed, bool *terminate_simulation,
                          bool *early_return, double *last_successful_time);

enum { FMI_OK_OR_WARNING = 1 };        /* a status above this stops the run */


typedef union { Fmi2Values fmi2; Fmi3Values fmi3; } Values;
typedef union { Fmi2DoStep fmi2; Fmi3DoStep fmi3; } DoStep;

/* An isolated FMU's doStep in two halves (master/isolation/proxy.c): send, then the reply. */
typedef int (*StepBegin)(void *component, double time, double step, int no_set_state_prior);
typedef int (*StepEnd)(void *component, int *terminate, double *last_successful_time);
/* ... and a get deferred to its next doStep (orchestrate_proxy_get_later: DEFERRED, or the
 * status of a get made at once), and the deferred gets made at once (no doStep follows) */
typedef int (*GetLater)(void *component, unsigned kind, const unsigned *references, size_t size, void *values,
                        size_t value_count, int *status);
typedef void (*GetDeferredNow)(void *component);
enum { DEFERRED = -1, NOT_DEFERRED = -1000000 };

typedef struct {          /* master.Instance: the FMU's own doStep, FMI 2 or FMI 3 */
    void *component;
    DoStep do_step;
    int fmi3;
    long long do_step_call;   /* its number in master.last_words */
    StepBegin step_begin;     /* isolated FMUs: the doStep in two halves; else NULL */
    StepEnd step_end;
    GetLater get_later;       /* isolated FMUs: a recorded get made with the next doStep; else NULL */
    GetDeferredNow get_deferred_now;
    /* isolated FMUs whose workers may relay (master/isolation/relay.h; proxy.c's relay functions) */
    int (*relay_capable)(void *component);
    int (*relay_plan)(void *component, int fd, int me, size_t at, size_t n);
    int (*relay_begin)(void *component, long long first, long long last);
    int (*relay_poll)(void *component, const void *worker);
    int (*relay_end)(void *component);
} Fmu;

typedef struct {          /* master.Port: its FMU's get and set functions of its value kind */
    int fmu;
    Values get, set;
    int kind;             /* master.steps.VALUE_KINDS code: protocol.h's KIND_* (relay.h includes it) */
    const unsigned *references;
    void *values;
    size_t size;
    char **owned;         /* KIND_STRING: the port's copy of each text, and its capacity */
    size_t *owned_capacity;
    long long get_call, set_call;   /* their numbers in master.last_words */
} Port;

typedef struct {          /* one entry of master.CompiledStage.moves */
    int source_port, source_index, target_port, target_index;
    double a, b;
} Move;

/* Whether a NUL-terminated text is UTF-8 as Python's strict decoder reads it: no overlong
 * forms, no surrogates, nothing above U+10FFFF. */
static int is_utf8(const unsigned char *text) {
    while (*text) {
        unsigned lead = *text, code, least;
        int more;
        if (lead < 0x80) { text++; continue; }
        if (lead >= 0xC2 && lead <= 0xDF) { more = 1; code = lead & 0x1F; least = 0x80; }
        else if (lead >= 0xE0 && lead <= 0xEF) { more = 2; code = lead & 0x0F; least = 0x800; }
        else if (lead >= 0xF0 && lead <= 0xF4) { more = 3; code = lead & 0x07; least = 0x10000; }
        else return 0;
        for (int i = 1; i <= more; i++) {  /* a NUL is no continuation byte: never read past it */
            if ((text[i] & 0xC0) != 0x80) return 0;
            code = code << 6 | (text[i] & 0x3F);
        }
        if (code < least || code > 0x10FFFF || (code >= 0xD800 && code <= 0xDFFF)) return 0;
        text += more + 1;
    }
    return 1;
}

/* Copy ``text`` (``length`` bytes and a NUL) into slot ``i`` of a String port's buffers and
 * point the port's value there; 0 if memory ran out. */
static int own_text(const Port *port, size_t i, const char *text, size_t length) {
    if (length + 1 > port->owned_capacity[i]) {
        size_t capacity = 2 * port->owned_capacity[i] > length + 1 ? 2 * port->owned_capacity[i] : length + 1;
        char *grown = realloc(port->owned[i], capacity);
        if (!grown) return 0;
        port->owned[i] = grown;
        port->owned_capacity[i] = capacity;
    }
    memmove(port->owned[i], text, length);
    port->owned[i][length] = '\0';
    ((const char **)port->values)[i] = port->owned[i];
    return 1;
}

/* A value of a port as a double (Real and recorded values): relay.h's, one element */
static double real_value(const Port *port, int i) { return real_element(port->kind, port->values, (size_t)i); }

typedef struct {          /* master.CompiledStage: index ranges into the system's arrays */
    int first_read, read_count;
    int first_write, write_count;
    int first_move, move_count;
} Stage;

typedef struct {          /* the recorded texts of a block, one after another, each NUL-ended */
    char *arena;
    size_t capacity, used;
} Texts;

typedef struct {          /* one FMU's step in the stepping order, after its inflow (gauss-seidel) */
    int inflow_stage;     /* -1: none */
    int fmu;
} Step;

typedef struct {          /* master.last_words.Where: the call under way, for last_words.c */
    volatile long long call;
    volatile double time;
    volatile long long rows;
} Where;

typedef struct Pool Pool;

enum { ON_OVERRUN_KEEP, ON_OVERRUN_SKIP, ON_OVERRUN_FAIL };   /* pacing.OVERRUN_POLICIES */

typedef struct {          /* master.pacing: the deadlines of a paced run */
    double period;        /* wall s between two deadlines: step_size / factor */
    int on_overrun;       /* ON_OVERRUN_* */
    long long hand_back_ns;   /* a block hands back to Python after this long (its turn: rows, signals) */
    double *lateness;     /* s, by point: how long after its deadline it woke (NaN: not paced) */
    int started;          /* point 0 reached: start_ns is its time */
    long long start_ns, block_ends_ns;
    long long arrived, arrived_ns;   /* the last point reached (-1: none), and when */
    long long overruns, skipped;     /* skipped: the periods given up (ON_OVERRUN_SKIP) */
    double late;          /* OVERRUN: how late (s) the step ended */
} Pace;

typedef struct {
    const Fmu *fmus;
    const Port *ports;
    const int *stage_reads, *stage_writes;   /* port indices, by Stage ranges */
    const Move *moves;
    const Stage *stages;
    const int *point_stages; int point_stage_count;   /* moved at every point k > 0 */
    const Step *steps_of_a_point; int step_count;     /* the stepping order after the row */
    const int *recorded_ports; int recorded_count;
    double start_time, step_size;
    long long steps, record_every;
    int row_width;                                    /* 1 + the recorded values */
    const volatile int *interrupted;  /* orchestrate.interrupts.flag: set by SIGINT/SIGTERM */
    Texts *texts;                     /* the recorded texts of the block */
    Where *where;                     /* noted before each FMU call (the caller's thread's) */
    Pool *pool;                       /* the threads that step a point, or NULL: the caller alone */
    int steps_at_once;                /* every FMU of the point isolated, no inflows: all doSteps sent,
                                       * then all replies taken (step_at_once) */
    Pace *pace;                       /* the deadlines of a paced run, or NULL: as fast as it goes */
    const int *recorded_columns;      /* the row column of each recorded port's first value */
    int records_time;                 /* whether this System writes a row's time (column 0) */
    void (*note_thread_where)(Where *);  /* last_words.c's: a thread's own Where, or NULL */
} System;

typedef struct {
    int kind;             /* NO_FAILURE, ... */
    int fmu, function, status;   /* FMI_STATUS (a doStep's too when it asked to terminate) */
    int terminate;        /* FMI_STATUS of an FMI 3 doStep: its terminateSimulation */
    double reached;       /* ... and its lastSuccessfulTime */
    int move;             /* MOVED_VALUE_NOT_FINITE: its index in System.moves */
    int port;             /* RECORDED_VALUE_NOT_FINITE, TEXT_REFUSED, and FMI_STATUS of a get or set: its index in System.ports */
    long long k;          /* the communication point */
    int phase;            /* where in point k: POINT_TRANSFER, RECORDING, RECORDED_FINITE, STOPPING, STEPPING */
    int at;               /* POINT_TRANSFER: the place in System.point_stages; STEPPING: in the stepping order */
} Failure;


static int failed_in(Failure *failure, int phase, int at) {
    failure->phase = phase;
    failure->at = at;
    return 0;
}

static int fail_status(Failure *failure, int fmu, int function, int status, long long k) {
    failure->kind = FMI_STATUS;
    failure->fmu = fmu;
    failure->function = function;
    failure->status = status;
    failure->terminate = 0;
    failure->k = k;
    return 0;
}

/* The get or set (function GET or SET) of one port's values with the functions of its value
 * kind. Returns 1 on success, 0 with *failure filled in. */
static int exchange(const System *system, int port_index, int function, long long k, Failure *failure) {
    const Port *port = &system->ports[port_index];
    const Fmu *fmu = &system->fmus[port->fmu];
    const Values call = function == GET ? port->get : port->set;
    system->where->call = function == GET ? port->get_call : port->set_call;
    int status = fmu->fmi3
        ? call.fmi3(fmu->component, port->references, port->size, port->values, port->size)
        : call.fmi2(fmu->component, port->references, port->size, port->values);
    if (status > FMI_OK_OR_WARNING) {
        failure->port = port_index;
        return fail_status(failure, port->fmu, function, status, k);
    }
    if (port->kind == KIND_STRING && function == GET) {  /* copy before the FMU's next call */
        const char **texts = (const char **)port->values;
        for (size_t i = 0; i < port->size; i++) {
            const char *text = texts[i];
            if (text && !own_text(port, i, text, strlen(text))) {
                failure->kind = OUT_OF_MEMORY;
                failure->k = k;
                return 0;
            }
            if (!text || !is_utf8((const unsigned char *)texts[i])) {
                failure->kind = TEXT_REFUSED;
                failure->port = port_index;
                failure->k = k;
                return 0;
            }
        }
    }
    return 1;
}

/* master.transfer: get every source port, move each value through its connection, set every
 * target port. */
static int transfer(const System *system, const Stage *stage, long long k, Failure *failure) {
    for (int r = 0; r < stage->read_count; r++)
        if (!exchange(system, system->stage_reads[stage->first_read + r], GET, k, failure))
            return 0;
    for (int m = stage->first_move; m < stage->first_move + stage->move_count; m++) {
        const Move *move = &system->moves[m];
        const Port *source = &system->ports[move->source_port], *target = &system->ports[move->target_port];
        if (source->kind == KIND_STRING) {
            const char *text = ((const char **)source->values)[move->source_index];
            if (!own_text(target, (size_t)move->target_index, text, strlen(text))) {
                failure->kind = OUT_OF_MEMORY;
                failure->k = k;
                return 0;
            }
        } else if (!move_element(source->kind, source->values, (size_t)move->source_index, target->kind,
                                 target->values, (size_t)move->target_index, move->a, move->b)) {
            failure->kind = MOVED_VALUE_NOT_FINITE;
            failure->move = m;
            failure->k = k;
            return 0;
        }
    }
    for (int w = 0; w < stage->write_count; w++)
        if (!exchange(system, system->stage_writes[stage->first_write + w], SET, k, failure))
            return 0;
    return 1;
}

/* A recorded text into the arena; its cell is its offset there, the previous row's offset
 * when that row of the block has the same text (``previous``: its cell, or NULL), so that
 * Python turns each text of a block into a str once. 0 if memory ran out. */
static int record_text(Texts *texts, const char *text, double *cell, const double *previous) {
    if (previous && strcmp(texts->arena + (size_t)*previous, text) == 0) {
        *cell = *previous;
        return 1;
    }
    size_t length = strlen(text);
    if (texts->used + length + 1 > texts->capacity) {
        size_t capacity = 2 * texts->capacity > texts->used + length + 1 ? 2 * texts->capacity
                                                                         : texts->used + length + 1 + 4096;
        char *grown = realloc(texts->arena, capacity);
        if (!grown) return 0;
        texts->arena = grown;
        texts->capacity = capacity;
    }
    memcpy(texts->arena + texts->used, text, length + 1);
    *cell = (double)texts->used;
    texts->used += length + 1;
    return 1;
}

static int recorded_values_finite(const System *system, long long k, Failure *failure);

/* A recorded get of an isolated FMU asked with its next doStep (step_at_once), right before
 * it, so that the point has one exchange fewer: the FMU sees set, get, doStep as in process.
 * 1 with deferred[p] the get's status slot, filled in later; or the get made at once (a value
 * the proxy has already, say): 0 with *failure on its failure, else 1 with deferred[p]
 * NOT_DEFERRED. */
static int get_or_defer(const System *system, int p, int *deferred, long long k, Failure *failure) {
    int port_index = system->recorded_ports[p];
    const Port *port = &system->ports[port_index];
    const Fmu *fmu = &system->fmus[port->fmu];
    system->where->call = port->get_call;
    /* a deferred get's status comes into deferred[p] with the doStep's reply */
    int got = fmu->get_later(fmu->component, (unsigned)port->kind, port->references, port->size, port->values,
                             port->size, &deferred[p]);
    if (got == DEFERRED)
        return 1;
    deferred[p] = NOT_DEFERRED;
    if (got > FMI_OK_OR_WARNING) {
        failure->port = port_index;
        return fail_status(failure, port->fmu, GET, got, k);
    }
    return 1;
}

/* The recorded values of one port into the row (a numeric port). */
static void row_values(const Port *port, double *row, int column) {
    for (size_t i = 0; i < port->size; i++)
        row[column + (int)i] = real_value(port, (int)i);
}

/* master.record: get the recorded ports, append the row, then refuse a non-finite value (the
 * row is kept, as the Python writer keeps it). ``deferred`` (NULL: every get now): a status
 * slot per recorded port, where an isolated FMU's numeric get may be deferred to its doStep
 * (get_or_defer); *deferring then counts those, whose cells complete_row fills in. */
static int record(const System *system, double time, double *row, int first_of_block, long long k,
                  int *deferred, int *deferring, Failure *failure) {
    if (system->records_time)
        row[0] = time;
    *deferring = 0;
    for (int p = 0; p < system->recorded_count; p++) {
        const Port *port = &system->ports[system->recorded_ports[p]];
        int column = system->recorded_columns[p];
        if (deferred && port->kind != KIND_STRING && system->fmus[port->fmu].get_later) {
            if (!get_or_defer(system, p, deferred, k, failure))
                return 0;
            if (deferred[p] != NOT_DEFERRED) {
                ++*deferring;
                continue;
            }
            row_values(port, row, column);
            continue;
        }
        if (deferred)
            deferred[p] = NOT_DEFERRED;
        if (!exchange(system, system->recorded_ports[p], GET, k, failure))
            return 0;
        if (port->kind == KIND_STRING) {
            for (size_t i = 0; i < port->size; i++, column++)
                if (!record_text(system->texts, ((const char **)port->values)[i], &row[column],
                                 first_of_block ? NULL : &row[column - system->row_width])) {
                    failure->kind = OUT_OF_MEMORY;
                    failure->k = k;
                    return 0;
                }
            continue;
        }
        row_values(port, row, column);
    }
    return 1;
}

/* The deferred gets of a row made at once: no doStep follows (a failure after them, a run
 * interrupted after the row). */
static void get_deferred_now(const System *system, const int *deferred) {
    for (int p = 0; p < system->recorded_count; p++) {
        if (deferred[p] == NOT_DEFERRED)
            continue;
        const Fmu *fmu = &system->fmus[system->ports[system->recorded_ports[p]].fmu];
        fmu->get_deferred_now(fmu->component);  /* makes all of that FMU's: once is enough */
    }
}

/* A row whose gets were deferred, once the doSteps' replies are in: the first deferred get that
 * failed fails the recording, as it would have at once; else the cells, the row counted, and
 * its values must be finite. */
static int complete_row(const System *system, double *row, const int *deferred, long long *rows_filled,
                        long long k, Failure *failure) {
    for (int p = 0; p < system->recorded_count; p++) {
        if (deferred[p] == NOT_DEFERRED)
            continue;
        const Port *port = &system->ports[system->recorded_ports[p]];
        if (deferred[p] > FMI_OK_OR_WARNING) {
            failure->port = system->recorded_ports[p];
            fail_status(failure, port->fmu, GET, deferred[p], k);
            return failed_in(failure, RECORDING, 0);
        }
        row_values(port, row, system->recorded_columns[p]);
    }
    ++*rows_filled;
    if (!recorded_values_finite(system, k, failure))
        return failed_in(failure, RECORDED_FINITE, 0);
    return 1;
}

static int recorded_values_finite(const System *system, long long k, Failure *failure) {
    for (int p = 0; p < system->recorded_count; p++) {
        const Port *port = &system->ports[system->recorded_ports[p]];
        for (size_t i = 0; i < port->size; i++) {
            int refused = recorded_element_refused(port->kind, port->values, i);
            if (refused) {
                failure->kind = RECORDED_VALUE_NOT_FINITE;
                failure->port = system->recorded_ports[p];
                failure->k = k;
                return 0;
            }
        }
    }
    return 1;
}

/* master.step: a status above warning, or an FMI 3 terminateSimulation, ends the block;
 * Python decides whether it is a terminate request (orchestrate.fmi.termination), for FMI 2
 * by asking fmi2GetBooleanStatus after a discard. */
static int step(const System *system, Where *where, int index, double time, long long k, Failure *failure) {
    const Fmu *fmu = &system->fmus[index];
    int status;
    where->call = fmu->do_step_call;
    where->time = time;  /* a thread's own Where: the point, for a crash's message */
    if (fmu->fmi3) {
        /* the master asks for neither events nor early return; those flags are not read */
        bool event_handling_needed = false, terminate_simulation = false, early_return = false;
        double last_successful_time = time;
        status = fmu->do_step.fmi3(fmu->component, time, system->step_size, true,
                                   &event_handling_needed, &terminate_simulation, &early_return,
                                   &last_successful_time);
        if (status > FMI_OK_OR_WARNING || terminate_simulation) {
            fail_status(failure, index, DO_STEP, status, k);
            failure->terminate = terminate_simulation;
            failure->reached = last_successful_time;
            return 0;
        }
        return 1;
    }
    status = fmu->do_step.fmi2(fmu->component, time, system->step_size, 1 /* fmi2True */);
    return status > FMI_OK_OR_WARNING ? fail_status(failure, index, DO_STEP, status, k) : 1;
}

/* Step every FMU of a point at once, all isolated (Fmu.step_begin): each doStep sent, then
 * every reply taken, so that the workers step in parallel with no thread here. Every reply is
 * taken even after a failure (each worker's stream stays in step); 0 with *failure the first
 * failure in stepping order. */
static int step_at_once(const System *system, double time, long long k, Failure *failure) {
    int failed = 0;
    for (int s = 0; s < system->step_count; s++) {
        const Fmu *fmu = &system->fmus[system->steps_of_a_point[s].fmu];
        system->where->call = fmu->do_step_call;
        fmu->step_begin(fmu->component, time, system->step_size, 1 /* noSetFMUStatePriorToCurrentPoint */);
    }
    for (int s = 0; s < system->step_count; s++) {
        int index = system->steps_of_a_point[s].fmu, terminate = 0;
        const Fmu *fmu = &system->fmus[index];
        double reached = time;
        int status = fmu->step_end(fmu->component, &terminate, &reached);
        if (!failed && (status > FMI_OK_OR_WARNING || (fmu->fmi3 && terminate))) {
            fail_status(failure, index, DO_STEP, status, k);
            failure->terminate = terminate;
            failure->reached = reached;
            failed = 1;
        }
    }
    return !failed;
}

/* ---------------------------------------------------------------- pacing */
static long long monotonic_ns(void) {
    struct timespec now;
    clock_gettime(CLOCK_MONOTONIC, &now);
    return (long long)now.tv_sec * 1000000000LL + now.tv_nsec;
}

static long long deadline_ns(const Pace *pace, long long k) {
    return pace->start_ns + (long long)((double)(k + pace->skipped) * pace->period * 1e9 + 0.5);
}

enum { PACED, HAND_BACK, OVERRAN };

/* Wait for point k's deadline (pacing.Pacer.wait in C). HAND_BACK: the block's time is up or
 * a signal cut the sleep short, Python's turn (point k is run on the next call); OVERRAN:
 * the step before k ended after the deadline under ON_OVERRUN_FAIL, *failure filled in. */
static int pace_point(Pace *pace, long long k, const volatile int *interrupted, Failure *failure) {
    long long now = monotonic_ns();
    if (!pace->started) {
        pace->started = 1;
        pace->start_ns = now;
    }
    long long deadline = deadline_ns(pace, k);
    if (pace->arrived < k) {  /* k first reached (not back after a hand-back) */
        pace->arrived = k;
        pace->arrived_ns = now;
        if (now > deadline) {
            pace->overruns++;
            if (pace->on_overrun == ON_OVERRUN_FAIL) {
                pace->late = (double)(now - deadline) * 1e-9;
                failure->kind = OVERRUN;
                failure->k = k - 1;
                return OVERRAN;
            }
            if (pace->on_overrun == ON_OVERRUN_SKIP) {
                long long missed = (long long)((double)(now - deadline) * 1e-9 / pace->period) + 1;
                pace->skipped += missed;
                deadline = deadline_ns(pace, k);
            }
        }
    }
    while (now < deadline) {
        if (*interrupted)  /* the point runs at once; the loop stops after its row */
            return PACED;
        if (now >= pace->block_ends_ns)
            return HAND_BACK;
        long long wake = deadline < pace->block_ends_ns ? deadline : pace->block_ends_ns;
        struct timespec at = { (time_t)(wake / 1000000000LL), (long)(wake % 1000000000LL) };
        int error = clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &at, NULL);
        now = monotonic_ns();
        if (error == EINTR && now < deadline)  /* a signal: Python's handler runs when Python has its turn */
            return HAND_BACK;
    }
    pace->lateness[k] = (double)(now - deadline) * 1e-9;
    pace->arrived_ns = now;
    return PACED;
}

/* ---------------------------------------------------------------- threads */
typedef struct {          /* a barrier whose count may shrink while threads wait at it */
    pthread_mutex_t lock;
    pthread_cond_t turn;
    int count, waiting;
    int spins;                 /* BARRIER_SPINS, or 0 where the threads wait for worker processes */
    unsigned long generation;  /* one more each time all have come: read without the lock too */
} Barrier;

/* How often a thread that waits first looks whether the others have come before it sleeps:
 * tens of microseconds, the time of some AUV steps, so that on idle cores the threads of a
 * point meet without the scheduler, and a thread that waits for a busy core soon sleeps. */
enum { BARRIER_SPINS = 20000 };

static void barrier_wait(Barrier *barrier) {
    pthread_mutex_lock(&barrier->lock);
    unsigned long generation = barrier->generation;
    if (++barrier->waiting >= barrier->count) {
        barrier->waiting = 0;
        __atomic_store_n(&barrier->generation, generation + 1, __ATOMIC_RELEASE);
        pthread_cond_broadcast(&barrier->turn);
        pthread_mutex_unlock(&barrier->lock);
        return;
    }
    pthread_mutex_unlock(&barrier->lock);
    for (int spin = 0; spin < barrier->spins; spin++)
        if (__atomic_load_n(&barrier->generation, __ATOMIC_ACQUIRE) != generation)
            return;
    pthread_mutex_lock(&barrier->lock);
    while (barrier->generation == generation)
        pthread_cond_wait(&barrier->turn, &barrier->lock);
    pthread_mutex_unlock(&barrier->lock);
}

typedef struct {          /* one thread of a pool: its slice of the stepping order */
    Pool *pool;
    pthread_t thread;
    int first, count;     /* its places in Pool.places */
    long long failed_at;  /* the place in the stepping order of its failed step, or -1 */
    Failure failure;
    Where *where;         /* where it notes its calls: the System's for the caller's thread, */
    Where own;            /* else its own */
    char apart[64];       /* keeps ``own`` a cache line away from the next worker's */
} Worker;

struct Pool {
    const System *system;
    int thread_count;     /* the workers; worker 0 is the caller's thread */
    const int *places;    /* the places in the stepping order (System.steps_of_a_point), by slice */
    Barrier start, done;  /* before and after the steps of a point */
    double time;          /* the point stepped from */
    long long k;
    int stop;
    Worker workers[];
};

static void step_slice(Worker *worker) {
    const Pool *pool = worker->pool;
    worker->failed_at = -1;
    for (int i = worker->first; i < worker->first + worker->count; i++) {
        int place = pool->places[i];
        if (!step(pool->system, worker->where, pool->system->steps_of_a_point[place].fmu, pool->time, pool->k,
                  &worker->failure)) {
            worker->failed_at = place;
            return;
        }
    }
}

static void *work(void *argument) {
    Worker *worker = argument;
    Pool *pool = worker->pool;
    if (pool->system->note_thread_where)
        pool->system->note_thread_where(worker->where);
    for (;;) {
        barrier_wait(&pool->start);
        if (pool->stop)
            return NULL;
        step_slice(worker);
        barrier_wait(&pool->done);
    }
}

/* Step every FMU of a point by the pool's threads; 0 with *failure the first failure in
 * stepping order. */
static int step_in_parallel(Pool *pool, double time, long long k, Failure *failure) {
    pool->time = time;
    pool->k = k;
    barrier_wait(&pool->start);
    step_slice(&pool->workers[0]);
    barrier_wait(&pool->done);
    const Worker *first_failed = NULL;
    for (int t = 0; t < pool->thread_count; t++) {
        const Worker *worker = &pool->workers[t];
        if (worker->failed_at >= 0 && (!first_failed || worker->failed_at < first_failed->failed_at))
            first_failed = worker;
    }
    if (first_failed) {
        *failure = first_failed->failure;
        return failed_in(failure, STEPPING, (int)first_failed->failed_at);
    }
    return 1;
}

static void barrier_init(Barrier *barrier, int count) {
    pthread_mutex_init(&barrier->lock, NULL);
    pthread_cond_init(&barrier->turn, NULL);
    barrier->count = count;
}

static void barrier_destroy(Barrier *barrier) {
    pthread_mutex_destroy(&barrier->lock);
    pthread_cond_destroy(&barrier->turn);
}

/* Stop the pool's threads (the first ``started``) and free it. */
static void pool_free(Pool *pool, int started) {
    pthread_mutex_lock(&pool->start.lock);
    pool->start.count = started;  /* the threads that wait there are all there will be */
    pool->stop = 1;
    pthread_mutex_unlock(&pool->start.lock);
    barrier_wait(&pool->start);
    for (int t = 1; t < started; t++)
        pthread_join(pool->workers[t].thread, NULL);
    barrier_destroy(&pool->start);
    barrier_destroy(&pool->done);
    free(pool);
}

/* Start thread_count - 1 threads that, with the caller's, step the points of ``system``:
 * thread t steps the places slice_first[t] .. + slice_count[t] of ``places`` (indices into
 * the stepping order; the caller keeps ``places`` alive). ``spin``: whether a thread that
 * waits at a barrier spins first (not where the FMUs are isolated: a spinning thread takes
 * the core their worker processes need). NULL if a thread or the memory cannot be had: the
 * caller then steps alone. */
Pool *orchestrate_pool_start(const System *system, int thread_count, const int *places, const int *slice_first,
                             const int *slice_count, int spin) {
    Pool *pool = calloc(1, sizeof(Pool) + (size_t)thread_count * sizeof(Worker));
    if (!pool)
        return NULL;
    pool->system = system;
    pool->thread_count = thread_count;
    pool->places = places;
    barrier_init(&pool->start, thread_count);
    barrier_init(&pool->done, thread_count);
    pool->start.spins = pool->done.spins = spin ? BARRIER_SPINS : 0;
    for (int t = 0; t < thread_count; t++) {
        pool->workers[t].pool = pool;
        pool->workers[t].first = slice_first[t];
        pool->workers[t].count = slice_count[t];
        pool->workers[t].own = *system->where;
        pool->workers[t].where = t == 0 ? system->where : &pool->workers[t].own;
    }
    for (int t = 1; t < thread_count; t++)
        if (pthread_create(&pool->workers[t].thread, NULL, work, &pool->workers[t]) != 0) {
            pool_free(pool, t);
            return NULL;
        }
    return pool;
}

void orchestrate_pool_stop(Pool *pool) {
    if (pool)
        pool_free(pool, pool->thread_count);
}

/* Run communication points k = first, first + 1, ... as master.simulate's loop does, until
 * the row buffer (row_capacity rows of row_width) is full (the point that fills it is
 * finished, its step included), the last point is recorded, something fails, or a signal
 * has set *interrupted (INTERRUPTED: the point is recorded, not stepped from); a paced run's
 * block also ends where pace_point hands back to Python (before the point) or fails.
 * Returns the next point to run (steps + 1 when done); *rows_filled counts the rows written,
 * which on a failure include every row up to it. */
long long orchestrate_run_points(const System *system, long long first, double *rows,
                                 long long row_capacity, long long *rows_filled, Failure *failure) {
    failure->kind = NO_FAILURE;
    *rows_filled = 0;
    int deferred[system->recorded_count > 0 ? system->recorded_count : 1];
    system->texts->used = 0;  /* the texts of this block's rows only: Python has read the last */
    if (system->pace)
        system->pace->block_ends_ns = monotonic_ns() + system->pace->hand_back_ns;
    for (long long k = first; k <= system->steps; k++) {
        /* the deadline of a paced run's point first; Python's turn, or an overrun under "fail" */
        if (system->pace && pace_point(system->pace, k, system->interrupted, failure) != PACED)
            return k;
        /* the communication point from the integer k: no drift accumulates over a run */
        double time = system->start_time + (double)k * system->step_size;
        system->where->time = time;
        if (k > 0)
            for (int s = 0; s < system->point_stage_count; s++)
                if (!transfer(system, &system->stages[system->point_stages[s]], k, failure))
                    return failed_in(failure, POINT_TRANSFER, s), k;
        int recording = point_is_recorded(k, system->record_every, system->steps);
        double *row = rows + *rows_filled * system->row_width;
        int deferring = 0;
        if (recording) {
            /* an isolated FMU's recorded gets asked with its doStep where every FMU steps at once */
            int *defer = system->steps_at_once && k < system->steps ? deferred : NULL;
            if (!record(system, time, row, *rows_filled == 0, k, defer, &deferring, failure)) {
                if (deferring)
                    get_deferred_now(system, deferred);
                return failed_in(failure, RECORDING, 0), k;
            }
            if (!deferring) {
                ++*rows_filled;
                if (!recorded_values_finite(system, k, failure))
                    return failed_in(failure, RECORDED_FINITE, 0), k;
            }
        }
        if (k == system->steps)
            return k + 1;
        if (*system->interrupted) {  /* stop here, as the Python loop does: point k recorded */
            if (deferring) {
                get_deferred_now(system, deferred);
                if (!complete_row(system, row, deferred, rows_filled, k, failure))
                    return k;
            }
            failure->kind = INTERRUPTED;
            failure->k = k;
            return failed_in(failure, STOPPING, 0), k;
        }
        if (system->pool) {
            if (!step_in_parallel(system->pool, time, k, failure))
                return k;
        } else if (system->steps_at_once) {
            Failure stepping = *failure;
            int stepped = step_at_once(system, time, k, deferring ? &stepping : failure);
            /* the row before the doSteps' failure, as at once: its gets came first */
            if (deferring && !complete_row(system, row, deferred, rows_filled, k, failure))
                return k;
            if (!stepped) {
                if (deferring)
                    *failure = stepping;
                return k;
            }
        } else for (int s = 0; s < system->step_count; s++) {
            const Step *next = &system->steps_of_a_point[s];
            /* each FMU sees what the ones before it have just produced (gauss-seidel) */
            if (next->inflow_stage >= 0
                    && !transfer(system, &system->stages[next->inflow_stage], k, failure))
                return failed_in(failure, STEPPING, s), k;
            if (!step(system, system->where, next->fmu, time, k, failure))
                return failed_in(failure, STEPPING, s), k;
        }
        if (recording && *rows_filled == row_capacity)
            return k + 1;
    }
    return system->steps + 1;
}

/* ---------------------------------------------------------------- groups */
enum { FILLED_STRIDE = 8 };  /* kernel.FILLED_STRIDE */
typedef struct {          /* one thread's part of orchestrate_run_groups */
    const System *system;
    long long first, row_capacity, next, *rows_filled;
    double *rows;
    Failure *failure;
    pthread_t thread;
} GroupRun;

static void *run_group(void *argument) {
    GroupRun *run = argument;
    if (run->system->note_thread_where)
        run->system->note_thread_where(run->system->where);
    run->next = orchestrate_run_points(run->system, run->first, run->rows, run->row_capacity, run->rows_filled,
                                       run->failure);
    if (run->system->note_thread_where)  /* the caller's thread notes in the run's Where again */
        run->system->note_thread_where(NULL);
    return NULL;
}

/* orchestrate_run_points of each of ``count`` Systems (groups of FMUs no connection joins,
 * writing their own columns of ``rows``), each in a thread of its own, the first in the
 * caller's; next[t], rows_filled[FILLED_STRIDE * t] and failures[t] are System t's (the row
 * counts a cache line apart: each grows as its thread runs). A thread that cannot be had
 * leaves its System to the caller's thread, after the first: they are independent. Each
 * System notes its FMU calls in a Where of its own: one shared would be written by every
 * call of every thread. */
void orchestrate_run_groups(const System *const *systems, int count, long long first, double *rows,
                            long long row_capacity, long long *rows_filled, Failure *failures, long long *next) {
    if (count < 1)
        return;
    GroupRun runs[count];
    int started[count];
    for (int t = 0; t < count; t++) {
        runs[t] = (GroupRun){systems[t], first, row_capacity, 0, &rows_filled[FILLED_STRIDE * t], rows, &failures[t], 0};
        started[t] = t > 0 && pthread_create(&runs[t].thread, NULL, run_group, &runs[t]) == 0;
    }
    run_group(&runs[0]);
    for (int t = 1; t < count; t++) {
        if (started[t])
            pthread_join(runs[t].thread, NULL);
        else
            run_group(&runs[t]);
    }
    for (int t = 0; t < count; t++)
        next[t] = runs[t].next;
}

/* ---------------------------------------------------------------- the relay */
/* Every FMU of the point in a local worker (master/isolation/relay.h says the design): the
 * workers run blocks of points themselves and pass each other the moved values; the master
 * sleeps until they reply, watching that none is lost or outlasts the call timeout, and
 * then makes the rows from their row areas. */
typedef struct Relay Relay;
#ifdef RELAY_AVAILABLE
struct Relay {
    const System *system;
    RelayPlan plan;   /* the plan as the workers decode it, for the layout */
    void *region;     /* the layout, then the plan's bytes, which the workers decode from there */
    size_t size;
    int fd;
};

static void put_ints(Buffer *b, const int *values, int count) {
    put_u32(b, (uint32_t)count);
    for (int i = 0; i < count; i++) put_i32(b, values[i]);
}

/* The plan's bytes (relay.h), ``me`` 0: each worker is told its own with the plan's place. */
static void encode_plan(Buffer *b, const System *system, int fmu_count, int port_count, int read_count,
                        int write_count, int move_count, int stage_count, long long block_rows) {
    put_u32(b, 0);
    put_u32(b, (uint32_t)fmu_count);
    put_u32(b, (uint32_t)port_count);
    for (int p = 0; p < port_count; p++) {
        const Port *port = &system->ports[p];
        put_i32(b, port->fmu);
        put_i32(b, port->kind);
        put_u64(b, port->size);
        put(b, port->references, port->size * sizeof(unsigned));
        put(b, port->values, port->size * KIND_SIZE[port->kind]);
    }
    put_ints(b, system->stage_reads, read_count);
    put_ints(b, system->stage_writes, write_count);
    put_u32(b, (uint32_t)move_count);
    for (int m = 0; m < move_count; m++) {
        const Move *move = &system->moves[m];
        put_i32(b, move->source_port);
        put_i32(b, move->source_index);
        put_i32(b, move->target_port);
        put_i32(b, move->target_index);
        put_f64(b, move->a);
        put_f64(b, move->b);
    }
    put_u32(b, (uint32_t)stage_count);
    for (int s = 0; s < stage_count; s++) {
        const Stage *stage = &system->stages[s];
        int fields[6] = {stage->first_read, stage->read_count, stage->first_write, stage->write_count,
                         stage->first_move, stage->move_count};
        for (int i = 0; i < 6; i++) put_i32(b, fields[i]);
    }
    put_ints(b, system->point_stages, system->point_stage_count);
    put_u32(b, (uint32_t)system->step_count);
    for (int s = 0; s < system->step_count; s++) put_i32(b, system->steps_of_a_point[s].fmu);
    put_ints(b, system->recorded_ports, system->recorded_count);
    put_f64(b, system->start_time);
    put_f64(b, system->step_size);
    put_u64(b, (uint64_t)system->steps);
    put_u64(b, (uint64_t)system->record_every);
    put_u64(b, (uint64_t)block_rows);
}

void orchestrate_relay_stop(Relay *relay) {
    if (!relay) return;
    if (relay->region) munmap(relay->region, relay->size);
    if (relay->fd >= 0) close(relay->fd);
    relay_plan_free(&relay->plan);
    free(relay);
}

/* A relay over ``system``'s FMUs (the counts: its arrays' lengths), its workers handed the
 * plan; NULL where one of them cannot take it (an FMU in process, a worker over the stream,
 * a String port): the master carries the values then. Rows of a block: at most block_rows. */
Relay *orchestrate_relay_start(const System *system, int fmu_count, int port_count, int read_count,
                               int write_count, int move_count, int stage_count, long long block_rows) {
    for (int f = 0; f < fmu_count; f++)
        if (!system->fmus[f].relay_capable || !system->fmus[f].relay_capable(system->fmus[f].component))
            return NULL;
    for (int p = 0; p < port_count; p++)
        if (system->ports[p].kind == KIND_STRING) return NULL;
    Relay *relay = calloc(1, sizeof *relay);
    Buffer plan = {0};
    if (!relay) return NULL;
    relay->system = system;
    relay->fd = -1;
    encode_plan(&plan, system, fmu_count, port_count, read_count, write_count, move_count, stage_count, block_rows);
    Buffer reading = plan;
    if (!plan.data || !relay_plan_decode(&reading, &relay->plan)) goto refused;
    relay->size = relay->plan.size + plan.size;
    relay->fd = memfd_create("orchestrate-relay", MFD_CLOEXEC);
    if (relay->fd < 0 || ftruncate(relay->fd, (off_t)relay->size)) goto refused;
    relay->region = mmap(NULL, relay->size, PROT_READ | PROT_WRITE, MAP_SHARED, relay->fd, 0);
    if (relay->region == MAP_FAILED) { relay->region = NULL; goto refused; }
    relay_header(relay->region)->stop_at = RELAY_NO_STOP;
    memcpy((unsigned char *)relay->region + relay->plan.size, plan.data, plan.size);
    for (int f = 0; f < fmu_count; f++) {
        const Fmu *fmu = &system->fmus[f];
        if (fmu->relay_plan(fmu->component, relay->fd, f, relay->plan.size, plan.size) > FMI_OK_OR_WARNING)
            goto refused;
    }
    buffer_free(&plan);
    return relay;
refused:
    buffer_free(&plan);
    orchestrate_relay_stop(relay);
    return NULL;
}

/* A lost worker's failure, as the kernel would have met it: its call (a doStep where it was
 * between calls), status fatal. */
static void lost_worker(Relay *relay, int f) {
    RelayWorker *w = relay_worker(relay->region, f);
    uint32_t call = __atomic_load_n(&w->call, __ATOMIC_ACQUIRE);
    w->failure_kind = FMI_STATUS;
    w->fmu = f;
    w->function = call ? (int)call - 1 : DO_STEP;
    w->status = 4; /* fmi2Fatal, fmi3Fatal */
    w->terminate = 0;
    w->failure_port = w->port;
    w->failure_k = call ? w->k : w->reached + 1;
    w->failure_phase = call ? w->phase : STEPPING;
    w->failure_at = w->at;
    relay_stop_at(relay->region, w->failure_k);
    relay_mark_stopped(relay->region, &relay->plan, f);
}

/* Points first, first + 1, ... by the workers, as orchestrate_run_points runs them, until
 * row_capacity rows (at most the relay's block_rows) are written or the last point is
 * recorded. failures[f] is what ended worker f's block early (NO_FAILURE: nothing; 100, as
 * relay.h's RELAY_STOPPED: another's failure or an interrupt stopped it), in the kernel's
 * terms; an interrupt with no failure is failures[0], INTERRUPTED at the lowest point the
 * workers reached. *rows_filled: the rows every worker wrote. Returns the next point to run. */
long long orchestrate_relay_points(Relay *relay, long long first, double *rows, long long row_capacity,
                                   long long *rows_filled, Failure *failures) {
    const System *system = relay->system;
    const RelayPlan *plan = &relay->plan;
    RelayHeader *header = relay_header(relay->region);
    int n = plan->fmus;
    long long last = first;
    for (long long count = 0;; last++) {
        count += point_is_recorded(last, system->record_every, system->steps);
        if (count >= row_capacity || last >= system->steps) break;
    }
    /* a signal that came after the last block's workers had all passed their last doStep */
    __atomic_store_n(&header->interrupt, *system->interrupted ? 1 : 0, __ATOMIC_SEQ_CST);
    __atomic_store_n(&header->stop_at, RELAY_NO_STOP, __ATOMIC_SEQ_CST);
    /* each worker's state, before any worker starts (a peer must not see the last block's) */
    for (int f = 0; f < n; f++) {
        RelayWorker *w = relay_worker(relay->region, f);
        w->call = 0;
        w->rows = 0;
        w->reached = w->stepped = first - 1;
        w->failure_kind = NO_FAILURE;
        w->terminate = 0;
        w->k = first;
        w->port = -1;
        __atomic_store_n(&w->stopped, 0, __ATOMIC_SEQ_CST);
    }
    char done[n > 0 ? n : 1];
    memset(done, 0, sizeof done);
    for (int f = 0; f < n; f++) {
        const Fmu *fmu = &system->fmus[f];
        if (fmu->relay_begin(fmu->component, first, last) > FMI_OK_OR_WARNING) {
            lost_worker(relay, f);
            done[f] = 1;
        }
    }
    for (;;) {
        uint32_t seen = __atomic_load_n(&header->doorbell, __ATOMIC_SEQ_CST);
        int pending = 0;
        for (int f = 0; f < n; f++) {
            if (done[f]) continue;
            const Fmu *fmu = &system->fmus[f];
            int state = fmu->relay_poll(fmu->component, relay_worker(relay->region, f));
            if (state > 0 && fmu->relay_end(fmu->component) <= FMI_OK_OR_WARNING) {
                done[f] = 1;
            } else if (state != 0) {
                lost_worker(relay, f);
                done[f] = 1;
            } else {
                pending = 1;
            }
        }
        if (!pending) break;
        if (*system->interrupted) __atomic_store_n(&header->interrupt, 1, __ATOMIC_SEQ_CST);
        __atomic_store_n(&header->master_asleep, 1, __ATOMIC_SEQ_CST);
        struct timespec slice = {0, 1000000};
        if (__atomic_load_n(&header->doorbell, __ATOMIC_SEQ_CST) == seen)
            syscall(SYS_futex, &header->doorbell, FUTEX_WAIT, seen, &slice, NULL, 0);
        __atomic_store_n(&header->master_asleep, 0, __ATOMIC_SEQ_CST);
    }
    /* the rows every worker wrote, each FMU's values from its row area */
    long long complete = -1, lowest_reached = last;
    int interrupted = 0, failed = 0;
    for (int f = 0; f < n; f++) {
        const RelayWorker *w = relay_worker(relay->region, f);
        if (complete < 0 || w->rows < complete) complete = w->rows;
        if (w->reached < lowest_reached) lowest_reached = w->reached;
        interrupted |= w->failure_kind == INTERRUPTED;
        failed |= w->failure_kind != NO_FAILURE && w->failure_kind != RELAY_STOPPED &&
                  w->failure_kind != INTERRUPTED;
    }
    long long k = first;
    for (long long row = 0; row < complete; row++, k++) {
        while (!point_is_recorded(k, system->record_every, system->steps)) k++;
        double *cells = rows + row * system->row_width;
        if (system->records_time) cells[0] = system->start_time + (double)k * system->step_size;
        for (int r = 0; r < plan->recorded_count; r++) {
            const Port *port = &system->ports[plan->recorded[r]];
            memcpy(port->values, relay_row(relay->region, plan, port->fmu, row) + plan->recorded_offsets[r],
                   port->size * KIND_SIZE[port->kind]);
            row_values(port, cells, system->recorded_columns[r]);
        }
    }
    *rows_filled = complete;
    for (int f = 0; f < n; f++) {
        const RelayWorker *w = relay_worker(relay->region, f);
        Failure *failure = &failures[f];
        memset(failure, 0, sizeof *failure);
        failure->kind = w->failure_kind == INTERRUPTED ? RELAY_STOPPED : w->failure_kind;
        failure->fmu = w->fmu;
        failure->function = w->function;
        failure->status = w->status;
        failure->terminate = w->terminate;
        failure->reached = w->failure_reached;
        failure->move = w->move;
        failure->port = w->failure_port;
        failure->k = w->failure_k;
        failure->phase = w->failure_phase;
        failure->at = w->failure_at;
        if (w->failure_kind == MOVED_VALUE_NOT_FINITE) { /* the value the message quotes, from the worker */
            const Move *move = &system->moves[w->move];
            const Port *source = &system->ports[move->source_port];
            size_t size = KIND_SIZE[source->kind];
            memcpy((unsigned char *)source->values + size * (size_t)move->source_index, w->moved, size);
        }
    }
    if (interrupted && !failed) {
        failures[0].kind = INTERRUPTED;
        failures[0].k = lowest_reached;
        failed_in(&failures[0], STOPPING, 0);
        return lowest_reached;
    }
    return last + 1;
}

#else  /* no relay off Linux (no memfd, no futex): the master carries the values */
Relay *orchestrate_relay_start(const System *system, int fmu_count, int port_count, int read_count,
                               int write_count, int move_count, int stage_count, long long block_rows) {
    (void)system; (void)fmu_count; (void)port_count; (void)read_count; (void)write_count; (void)move_count;
    (void)stage_count; (void)block_rows;
    return NULL;
}
long long orchestrate_relay_points(Relay *relay, long long first, double *rows, long long row_capacity,
                                   long long *rows_filled, Failure *failures) {
    (void)relay; (void)rows; (void)row_capacity; (void)failures;
    *rows_filled = 0;
    return first;
}
void orchestrate_relay_stop(Relay *relay) { (void)relay; }
#endif

/* Free what the String ports and the arena hold; their values point nowhere after. */
void orchestrate_free_texts(const System *system, int port_count) {
    for (int p = 0; p < port_count; p++) {
        const Port *port = &system->ports[p];
        if (port->kind != KIND_STRING)
            continue;
        for (size_t i = 0; i < port->size; i++) {
            free(port->owned[i]);
            port->owned[i] = NULL;
            port->owned_capacity[i] = 0;
            ((const char **)port->values)[i] = NULL;
        }
    }
    free(system->texts->arena);
    system->texts->arena = NULL;
    system->texts->capacity = system->texts->used = 0;
}
