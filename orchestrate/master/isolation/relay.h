/* The relay: isolated FMUs that pass each other's values directly, the master out of the way.
 *
 * Where every FMU of a fixed-step point runs in a local worker (the compiled loop's
 * steps_at_once: no inflows, no pacing, no String port), the master need not carry each value
 * from one worker to the next: it sends each worker the whole point program once (the plan:
 * the ports, the stages and their moves, the recorded ports, the stepping order, as
 * step_loop.c's System has them) and then, block by block, "run points first .. last". Each
 * worker runs the program's calls on its own FMU in the order the kernel would make them
 * (the kernel's order of calls, projected onto one FMU: the FMU sees the very calls and values
 * it sees in process, so the results are bit-identical), computes the moves whose source is
 * its own, and hands their values to the target's worker through a slot of a region that all
 * the workers and the master share; the target waits for them before its set. The master
 * sleeps meanwhile: only the workers spin, one process a core on a 2-core machine where the
 * master-carried exchange had three. The recorded values go into each worker's row area of the
 * region as they are got, so that a worker that crashes leaves its rows behind.
 *
 * A worker notes in the region, before each FMU call, which call it makes (op, port, point,
 * and where in the point: the kernel's phase and place) and when it began, and leaves what its
 * FMU logged so far in its lane's checkpoint, so that the master names a crash, an exit or a
 * hang (the call timeout: the master kills the worker) as it would in the master-carried
 * exchange, with the FMU's messages before it, and the kernel's Failure of a call that failed in
 * a worker is the one the kernel would have made. A worker that fails lowers the region's
 * stop_at to its point: the others make no doStep from it, so that what every worker recorded
 * up to the failure is there; a worker that waits for values from a worker that stopped stops
 * too. An interrupt (the master's flag) stops each worker before its next doStep, at the lowest
 * point any of them reached. No worker steps from point k before every other has stepped from
 * k - 1: FMUs that no connection joins would otherwise run apart, and one could fail (and log)
 * far past the first failure; where connections join them in a loop this never waits. Then each
 * replies to its "run" request (what its FMU logged), and the master tells which failure the
 * sequential loop would have met first (kernel.py). Each worker spins while it waits: the
 * master relays by default only where each can have a core (kernel.relay_wanted).
 *
 * Region: RelayHeader, RelayWorker per FMU, a Slot per (point stage, source FMU, target FMU)
 * with moves between them (a cell of 8 bytes per move, the value already of the target's
 * kind), then each FMU's row area (block_rows rows of its recorded ports' values, as bytes of
 * their kinds, in recorded order). A slot holds one point's values: its producer waits until
 * ``taken`` equals ``written`` before it writes the next; ``written`` and ``taken`` count in
 * point + 1. The layout follows from the plan alone (relay_layout), so both ends agree.
 *
 * Plan, in the region after the layout (u32/i32/u64/i64/f64 as protocol.h puts them; ``me`` 0:
 * each worker is told its own with the plan's place): u32 me, u32 fmus, u32 ports, each port
 * (i32 fmu, i32 kind, u64 size, size x u32 vr, size x KIND_SIZE bytes: its values now); then
 * u32 n, n x i32 reads; u32 n, n x i32 writes; u32 n, n moves (i32 source_port, source_index,
 * target_port, target_index, f64 a, f64 b); u32 n, n stages (6 x i32, step_loop.c's Stage);
 * u32 n, n x i32 point stages; u32 n, n x i32 the FMU of each place of the stepping order;
 * u32 n, n x i32 recorded ports; f64 start_time, f64 step_size, i64 steps, i64 record_every,
 * i64 block_rows. */
#ifndef ORCHESTRATE_ISOLATION_RELAY_H
#define ORCHESTRATE_ISOLATION_RELAY_H

#include <stdbool.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "protocol.h"

/* ---- values: one element of a value kind (protocol.h's KIND_*, master.steps.VALUE_KINDS) ---- */
#define RELAY_EXACT_INTEGER_LIMIT 9007199254740992LL /* 2^53: a double row holds integers up to it */

static inline int value_kind_is_real(int kind) { return kind == KIND_FLOAT64 || kind == KIND_FLOAT32; }
static inline int value_kind_is_boolean(int kind) {
    return kind == KIND_FMI2_BOOLEAN || kind == KIND_FMI3_BOOLEAN;
}

/* An integer or Boolean element exactly (a UInt64 keeps its bits: the planner connects it only
 * to a UInt64) */
static inline int64_t integer_element(int kind, const void *values, size_t i) {
    switch (kind) {
    case KIND_INT8: return ((const int8_t *)values)[i];
    case KIND_UINT8: return ((const uint8_t *)values)[i];
    case KIND_INT16: return ((const int16_t *)values)[i];
    case KIND_UINT16: return ((const uint16_t *)values)[i];
    case KIND_INT32: return ((const int32_t *)values)[i];
    case KIND_UINT32: return ((const uint32_t *)values)[i];
    case KIND_INT64: return ((const int64_t *)values)[i];
    case KIND_UINT64: return (int64_t)((const uint64_t *)values)[i];
    case KIND_FMI2_BOOLEAN: return ((const int *)values)[i] != 0;
    default: return ((const bool *)values)[i];
    }
}

/* An element as a double (Real values, and every recorded value) */
static inline double real_element(int kind, const void *values, size_t i) {
    switch (kind) {
    case KIND_FLOAT64: return ((const double *)values)[i];
    case KIND_FLOAT32: return ((const float *)values)[i];
    case KIND_UINT64: return (double)((const uint64_t *)values)[i];
    default: return (double)integer_element(kind, values, i);
    }
}

static inline void store_real_element(int kind, void *values, size_t j, double value) {
    if (kind == KIND_FLOAT32)
        ((float *)values)[j] = (float)value;
    else
        ((double *)values)[j] = value;
}

static inline void store_integer_element(int kind, void *values, size_t j, int64_t value) {
    switch (kind) {
    case KIND_INT8: ((int8_t *)values)[j] = (int8_t)value; break;
    case KIND_UINT8: ((uint8_t *)values)[j] = (uint8_t)value; break;
    case KIND_INT16: ((int16_t *)values)[j] = (int16_t)value; break;
    case KIND_UINT16: ((uint16_t *)values)[j] = (uint16_t)value; break;
    case KIND_INT32: ((int32_t *)values)[j] = (int32_t)value; break;
    case KIND_UINT32: ((uint32_t *)values)[j] = (uint32_t)value; break;
    case KIND_INT64: ((int64_t *)values)[j] = value; break;
    case KIND_UINT64: ((uint64_t *)values)[j] = (uint64_t)value; break;
    case KIND_FMI2_BOOLEAN: ((int *)values)[j] = value != 0; break;
    default: ((bool *)values)[j] = value != 0; break;
    }
}

/* master.transfer's move of one numeric element through its connection: a Real through
 * a * x + b in double (a Float32 end converts to and from the nearest float), an integer
 * exactly, a Boolean as true or false. 0 (nothing stored) when a Real value is NaN or
 * infinite. Compiled with -ffp-contract=off by both its users: a * x + b rounds twice, as in
 * Python. */
static inline int move_element(int source_kind, const void *source, size_t i, int target_kind, void *target,
                               size_t j, double a, double b) {
    if (value_kind_is_real(source_kind)) {
        double value = a * real_element(source_kind, source, i) + b;
        if (value - value != 0.0) return 0; /* NaN or Inf: x - x is 0 only for finite x */
        store_real_element(target_kind, target, j, value);
    } else if (value_kind_is_boolean(source_kind)) {
        store_integer_element(target_kind, target, j, integer_element(source_kind, source, i) != 0);
    } else {
        store_integer_element(target_kind, target, j, integer_element(source_kind, source, i));
    }
    return 1;
}

/* Whether point k of a run of ``steps`` steps has a row: every record_every-th, and the last. */
static inline int point_is_recorded(int64_t k, int64_t record_every, int64_t steps) {
    return k % record_every == 0 || k == steps;
}

/* Whether a recorded element cannot go into a row: not finite, or an integer beyond 2^53,
 * which a double would round. */
static inline int recorded_element_refused(int kind, const void *values, size_t i) {
    if (value_kind_is_real(kind)) {
        double value = real_element(kind, values, i);
        return value - value != 0.0;
    }
    if (kind == KIND_INT64) {
        int64_t value = ((const int64_t *)values)[i];
        return value > RELAY_EXACT_INTEGER_LIMIT || value < -RELAY_EXACT_INTEGER_LIMIT;
    }
    if (kind == KIND_UINT64) return ((const uint64_t *)values)[i] > RELAY_EXACT_INTEGER_LIMIT;
    return 0;
}

/* ---- what ended a block of points, and where: the compiled loop's (step_loop.c, kernel.py's
 * constants), which a relaying worker says in the same words ---- */
/* The failure kinds. A recorded value is "not finite" also when it is an integer beyond 2^53,
 * which a double row would round. */
enum { NO_FAILURE = 0, FMI_STATUS = 1, MOVED_VALUE_NOT_FINITE = 2, RECORDED_VALUE_NOT_FINITE = 3,
       INTERRUPTED = 4, TEXT_REFUSED = 5, OUT_OF_MEMORY = 6, OVERRUN = 7 };
/* which call failed (kernel.GET, SET, DO_STEP) */
enum { GET = 0, SET = 1, DO_STEP = 2 };
/* The parts of a communication point, in the order the loop runs them (kernel.PHASES) */
enum { POINT_TRANSFER, RECORDING, RECORDED_FINITE, STOPPING, STEPPING };

#ifdef __linux__
#define RELAY_AVAILABLE 1
#include <linux/futex.h>
#include <sched.h>
#include <sys/syscall.h>
#include <time.h>
#include <unistd.h>

/* What ended a worker's block (RelayWorker.failure_kind): the kernel's failure kinds, and
 * RELAY_STOPPED: it stopped for another (a failure there, an interrupt, the stop point). */
enum { RELAY_STOPPED = 100 };
#define RELAY_NO_STOP INT64_MAX

typedef struct {
    uint32_t interrupt;      /* the master: stop before the next doStep */
    uint32_t doorbell;       /* a worker rings it (one more) when it replies; the master sleeps on it */
    uint32_t master_asleep;
    uint32_t pad;
    int64_t stop_at;         /* no doStep from this point on (RELAY_NO_STOP: none) */
    unsigned char apart[64 - 24];
} RelayHeader;

typedef struct {             /* one worker's state: made ready by the master before each block, written
                              * by the worker in it (and by the master once the worker is lost) */
    uint32_t call;           /* GET / SET / DO_STEP + 1 while its FMU makes that call, else 0 */
    uint32_t kind;           /* the value kind of the call's port */
    int32_t port, phase, at;
    uint32_t stopped;        /* its block ended early */
    int64_t k;               /* the point of the call */
    int64_t since_ns;        /* CLOCK_MONOTONIC when the call began */
    int64_t rows;            /* the rows of the block it has written */
    int64_t reached;         /* the last point whose sets and recorded gets it has made (-1: none) */
    int64_t stepped;         /* the last point its FMU has stepped from */
    /* what ended its block early (step_loop.c's Failure, as it would say it) */
    int32_t failure_kind, fmu, function, status, terminate, move, failure_port, failure_phase, failure_at, pad;
    int64_t failure_k;
    double failure_reached;
    unsigned char moved[8];  /* a move's failure: the source's element (its bytes), for the message */
    unsigned char apart[192 - 128]; /* one worker's state on cache lines of its own */
} RelayWorker;

typedef struct {
    uint32_t written, taken;               /* point + 1 of the values written, taken */
    uint32_t consumer_asleep, producer_asleep;
    unsigned char apart[64 - 16];
    /* then the cells */
} RelaySlot;

typedef struct {
    int fmu, kind;
    size_t size;
    uint32_t *vr;
    unsigned char *values; /* the worker's copy (the master's plan: as it was sent) */
} RelayPort;

typedef struct {
    int source_port, source_index, target_port, target_index;
    double a, b;
    int slot, cell; /* where the value goes when the target is another FMU's (else -1) */
} RelayMove;

typedef struct {
    int first_read, read_count, first_write, write_count, first_move, move_count;
} RelayStage;

typedef struct {
    int stage_position, source, target; /* point stage (its place among the point's), FMUs */
    int cells;
    size_t offset;
} RelaySlotPlace;

typedef struct {
    int me, fmus, port_count;
    RelayPort *ports;
    int read_count, write_count, move_count, stage_count, point_count, step_count, recorded_count;
    int *reads, *writes, *point_stages, *stepping_fmus, *recorded;
    RelayMove *moves;
    RelayStage *stages;
    double start_time, step_size;
    int64_t steps, record_every, block_rows;
    /* the layout (relay_layout) */
    int slot_count;
    RelaySlotPlace *slots;
    size_t *row_offsets, *row_bytes; /* each FMU's row area, and one row of it */
    size_t *recorded_offsets;        /* each recorded port's place in its FMU's row */
    size_t size;
} RelayPlan;

static inline void relay_plan_free(RelayPlan *plan) {
    if (!plan) return;
    for (int p = 0; plan->ports && p < plan->port_count; p++) {
        free(plan->ports[p].vr);
        free(plan->ports[p].values);
    }
    free(plan->ports);
    free(plan->reads);
    free(plan->writes);
    free(plan->point_stages);
    free(plan->stepping_fmus);
    free(plan->recorded);
    free(plan->moves);
    free(plan->stages);
    free(plan->slots);
    free(plan->row_offsets);
    free(plan->row_bytes);
    free(plan->recorded_offsets);
    memset(plan, 0, sizeof *plan);
}

static inline size_t relay_round_up(size_t n) { return (n + 63) & ~(size_t)63; }

static inline RelayHeader *relay_header(void *region) { return (RelayHeader *)region; }
static inline RelayWorker *relay_worker(void *region, int fmu) {
    return (RelayWorker *)((unsigned char *)region + sizeof(RelayHeader)) + fmu;
}
static inline RelaySlot *relay_slot(void *region, const RelayPlan *plan, int slot) {
    return (RelaySlot *)((unsigned char *)region + plan->slots[slot].offset);
}
static inline unsigned char *relay_cells(void *region, const RelayPlan *plan, int slot) {
    return (unsigned char *)relay_slot(region, plan, slot) + sizeof(RelaySlot);
}
static inline unsigned char *relay_row(void *region, const RelayPlan *plan, int fmu, int64_t row) {
    return (unsigned char *)region + plan->row_offsets[fmu] + (size_t)row * plan->row_bytes[fmu];
}

/* The slots, cells and row areas of a decoded plan; 0 if memory ran out or it is inconsistent. */
static inline int relay_layout(RelayPlan *plan) {
    plan->slots = calloc((size_t)plan->move_count + 1, sizeof *plan->slots);
    plan->row_offsets = calloc((size_t)plan->fmus + 1, sizeof(size_t));
    plan->row_bytes = calloc((size_t)plan->fmus + 1, sizeof(size_t));
    plan->recorded_offsets = calloc((size_t)plan->recorded_count + 1, sizeof(size_t));
    if (!plan->slots || !plan->row_offsets || !plan->row_bytes || !plan->recorded_offsets) return 0;
    plan->slot_count = 0;
    for (int m = 0; m < plan->move_count; m++) plan->moves[m].slot = plan->moves[m].cell = -1;
    for (int s = 0; s < plan->point_count; s++) {
        const RelayStage *stage = &plan->stages[plan->point_stages[s]];
        for (int m = stage->first_move; m < stage->first_move + stage->move_count; m++) {
            RelayMove *move = &plan->moves[m];
            int source = plan->ports[move->source_port].fmu, target = plan->ports[move->target_port].fmu;
            if (source == target) continue;
            int slot = 0;
            while (slot < plan->slot_count && !(plan->slots[slot].stage_position == s &&
                                                plan->slots[slot].source == source && plan->slots[slot].target == target))
                slot++;
            if (slot == plan->slot_count) {
                plan->slots[slot] = (RelaySlotPlace){s, source, target, 0, 0};
                plan->slot_count++;
            }
            move->slot = slot;
            move->cell = plan->slots[slot].cells++;
        }
    }
    size_t at = sizeof(RelayHeader) + (size_t)plan->fmus * sizeof(RelayWorker);
    for (int slot = 0; slot < plan->slot_count; slot++) {
        plan->slots[slot].offset = at;
        at += relay_round_up(sizeof(RelaySlot) + 8 * (size_t)plan->slots[slot].cells);
    }
    for (int r = 0; r < plan->recorded_count; r++) {
        const RelayPort *port = &plan->ports[plan->recorded[r]];
        plan->recorded_offsets[r] = plan->row_bytes[port->fmu];
        plan->row_bytes[port->fmu] += port->size * KIND_SIZE[port->kind];
    }
    for (int f = 0; f < plan->fmus; f++) {
        plan->row_offsets[f] = at;
        at += relay_round_up(plan->row_bytes[f] * (size_t)plan->block_rows);
    }
    plan->size = at;
    return 1;
}

/* The plan from its bytes (the layout made too); 0 if it is malformed or memory ran out. A
 * reader of protocol.h's Buffer: ``take`` gives NULL past the end. */
#define RELAY_TAKE(type, into) do { const void *at_ = take(in, sizeof(type)); if (!at_) return 0; \
                                    memcpy(&(into), at_, sizeof(type)); } while (0)
static inline int relay_take_ints(Buffer *in, int **into, int *count, int limit) {
    uint32_t n;
    RELAY_TAKE(uint32_t, n);
    if (n > (uint32_t)limit) return 0;
    *count = (int)n;
    *into = calloc((size_t)n + 1, sizeof(int));
    if (!*into) return 0;
    for (uint32_t i = 0; i < n; i++) RELAY_TAKE(int32_t, (*into)[i]);
    return 1;
}

static inline int relay_plan_decode(Buffer *in, RelayPlan *plan) {
    enum { LIMIT = 1 << 20 };
    uint32_t u;
    memset(plan, 0, sizeof *plan);
    RELAY_TAKE(uint32_t, u); plan->me = (int)u;
    RELAY_TAKE(uint32_t, u); plan->fmus = (int)u;
    RELAY_TAKE(uint32_t, u); plan->port_count = (int)u;
    if (plan->fmus < 1 || plan->fmus > LIMIT || plan->me >= plan->fmus || plan->port_count > LIMIT) return 0;
    plan->ports = calloc((size_t)plan->port_count + 1, sizeof *plan->ports);
    if (!plan->ports) return 0;
    for (int p = 0; p < plan->port_count; p++) {
        RelayPort *port = &plan->ports[p];
        int32_t fmu, kind;
        uint64_t size;
        RELAY_TAKE(int32_t, fmu);
        RELAY_TAKE(int32_t, kind);
        RELAY_TAKE(uint64_t, size);
        if (fmu < 0 || fmu >= plan->fmus || kind < 0 || kind >= KIND_STRING || size > LIMIT) return 0;
        port->fmu = fmu;
        port->kind = kind;
        port->size = (size_t)size;
        port->vr = calloc(port->size + 1, sizeof(uint32_t));
        port->values = calloc(port->size + 1, 8);
        if (!port->vr || !port->values) return 0;
        const void *vr = take(in, port->size * sizeof(uint32_t));
        const void *values = take(in, port->size * KIND_SIZE[kind]);
        if (!vr || !values) return 0;
        memcpy(port->vr, vr, port->size * sizeof(uint32_t));
        memcpy(port->values, values, port->size * KIND_SIZE[kind]);
    }
    if (!relay_take_ints(in, &plan->reads, &plan->read_count, LIMIT) ||
        !relay_take_ints(in, &plan->writes, &plan->write_count, LIMIT))
        return 0;
    RELAY_TAKE(uint32_t, u);
    if (u > LIMIT) return 0;
    plan->move_count = (int)u;
    plan->moves = calloc((size_t)plan->move_count + 1, sizeof *plan->moves);
    if (!plan->moves) return 0;
    for (int m = 0; m < plan->move_count; m++) {
        RelayMove *move = &plan->moves[m];
        int32_t indices[4];
        for (int i = 0; i < 4; i++) RELAY_TAKE(int32_t, indices[i]);
        RELAY_TAKE(double, move->a);
        RELAY_TAKE(double, move->b);
        move->source_port = indices[0];
        move->source_index = indices[1];
        move->target_port = indices[2];
        move->target_index = indices[3];
        if (move->source_port < 0 || move->source_port >= plan->port_count || move->target_port < 0 ||
            move->target_port >= plan->port_count || move->source_index < 0 ||
            (size_t)move->source_index >= plan->ports[move->source_port].size || move->target_index < 0 ||
            (size_t)move->target_index >= plan->ports[move->target_port].size)
            return 0;
    }
    RELAY_TAKE(uint32_t, u);
    if (u > LIMIT) return 0;
    plan->stage_count = (int)u;
    plan->stages = calloc((size_t)plan->stage_count + 1, sizeof *plan->stages);
    if (!plan->stages) return 0;
    for (int s = 0; s < plan->stage_count; s++) {
        int32_t fields[6];
        for (int i = 0; i < 6; i++) RELAY_TAKE(int32_t, fields[i]);
        RelayStage *stage = &plan->stages[s];
        *stage = (RelayStage){fields[0], fields[1], fields[2], fields[3], fields[4], fields[5]};
        if (stage->first_read < 0 || stage->read_count < 0 || stage->first_read + stage->read_count > plan->read_count ||
            stage->first_write < 0 || stage->write_count < 0 ||
            stage->first_write + stage->write_count > plan->write_count || stage->first_move < 0 ||
            stage->move_count < 0 || stage->first_move + stage->move_count > plan->move_count)
            return 0;
    }
    if (!relay_take_ints(in, &plan->point_stages, &plan->point_count, LIMIT) ||
        !relay_take_ints(in, &plan->stepping_fmus, &plan->step_count, LIMIT) ||
        !relay_take_ints(in, &plan->recorded, &plan->recorded_count, LIMIT))
        return 0;
    for (int i = 0; i < plan->read_count; i++) if (plan->reads[i] < 0 || plan->reads[i] >= plan->port_count) return 0;
    for (int i = 0; i < plan->write_count; i++) if (plan->writes[i] < 0 || plan->writes[i] >= plan->port_count) return 0;
    for (int i = 0; i < plan->point_count; i++)
        if (plan->point_stages[i] < 0 || plan->point_stages[i] >= plan->stage_count) return 0;
    for (int i = 0; i < plan->step_count; i++)
        if (plan->stepping_fmus[i] < 0 || plan->stepping_fmus[i] >= plan->fmus) return 0;
    for (int i = 0; i < plan->recorded_count; i++)
        if (plan->recorded[i] < 0 || plan->recorded[i] >= plan->port_count) return 0;
    RELAY_TAKE(double, plan->start_time);
    RELAY_TAKE(double, plan->step_size);
    RELAY_TAKE(int64_t, plan->steps);
    RELAY_TAKE(int64_t, plan->record_every);
    RELAY_TAKE(int64_t, plan->block_rows);
    if (plan->record_every < 1 || plan->block_rows < 1 || plan->block_rows > LIMIT || plan->steps < 0) return 0;
    return relay_layout(plan);
}
#undef RELAY_TAKE

static inline long long relay_now_ns(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (long long)t.tv_sec * 1000000000LL + t.tv_nsec;
}

static inline void relay_wake(uint32_t *word) { syscall(SYS_futex, word, FUTEX_WAKE, 1 << 30, NULL, NULL, 0); }

/* Wait until ``*word`` equals ``want``: spin up to ``spin_ns`` (a pause each look, sched_yield
 * between rounds), then sleep on the futex in slices of ``slice_ns``, ``*asleep`` said first
 * (the writer wakes only a sleeper). Between rounds and slices ``give_up(argument)`` may end
 * the wait: its nonzero value is returned (the word is looked at once more first). 0: the
 * word is there. */
static inline int relay_wait(uint32_t *word, uint32_t want, uint32_t *asleep, long long spin_ns, long long slice_ns,
                             int (*give_up)(void *), void *argument) {
    if (__atomic_load_n(word, __ATOMIC_ACQUIRE) == want) return 0;
    long long start = relay_now_ns(), now = start;
    while (now - start < spin_ns) {
        for (int look = 0; look < 16; look++) {
            if (__atomic_load_n(word, __ATOMIC_ACQUIRE) == want) return 0;
#if defined(__x86_64__) || defined(__i386__)
            __builtin_ia32_pause();
#elif defined(__aarch64__)
            __asm__ volatile("yield");
#endif
        }
        sched_yield();
        int why = give_up(argument);
        if (why) return __atomic_load_n(word, __ATOMIC_ACQUIRE) == want ? 0 : why;
        now = relay_now_ns();
    }
    for (;;) {
        __atomic_store_n(asleep, 1, __ATOMIC_SEQ_CST);
        uint32_t seen = __atomic_load_n(word, __ATOMIC_SEQ_CST);
        if (seen != want) {
            struct timespec limit = {(time_t)(slice_ns / 1000000000LL), (long)(slice_ns % 1000000000LL)};
            syscall(SYS_futex, word, FUTEX_WAIT, seen, &limit, NULL, 0);
        }
        __atomic_store_n(asleep, 0, __ATOMIC_SEQ_CST);
        if (__atomic_load_n(word, __ATOMIC_ACQUIRE) == want) return 0;
        int why = give_up(argument);
        if (why) return __atomic_load_n(word, __ATOMIC_ACQUIRE) == want ? 0 : why;
    }
}

/* Set ``*word`` to ``value`` and wake its sleeper, if it said it sleeps. */
static inline void relay_post(uint32_t *word, uint32_t value, uint32_t *asleep) {
    __atomic_store_n(word, value, __ATOMIC_SEQ_CST);
    if (__atomic_load_n(asleep, __ATOMIC_SEQ_CST)) relay_wake(word);
}

/* Lower the region's stop point to ``k``. */
static inline void relay_stop_at(void *region, int64_t k) {
    int64_t *stop_at = &relay_header(region)->stop_at, now = __atomic_load_n(stop_at, __ATOMIC_ACQUIRE);
    while (k < now && !__atomic_compare_exchange_n(stop_at, &now, k, 0, __ATOMIC_SEQ_CST, __ATOMIC_ACQUIRE)) {}
}

/* A worker's block ended early: the others see it (its slots' waiters are woken to look). */
static inline void relay_mark_stopped(void *region, const RelayPlan *plan, int fmu) {
    __atomic_store_n(&relay_worker(region, fmu)->stopped, 1, __ATOMIC_SEQ_CST);
    for (int slot = 0; slot < plan->slot_count; slot++) {
        RelaySlot *s = relay_slot(region, plan, slot);
        relay_wake(&s->written);
        relay_wake(&s->taken);
    }
}
#endif

#endif
