/* The message stream between the isolation proxy (proxy.c, loaded by the master in place of an
 * FMU's binary) and the worker (worker.c, the process that loads the FMU's binary).
 *
 * Transport: a byte stream (a Unix socket pair, the worker's end as a file descriptor; or a TCP
 * connection: a Windows worker under Wine, a served FMU), carrying messages. A message is a 4-byte little-endian length n
 * and n bytes of body. A local worker on Linux also shares a region of memory with the proxy
 * (a memfd, SharedRegion below): a message's body goes into its direction's lane and a counter
 * says it is there; the receiver spins for it a bounded time (pause; sched_yield between
 * rounds, so that the process it waits for gets a core they share), then sleeps on a futex on
 * that counter, which the sender wakes only when the receiver said it sleeps. The stream is
 * kept: a body too large for its lane follows its notice on the stream, and a receiver that
 * waits looks at the stream every millisecond, spinning or asleep (a worker with no request
 * less and less often, up to every 100 ms), so that a peer that ends (crash, exit, kill: the
 * stream closes) is seen at once, and a reply's time limit holds while it spins as while it
 * sleeps. The spin adapts: a receiver whose messages come later than it lasts stops spinning
 * until one comes in time. Only channel_send / channel_receive touch the stream and the
 * region: the rest of the proxy and the worker read and write bodies (Buffer).
 *
 * Request body: u32 count, then `count` calls, each u32 op and its arguments (below). The
 * worker makes the calls in order and stops after the first whose status is fmi2Error /
 * fmi3Error or worse. Batching: the proxy sends the set calls it buffered, the call the master
 * made, and after a doStep the get calls the master made after the previous doStep, as one
 * request: one exchange per FMU and step; gets the master deferred to the doStep (values it
 * records) go right before the DO_STEP, after the sets.
 * Reply body: u32 nlogs, nlogs × (i32 status, text category, text message) -- what the FMU
 * logged during the calls, in order --, u32 done (the calls made), done × (i32 status, results).
 *
 * Scalars are little-endian (both ends run on one machine); a text is u32 length (0xFFFFFFFF:
 * a null pointer), then its bytes and a NUL. A value array of kind k is nvalues × SIZE[k]
 * bytes, or for a String nvalues texts.
 *
 *   op               arguments                                               results
 *   INSTANTIATE2     text name, i32 type, text guid, text resources,          -
 *                    i32 visible, i32 loggingOn
 *   INSTANTIATE3     text name, text token, text resources, i32 visible,      -
 *                    i32 loggingOn
 *   FREE             -                                                       - (the worker ends)
 *   SIMPLE           u32 which (SIMPLE_*)                                    -
 *   EXPERIMENT       i32 toleranceDefined, f64 tolerance, f64 start,          -
 *                    i32 stopDefined, f64 stop (fmi2SetupExperiment /
 *                    fmi3EnterInitializationMode)
 *   GET              u32 kind, u64 nvr, nvr × u32 vr, u64 nvalues            values
 *   SET              u32 kind, u64 nvr, nvr × u32 vr, u64 nvalues, values    -
 *   DO_STEP          f64 time, f64 step, i32 noSetFMUStatePriorToCurrentPoint FMI 3: i32 event,
 *                                                                            i32 terminate, i32 early,
 *                                                                            f64 lastSuccessfulTime
 *   GET_STATE        u64 state (0: a new one)                                u64 state
 *   SET_STATE        u64 state                                               -
 *   FREE_STATE       u64 state                                               -
 *   SERIALIZE        u64 state                                               u64 n, n bytes
 *   DESERIALIZE      u64 n, n bytes                                          u64 state
 *   STATUS           u32 type (STATUS_*), i32 which (fmi2StatusKind)         i32 / f64 / text
 *   DEBUG_LOGGING    i32 on, u64 n, n × text                                 -
 *   CANCEL           -                                                       -
 *
 * Model Exchange (the master integrates the FMU: orchestrate.master.model_exchange). SET_TIME
 * and SET_STATES are buffered as the sets are, so one right-hand side (time, states,
 * derivatives) is one exchange; SIMPLE also enters event and continuous-time mode.
 *   INSTANTIATE3_ME  text name, text token, text resources, i32 visible,      -
 *                    i32 loggingOn (fmi3InstantiateModelExchange; FMI 2.0:
 *                    INSTANTIATE2 of type fmi2ModelExchange)
 *   SET_TIME         f64 time                                                -
 *   SET_STATES       u64 n, n × f64 (fmi2/3SetContinuousStates)              -
 *   ME_GET           u32 which (ME_*), u64 n                                 n × f64
 *   UPDATE_DISCRETE  - (fmi2NewDiscreteStates / fmi3UpdateDiscreteStates)    i32 needed, i32 terminate,
 *                                                                            i32 nominalsChanged,
 *                                                                            i32 valuesChanged,
 *                                                                            i32 nextDefined, f64 next
 *   COMPLETED_STEP   i32 noSetFMUStatePriorToCurrentPoint                    i32 enterEventMode,
 *                                                                            i32 terminate
 *   ME_COUNT         u32 which (0: continuous states, 1: event indicators;   u64 n
 *                    fmi3GetNumberOf...)
 *
 * The relay (relay.h; a local Linux worker only):
 *   RELAY_PLAN       u32 me, u64 at, u64 n: the plan is the n bytes at ``at`` -
 *                    of the relay's region (relay.h), whose descriptor the
 *                    stream carries ahead of the request (one byte, SCM_RIGHTS);
 *                    ``me``: the place of the worker's FMU among the plan's
 *   RELAY_RUN        i64 first, i64 last: run points first .. last            -
 *                    (relay.h says how; its state is in the region)
 *
 * A served FMU (the worker's listen mode, listen.h; orchestrate.master.isolation.remote is the
 * master's end) first takes a hello: text HELLO_MAGIC, u32 HELLO_VERSION, u32 purpose
 * (HELLO_DESCRIBE: the modelDescription.xml only, the connection closed then; HELLO_SERVE: the
 * requests above follow), text token (null: none). Its reply: u32 accepted (0 or 1), text why
 * (refused) or "ok", u64 n, n bytes of the FMU's modelDescription.xml (accepted).
 */
#ifndef ORCHESTRATE_ISOLATION_PROTOCOL_H
#define ORCHESTRATE_ISOLATION_PROTOCOL_H

#include <errno.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#ifdef _WIN32
#include <winsock2.h>
#else
#include <sys/socket.h>
#include <sys/time.h>
#include <sys/uio.h>
#include <unistd.h>
#endif

enum {
    OP_INSTANTIATE2 = 1, OP_INSTANTIATE3, OP_FREE, OP_SIMPLE, OP_EXPERIMENT, OP_GET, OP_SET, OP_DO_STEP,
    OP_GET_STATE, OP_SET_STATE, OP_FREE_STATE, OP_SERIALIZE, OP_DESERIALIZE, OP_STATUS, OP_DEBUG_LOGGING,
    OP_CANCEL
};
/* Model Exchange calls (the table above) */
enum {
    OP_INSTANTIATE3_ME = OP_CANCEL + 1, OP_SET_TIME, OP_SET_STATES, OP_ME_GET, OP_UPDATE_DISCRETE, OP_COMPLETED_STEP,
    OP_ME_COUNT
};
/* The relay (relay.h): the worker runs blocks of points itself, passing values to the other workers */
enum { OP_RELAY_PLAN = OP_ME_COUNT + 1, OP_RELAY_RUN };
/* ME_GET: the vectors of real numbers a Model Exchange FMU gives */
enum { ME_DERIVATIVES, ME_EVENT_INDICATORS, ME_STATES, ME_NOMINALS, ME_GET_COUNT };
/* SIMPLE calls: (instance) -> status */
enum {
    SIMPLE_ENTER_INITIALIZATION, SIMPLE_EXIT_INITIALIZATION, SIMPLE_TERMINATE, SIMPLE_RESET,
    SIMPLE_ENTER_EVENT_MODE, SIMPLE_ENTER_CONTINUOUS_TIME_MODE, SIMPLE_COUNT
};
/* fmi2Get<Type>Status */
enum { STATUS_STATUS, STATUS_REAL, STATUS_INTEGER, STATUS_BOOLEAN, STATUS_STRING };

/* Value kinds, as orchestrate.master.steps.VALUE_KINDS numbers them. */
enum {
    KIND_FLOAT64, KIND_FLOAT32, KIND_INT8, KIND_UINT8, KIND_INT16, KIND_UINT16, KIND_INT32, KIND_UINT32,
    KIND_INT64, KIND_UINT64, KIND_FMI2_BOOLEAN, KIND_FMI3_BOOLEAN, KIND_STRING, KIND_COUNT
};
static const size_t KIND_SIZE[KIND_COUNT] = {8, 4, 1, 1, 2, 2, 4, 4, 8, 8, sizeof(int), 1, sizeof(char *)};
/* A kind's FMI type name, as fmi<2|3>Get<name> and Set<name> spell it; NULL: not of that version. */
static const char *const KIND_NAMES[2][KIND_COUNT] = {
    {"Real", 0, 0, 0, 0, 0, "Integer", 0, 0, 0, "Boolean", 0, "String"},
    {"Float64", "Float32", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64", 0, "Boolean",
     "String"}};

/* FMI 2.0's fmi2EventInfo (fmi2NewDiscreteStates), which both ends pass on */
typedef struct {
    int needed, terminate, nominals_changed, values_changed, next_defined;
    double next;
} Fmi2EventInfo;

#define NULL_TEXT 0xFFFFFFFFu
/* The worker's exit status when it cannot load the FMU's binary (before any request). */
#define UNLOADABLE 125
#define MAX_MESSAGE (1u << 30)

#define HELLO_MAGIC "orchestrate-remote"
#define HELLO_VERSION 1u
enum { HELLO_DESCRIBE = 1, HELLO_SERVE = 2 };

typedef struct {
    unsigned char *data;
    size_t size, capacity, read; /* bytes held, room, bytes taken so far */
    int short_read;              /* a take ran past the end */
} Buffer;

static inline int buffer_reserve(Buffer *b, size_t more) {
    if (b->size + more <= b->capacity) return 0;
    size_t capacity = b->capacity ? b->capacity : 256;
    while (capacity < b->size + more) capacity *= 2;
    unsigned char *grown = realloc(b->data, capacity);
    if (!grown) return -1;
    b->data = grown;
    b->capacity = capacity;
    return 0;
}

static inline void buffer_clear(Buffer *b) { b->size = b->read = 0; b->short_read = 0; }
static inline void buffer_free(Buffer *b) { free(b->data); memset(b, 0, sizeof *b); }

static inline void put(Buffer *b, const void *bytes, size_t n) {
    if (n == 0 || buffer_reserve(b, n)) return;
    memcpy(b->data + b->size, bytes, n);
    b->size += n;
}
static inline void put_u32(Buffer *b, uint32_t v) { put(b, &v, 4); }
static inline void put_i32(Buffer *b, int32_t v) { put(b, &v, 4); }
static inline void put_u64(Buffer *b, uint64_t v) { put(b, &v, 8); }
static inline void put_f64(Buffer *b, double v) { put(b, &v, 8); }
static inline void put_text(Buffer *b, const char *text) {
    if (!text) { put_u32(b, NULL_TEXT); return; }
    uint32_t n = (uint32_t)strlen(text);
    put_u32(b, n);
    put(b, text, n);
    put(b, "", 1);
}

static inline const void *take(Buffer *b, size_t n) {
    if (b->short_read || b->size - b->read < n) { b->short_read = 1; return NULL; }
    const void *at = b->data + b->read;
    b->read += n;
    return at;
}
static inline uint32_t take_u32(Buffer *b) { uint32_t v = 0; const void *p = take(b, 4); if (p) memcpy(&v, p, 4); return v; }
static inline int32_t take_i32(Buffer *b) { int32_t v = 0; const void *p = take(b, 4); if (p) memcpy(&v, p, 4); return v; }
static inline uint64_t take_u64(Buffer *b) { uint64_t v = 0; const void *p = take(b, 8); if (p) memcpy(&v, p, 8); return v; }
static inline double take_f64(Buffer *b) { double v = 0; const void *p = take(b, 8); if (p) memcpy(&v, p, 8); return v; }
/* a text inside the buffer (valid while it is), or NULL */
static inline const char *take_text(Buffer *b) {
    uint32_t n = take_u32(b);
    if (n == NULL_TEXT || b->short_read) return NULL;
    const char *text = take(b, (size_t)n + 1);
    return text;
}

/* Values of a kind: numbers as bytes, texts one by one. */
static inline void put_values(Buffer *b, int kind, const void *values, size_t n) {
    if (kind == KIND_STRING) {
        const char *const *texts = values;
        for (size_t i = 0; i < n; i++) put_text(b, texts[i]);
    } else {
        put(b, values, n * KIND_SIZE[kind]);
    }
}

/* ---- transport: the only functions that touch the stream or the shared region ---- */

#if defined(__linux__) && !defined(_WIN32)
#define CHANNEL_SHARED 1
#include <linux/futex.h>
#include <poll.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <sys/syscall.h>
#include <time.h>

/* The shared region of a local worker (Linux): a header, then one lane each way. A lane's
 * ``posted`` counts the messages sent that way and is the futex word its receiver sleeps on;
 * ``asleep`` says the receiver sleeps there or is about to (the sender calls futex_wake only
 * then); ``size`` is the last message's body size, or ON_STREAM: the body follows on the
 * stream (larger than the lane). One message is in flight each way at a time (a request,
 * then its reply), so a sender never overwrites a body its receiver has not taken. */
typedef struct {
    uint32_t posted, asleep, size;
    /* the worker's lane (to_proxy) only: ``making`` is the call of the request it makes now
     * (1, 2, ...; 0: none yet), and ``checkpoint`` the size of the reply so far that it wrote
     * into the lane's body before a doStep that follows gets and before a get that follows a
     * doStep (ON_STREAM: none), so that what those gets and the doStep returned, and which
     * call a crash or a hang happened in, outlive the worker */
    uint32_t making, checkpoint;
    unsigned char apart[64 - 20]; /* the lanes' words on cache lines of their own */
} Lane;
typedef struct {
    uint32_t capacity; /* body bytes of a lane */
    uint32_t spin_us;  /* how long a receiver spins before it sleeps */
    unsigned char apart[64 - 8];
    Lane to_worker, to_proxy;
    /* then capacity bytes of the request's body, capacity bytes of the reply's */
} SharedRegion;
#define ON_STREAM 0xFFFFFFFFu
#define SHARED_CAPACITY 65536u
#define SHARED_SPIN_US 50u
/* A wait that ends within this many spins (a sleep included: a futex wake-up may take tens of
 * microseconds) restores the whole spin; a longer one halves it. */
#define SPIN_RESTORED_WITHIN 4
/* A sleeping receiver looks whether its peer is gone (the stream closed) this often: the
 * proxy every millisecond, the worker from 1 ms doubling up to 100 ms while it has no request. */
#define LIVENESS_NS 1000000LL
#define IDLE_LIVENESS_NS 100000000LL
#endif

typedef struct {
#ifdef _WIN32
    SOCKET fd;
#else
    int fd;
#endif
    Buffer ahead; /* bytes received beyond the last message */
    int timeout_ms; /* a reply's time limit (<= 0: none) */
#ifdef CHANNEL_SHARED
    SharedRegion *shared; /* NULL: the stream carries every message */
    Lane *in, *out;
    unsigned char *in_body, *out_body;
    uint32_t received;   /* messages taken from ``in`` */
    long long spin_ns;   /* how long the next wait spins: the region's spin_us while waits end
                          * within it, halved after each that outlasts it */
    int idle;            /* the worker's end: sleeps longer between looks at the stream */
#endif
} Channel;

enum { CHANNEL_OK = 0, CHANNEL_CLOSED = -1, CHANNEL_TIMEOUT = -2 };

/* A reply's time limit in milliseconds (<= 0: none), as the socket's receive timeout: no
 * system call per message is spent on it. */
static inline void channel_timeout(Channel *c, int ms) {
    if (ms <= 0) return;
    c->timeout_ms = ms;
#ifdef _WIN32
    DWORD limit = (DWORD)ms;
    setsockopt(c->fd, SOL_SOCKET, SO_RCVTIMEO, (const char *)&limit, sizeof limit);
#else
    struct timeval limit = {ms / 1000, (ms % 1000) * 1000};
    setsockopt(c->fd, SOL_SOCKET, SO_RCVTIMEO, &limit, sizeof limit);
#endif
}

/* The length and the body in one write. */
static inline int stream_send(Channel *c, const Buffer *body) {
    uint32_t n = (uint32_t)body->size;
    unsigned char header[4];
    memcpy(header, &n, 4);
#ifdef _WIN32
    WSABUF parts[2] = {{4, (char *)header}, {(ULONG)body->size, (char *)body->data}};
    DWORD sent = 0;
    if (WSASend(c->fd, parts, 2, &sent, 0, NULL, NULL) != 0 || sent != 4 + body->size) return CHANNEL_CLOSED;
    return CHANNEL_OK;
#else
    struct iovec parts[2] = {{header, 4}, {body->data, body->size}};
    struct msghdr message = {0};
    message.msg_iov = parts;
    message.msg_iovlen = 2;
    size_t left = 4 + body->size;
    while (left) {
        ssize_t done = sendmsg(c->fd, &message, MSG_NOSIGNAL);
        if (done < 0 && errno == EINTR) continue;
        if (done <= 0) return CHANNEL_CLOSED;
        left -= (size_t)done;
        while (done > 0 && message.msg_iovlen) { /* a partial write: skip what went */
            size_t part = message.msg_iov[0].iov_len < (size_t)done ? message.msg_iov[0].iov_len : (size_t)done;
            message.msg_iov[0].iov_base = (char *)message.msg_iov[0].iov_base + part;
            message.msg_iov[0].iov_len -= part;
            done -= (ssize_t)part;
            if (message.msg_iov[0].iov_len == 0) { message.msg_iov++; message.msg_iovlen--; }
        }
    }
    return CHANNEL_OK;
#endif
}

/* Receive until ``ahead`` holds ``n`` bytes (as many as come at once). */
static inline int channel_fill(Channel *c, size_t n) {
    while (c->ahead.size < n) {
        if (buffer_reserve(&c->ahead, (n > 65536 ? n : 65536) - c->ahead.size)) return CHANNEL_CLOSED;
#ifdef _WIN32
        int done = recv(c->fd, (char *)c->ahead.data + c->ahead.size, (int)(c->ahead.capacity - c->ahead.size), 0);
        if (done < 0 && WSAGetLastError() == WSAETIMEDOUT) return CHANNEL_TIMEOUT;
#else
        ssize_t done = recv(c->fd, c->ahead.data + c->ahead.size, c->ahead.capacity - c->ahead.size, 0);
        if (done < 0 && errno == EINTR) continue;
        if (done < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) return CHANNEL_TIMEOUT;
#endif
        if (done <= 0) return CHANNEL_CLOSED;
        c->ahead.size += (size_t)done;
    }
    return CHANNEL_OK;
}

/* The next message on the stream into ``body``. */
static inline int stream_receive(Channel *c, Buffer *body) {
    uint32_t n;
    int got = channel_fill(c, 4);
    if (got) return got;
    memcpy(&n, c->ahead.data, 4);
    if (n > MAX_MESSAGE) return CHANNEL_CLOSED;
    got = channel_fill(c, 4 + (size_t)n);
    if (got) return got;
    buffer_clear(body);
    put(body, c->ahead.data + 4, n);
    if (body->size != n) return CHANNEL_CLOSED;
    c->ahead.size -= 4 + (size_t)n;
    memmove(c->ahead.data, c->ahead.data + 4 + n, c->ahead.size);
    return CHANNEL_OK;
}

#ifdef CHANNEL_SHARED
static inline long long channel_now_ns(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (long long)t.tv_sec * 1000000000LL + t.tv_nsec;
}

static inline void channel_pause(void) {
#if defined(__x86_64__) || defined(__i386__)
    __builtin_ia32_pause();
#elif defined(__aarch64__)
    __asm__ volatile("yield");
#endif
}

static inline size_t shared_size(uint32_t capacity) { return sizeof(SharedRegion) + 2 * (size_t)capacity; }

/* Use the region ``memory`` (shared_size(its capacity) bytes): the proxy's end or the worker's. */
static inline void channel_share(Channel *c, void *memory, int worker) {
    SharedRegion *region = memory;
    unsigned char *bodies = (unsigned char *)(region + 1);
    c->shared = region;
    c->in = worker ? &region->to_worker : &region->to_proxy;
    c->out = worker ? &region->to_proxy : &region->to_worker;
    c->in_body = worker ? bodies : bodies + region->capacity;
    c->out_body = worker ? bodies + region->capacity : bodies;
    c->received = 0; /* a fresh region: a message may be there before the worker maps it */
    c->spin_ns = (long long)region->spin_us * 1000;
    c->idle = worker;
}

/* Whether the peer has closed the stream (it ended: a crash, exit, kill, or the proxy gone). */
static inline int peer_gone(Channel *c) {
    struct pollfd watched = {c->fd, POLLIN, 0};
    return poll(&watched, 1, 0) > 0 && (watched.revents & (POLLHUP | POLLERR));
}

/* Wait for the next message on ``in``: spin up to the region's spin_us (a pause each look,
 * sched_yield between rounds, so that a process we wait for on our core gets it), then sleep
 * on the futex in slices, looking between them whether the peer is gone and the time limit
 * passed. Adaptive: where messages come later than the spin would last (a worker of many
 * that the master steps one after another), the spin shrinks and the receiver sleeps at once,
 * leaving the cores to those that compute; one message in time restores it. */
static inline int shared_wait_for(Channel *c, long long start);
static inline int shared_wait(Channel *c) {
    if (__atomic_load_n(&c->in->posted, __ATOMIC_ACQUIRE) != c->received) return CHANNEL_OK;
    long long start = channel_now_ns(), longest = (long long)c->shared->spin_us * 1000;
    int got = shared_wait_for(c, start);
    if (channel_now_ns() - start <= SPIN_RESTORED_WITHIN * longest) c->spin_ns = longest;
    else c->spin_ns /= 2;
    return got;
}

static inline int shared_wait_for(Channel *c, long long start) {
    uint32_t seen = c->received, *posted = &c->in->posted;
    long long now = start, deadline = c->timeout_ms > 0 ? start + c->timeout_ms * 1000000LL : 0;
    long long spin = c->spin_ns, looked = start;
    for (int round = 0; now - start < spin; round++) {
        for (int look = 0; look < 16; look++) {
            if (__atomic_load_n(posted, __ATOMIC_ACQUIRE) != seen) return CHANNEL_OK;
            channel_pause();
        }
        if (round >= 0) sched_yield();
        now = channel_now_ns();
        if (deadline && now >= deadline) return CHANNEL_TIMEOUT;
        if (now - looked >= LIVENESS_NS) { /* a long spin looks at the stream as a sleep does */
            looked = now;
            if (peer_gone(c)) return __atomic_load_n(posted, __ATOMIC_ACQUIRE) != seen ? CHANNEL_OK : CHANNEL_CLOSED;
        }
    }
    long long slice = LIVENESS_NS;
    for (;;) {
        __atomic_store_n(&c->in->asleep, 1, __ATOMIC_SEQ_CST);
        if (__atomic_load_n(posted, __ATOMIC_SEQ_CST) == seen) {
            long long wait = slice;
            if (deadline && deadline - now < wait) wait = deadline - now > 0 ? deadline - now : 0;
            struct timespec limit = {(time_t)(wait / 1000000000LL), (long)(wait % 1000000000LL)};
            syscall(SYS_futex, posted, FUTEX_WAIT, seen, &limit, NULL, 0);
        }
        __atomic_store_n(&c->in->asleep, 0, __ATOMIC_SEQ_CST);
        if (__atomic_load_n(posted, __ATOMIC_ACQUIRE) != seen) return CHANNEL_OK;
        if (peer_gone(c)) return __atomic_load_n(posted, __ATOMIC_ACQUIRE) != seen ? CHANNEL_OK : CHANNEL_CLOSED;
        now = channel_now_ns();
        if (deadline && now >= deadline) return CHANNEL_TIMEOUT;
        if (c->idle && slice < IDLE_LIVENESS_NS) slice *= 2;
    }
}

static inline int shared_send(Channel *c, const Buffer *body) {
    int on_stream = body->size > c->shared->capacity;
    c->out->size = on_stream ? ON_STREAM : (uint32_t)body->size;
    if (!on_stream && body->size) memcpy(c->out_body, body->data, body->size);
    __atomic_add_fetch(&c->out->posted, 1, __ATOMIC_SEQ_CST);
    if (__atomic_load_n(&c->out->asleep, __ATOMIC_SEQ_CST))
        syscall(SYS_futex, &c->out->posted, FUTEX_WAKE, 1, NULL, NULL, 0);
    /* a body too large for the lane after the notice: the receiver reads it as it comes */
    return on_stream ? stream_send(c, body) : CHANNEL_OK;
}

static inline int shared_receive(Channel *c, Buffer *body) {
    int got = shared_wait(c);
    if (got) return got;
    c->received++;
    uint32_t n = c->in->size;
    if (n == ON_STREAM) return stream_receive(c, body);
    buffer_clear(body);
    put(body, c->in_body, n);
    return body->size == n ? CHANNEL_OK : CHANNEL_CLOSED;
}
#endif

/* Send a message: by the shared region where there is one, else on the stream. */
static inline int channel_send(Channel *c, const Buffer *body) {
#ifdef CHANNEL_SHARED
    if (c->shared) return shared_send(c, body);
#endif
    return stream_send(c, body);
}

/* The next message's body into ``body``: CHANNEL_OK, CHANNEL_CLOSED or CHANNEL_TIMEOUT. */
static inline int channel_receive(Channel *c, Buffer *body) {
#ifdef CHANNEL_SHARED
    if (c->shared) return shared_receive(c, body);
#endif
    return stream_receive(c, body);
}

#endif
