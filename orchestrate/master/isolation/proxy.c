/* The isolation proxy: a shared library with the FMI 2.0 and 3.0 co-simulation and Model Exchange
 * functions that the master loads in place of an FMU's binary (orchestrate.master.isolation). Each instance starts
 * a worker process (worker.c) that loads the real binary, and forwards the calls to it through
 * a region of shared memory beside a socket pair (protocol.h says the messages and the
 * transport; ORCHESTRATE_ISOLATION_TRANSPORT=stream: the socket pair alone, as TCP to a Windows
 * worker or a served FMU always is). So the master's loops, the compiled one included,
 * call the same functions as in process, and every coupling scheme works unchanged.
 *
 * Batching, one exchange per FMU and step: a set call in step mode is buffered (it returns OK)
 * and sent with the next call that needs an answer (before, in the set-up, each set is its own
 * exchange, so that a refused parameter is refused by its own call); a doStep carries the gets the master made right after the
 * previous doStep, and the values come back with its reply, served from there until any other
 * call (a set, say, changes what a get would return). A get whose values a doStep brought and
 * a set made stale before any was served (an output that depends on an input the master sets
 * first) is no longer asked with the doSteps: the first get after the sets asks for it, with
 * the others the master makes there, so that the FMU is not asked for what nobody reads (a
 * Python FMU's get costs microseconds). A buffered set the FMU refuses stops the
 * batch; the call it was sent with returns the refusal, and orchestrate_proxy_refused_set
 * tells the master which set it was, so that its failure names the set, as in process.
 * Model Exchange: setTime and setContinuousStates are buffered as the sets are, so that one
 * right-hand side (time, states, derivatives) is one exchange (the section at the end).
 * A get the master defers by its explicit call (orchestrate_proxy_get_later: a value it reads
 * only for its results row) goes with the next doStep, before it, its values written where the
 * master said when the doStep's reply comes; a crash or hang in that request is named by the
 * call the worker was making (the shared region says which), and a doStep that crashes after
 * such gets still gives their values (the worker left them in the region before it). A get
 * the doStep's request carries after the doStep that crashes or hangs leaves the doStep's
 * reply there too: the doStep returns it, and the next call that needs an answer fails,
 * named by that get (which the master, in process, would make next and fail in).
 *
 * A worker that crashes, exits, aborts or takes longer than the call timeout (killed then) makes
 * the call return fmi2Fatal / fmi3Fatal, after one message of status fatal to the master's
 * logger: the component, the call, the signal or exit status, the worker's last output line, and
 * the log file that holds all its output if that file is kept (not a scratch file removed after).
 * Every later call returns Fatal at once; fmi2FreeInstance ends the worker (killed if it does
 * not end by itself within the call timeout). Nothing is left running.
 *
 * orchestrate_proxy_prepare(argv, log, log_kept, timeout, ..., batched) says, before an instantiate, which
 * worker command starts the next instance, where its stdout and stderr go (and whether that file
 * outlives the run, so that a failure's message may point at it), the call timeout and whether
 * its calls are batched as above (else every call is its own exchange, answered by the FMU
 * itself: what the compliance checker needs, which judges each call's own status);
 * orchestrate_proxy_connected(fd, peer) after it, that the next instance is a served FMU
 * (orchestrate serve) on the connection ``fd`` (its hello made) to ``peer``: no worker is
 * started, and a connection that closes or a peer silent beyond the call timeout makes the
 * call return Fatal naming the component and the address. */
#define _GNU_SOURCE
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/mman.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "protocol.h"
#include "relay.h"

static long long now_ms(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (long long)t.tv_sec * 1000 + t.tv_nsec / 1000000;
}

typedef int Status;
typedef unsigned int ValueReference;
enum { OK, WARNING, DISCARD, ERROR, FATAL };

typedef struct {
    void (*logger)(void *, const char *, Status, const char *, const char *, ...);
    void *allocate, *release, *step_finished;
    void *environment;
} Fmi2Callbacks;
typedef void Fmi3Logger(void *, Status, const char *, const char *);

#define MAX_LEARNED 64
/* what the master keeps and does not print (orchestrate.fmi.log.ISOLATION_CATEGORY) */
#define ISOLATION_CATEGORY "orchestrate.isolation"

typedef struct { /* a get the master makes after each doStep, and its values after the last */
    uint32_t kind;
    size_t nvr, nvalues;
    ValueReference *vr;
    unsigned char *values;
    Status status;
    int valid;       /* values are what a get would return now */
    int independent; /* every one depends on no input (ModelStructure): a set keeps them valid */
    int with_step;   /* asked with each doStep: cleared when what a doStep brought went unused */
    int stepped;     /* its values came with the last doStep */
    int used;        /* served since */
} Learned;

typedef struct { /* a get the master asked to have made with the next doStep (orchestrate_proxy_get_later) */
    uint32_t kind;
    size_t nvr, nvalues;
    const ValueReference *vr; /* the master's: valid until the doStep's reply */
    void *values;
    int *status;
} Deferred;

typedef struct {
    int fmi3, failed, served; /* served: the worker has answered once */
    int batched;              /* sets buffered and gets learned in step mode (else call by call) */
    int log_kept;             /* the log outlives the run: a failure's message points at it */
    int stepping;             /* initialized (step mode): sets are buffered */
    char *name, *log_path;
    char *peer; /* a served FMU's address (no worker process of ours: pid 0) */
    pid_t pid;
    Channel channel;
    int timeout_ms; /* a call's limit (-1: none) */
    Buffer request, reply, pending_sets; /* pending_sets: each buffered set's kind, nvr, vr[] */
    uint32_t pending, sets_sent;         /* buffered sets; those in the request awaiting its reply */
    /* the first buffered set the FMU refused (orchestrate_proxy_refused_set): its status (OK:
     * none), its call's name and its value references */
    Status refused;
    uint32_t refused_kind; /* its value kind, or the Model Exchange code of setTime / setContinuousStates */
    char refused_call[40];
    Buffer refused_vr;
    /* a worker lost in a get the doStep's request carried after the doStep (its reply taken
     * from the checkpoint): how (CHANNEL_CLOSED, CHANNEL_TIMEOUT; 0: not so) and that get's
     * name, the failure of the next call that needs an answer */
    int lost;
    const char *lost_in;
    int step_sent; /* the request awaiting its reply has a doStep */
    Fmi2Callbacks callbacks;
    Fmi3Logger *log3;
    void *environment3;
    Learned learned[MAX_LEARNED];
    int nlearned, since_step, set_since_step;
    int stepped[MAX_LEARNED], nstepped; /* the learned gets the last doStep carried, in order */
    Deferred deferred[MAX_LEARNED];     /* gets to make right before the next doStep */
    int ndeferred, deferred_sent;       /* ... and those in the request awaiting its reply */
    uint64_t *independent; /* (kind << 32 | vr) of the variables that depend on no input, sorted */
    size_t nindependent;
    char **texts;
    size_t ntexts;
    uint64_t serialized_state;
    Buffer serialized;
} Proxy;

static char **pending_argv;
static char *pending_log;
static int pending_log_kept = 1;
static double pending_timeout;
static uint64_t *pending_independent;
static size_t pending_nindependent;
static int pending_batched = 1;
static int pending_fd = -1;
static char *pending_peer;

static void free_argv(char **argv) {
    for (char **a = argv; a && *a; a++) free(*a);
    free(argv);
}

static int by_value(const void *a, const void *b) {
    uint64_t x = *(const uint64_t *)a, y = *(const uint64_t *)b;
    return x < y ? -1 : x > y;
}

/* The next instantiate's worker command, log file (``log_kept``: kept after the run, else a
 * scratch file a failure's message does not name), call timeout (seconds, 0: none), the
 * variables (value kind, value reference) that depend on no input and whether its calls are
 * batched. */
void orchestrate_proxy_prepare(const char *const *argv, const char *log_path, int log_kept, double timeout_s,
                               size_t nindependent, const uint32_t *kinds, const uint32_t *vrs, int batched) {
    pending_batched = batched;
    pending_log_kept = log_kept;
    free(pending_independent);
    pending_independent = malloc((nindependent ? nindependent : 1) * sizeof *pending_independent);
    for (size_t i = 0; i < nindependent; i++) pending_independent[i] = (uint64_t)kinds[i] << 32 | vrs[i];
    qsort(pending_independent, nindependent, sizeof *pending_independent, by_value);
    pending_nindependent = nindependent;
    free_argv(pending_argv);
    size_t n = 0;
    while (argv[n]) n++;
    pending_argv = calloc(n + 1, sizeof *pending_argv);
    for (size_t i = 0; i < n; i++) pending_argv[i] = strdup(argv[i]);
    free(pending_log);
    pending_log = strdup(log_path);
    pending_timeout = timeout_s;
}

/* The next instance is served at ``peer``, on the connected stream ``fd`` (owned from here on). */
void orchestrate_proxy_connected(int fd, const char *peer) {
    if (pending_fd >= 0) close(pending_fd);
    pending_fd = fd;
    free(pending_peer);
    pending_peer = strdup(peer);
}

static const char *prefix(const Proxy *p) { return p->fmi3 ? "fmi3" : "fmi2"; }

static void log_to_master(Proxy *p, Status status, const char *category, const char *message) {
    if (p->fmi3) {
        if (p->log3) p->log3(p->environment3, status, category, message);
    } else if (p->callbacks.logger) {
        p->callbacks.logger(p->callbacks.environment, p->name, status, category, "%s", message);
    }
}

static const char *signal_name(int signal) {
    switch (signal) {
    case SIGSEGV: return "SIGSEGV, an invalid memory access";
    case SIGABRT: return "SIGABRT, it aborted";
    case SIGBUS: return "SIGBUS";
    case SIGFPE: return "SIGFPE";
    case SIGILL: return "SIGILL";
    case SIGKILL: return "SIGKILL";
    case SIGTERM: return "SIGTERM";
    default: return "a signal";
    }
}

/* Wait up to ``ms`` for the worker to end, then kill it; its wait status. */
static int reap(Proxy *p, long long ms) {
    int status = 0;
    if (p->pid <= 0) return 0;
    long long deadline = now_ms() + ms;
    for (;;) {
        pid_t done = waitpid(p->pid, &status, WNOHANG);
        if (done == p->pid || (done < 0 && errno != EINTR)) break;
        if (now_ms() >= deadline) {
            kill(p->pid, SIGKILL);
            while (waitpid(p->pid, &status, 0) < 0 && errno == EINTR) {}
            break;
        }
        struct timespec pause = {0, 1000000};
        nanosleep(&pause, NULL);
    }
    p->pid = 0;
    return status;
}

/* The last line the worker printed (up to 160 characters), or "". */
static void output_tail(const Proxy *p, char *line, size_t room) {
    line[0] = 0;
    FILE *log = fopen(p->log_path, "rb");
    if (!log) return;
    char block[512];
    fseek(log, 0, SEEK_END);
    long size = ftell(log);
    fseek(log, size > (long)sizeof block - 1 ? size - (long)sizeof block + 1 : 0, SEEK_SET);
    size_t n = fread(block, 1, sizeof block - 1, log);
    fclose(log);
    block[n] = 0;
    while (n && (block[n - 1] == '\n' || block[n - 1] == '\r' || block[n - 1] == ' ')) block[--n] = 0;
    char *start = strrchr(block, '\n');
    start = start ? start + 1 : block;
    snprintf(line, room, "%.160s", start);
}

/* The worker is gone or was killed (``how``: CHANNEL_CLOSED or CHANNEL_TIMEOUT) in ``call``. */
static Status fail(Proxy *p, const char *call, int how) {
    char what[160], tail[200], where[600], message[1100];
    if (p->peer) {
        if (how == CHANNEL_TIMEOUT)
            snprintf(message, sizeof message, "remote FMU '%s' at %s: no answer within the call timeout of %g s in %s",
                     p->name, p->peer, p->timeout_ms / 1000.0, call);
        else
            snprintf(message, sizeof message, "remote FMU '%s' at %s: the connection closed in %s (the server or its "
                     "FMU ended, or the network failed)", p->name, p->peer, call);
        if (p->channel.fd >= 0) close(p->channel.fd);
        p->channel.fd = -1;
        p->failed = 1;
        log_to_master(p, FATAL, ISOLATION_CATEGORY, message);
        return FATAL;
    }
    if (how == CHANNEL_TIMEOUT) {
        kill(p->pid, SIGKILL);
        reap(p, 5000);
        snprintf(what, sizeof what, "did not return within the call timeout of %g s (the worker was killed)",
                 p->timeout_ms / 1000.0);
    } else {
        int status = reap(p, 2000);
        if (WIFSIGNALED(status))
            snprintf(what, sizeof what, "crashed: its worker process was killed by signal %d (%s)", WTERMSIG(status),
                     signal_name(WTERMSIG(status)));
        else if (WIFEXITED(status) && WEXITSTATUS(status) == UNLOADABLE && !p->served)
            snprintf(what, sizeof what, "could not be loaded by its worker process");
        else if (WIFEXITED(status))
            snprintf(what, sizeof what, "ended its worker process with exit status %d (exit() called)",
                     WEXITSTATUS(status));
        else
            snprintf(what, sizeof what, "lost its worker process");
    }
    output_tail(p, tail, sizeof tail);
    if (p->log_kept)
        snprintf(where, sizeof where, "; its output is in %s%s%s", p->log_path, tail[0] ? ", ending: " : "", tail);
    else /* a scratch file, gone when the message is read: its last line is all there is to say */
        snprintf(where, sizeof where, "%s%s", tail[0] ? "; its last output: " : "", tail);
    snprintf(message, sizeof message, "isolated FMU '%s' %s in %s%s", p->name, what, call, where);
    if (p->channel.fd >= 0) close(p->channel.fd);
    p->channel.fd = -1;
    p->failed = 1;
    log_to_master(p, FATAL, ISOLATION_CATEGORY, message);
    return FATAL;
}

static void start_call(Proxy *p, uint32_t op) {
    if (p->request.size == 0) put_u32(&p->request, 0);
    uint32_t count;
    memcpy(&count, p->request.data, 4);
    count++;
    memcpy(p->request.data, &count, 4);
    put_u32(&p->request, op);
}

/* Send the request (the buffered sets and the calls after them) and read the reply up to the
 * first call after the sets: its status, which the caller reads first. Fatal if the worker is
 * gone; the status of a buffered set that stopped the batch. Sets ``*done`` to the number of
 * calls after the sets the worker made. */
static Status exchange_send(Proxy *p, const char *call) {
    if (p->failed || p->lost) {
        buffer_clear(&p->request);
        buffer_clear(&p->pending_sets);
        p->pending = 0;
        p->step_sent = 0;
        return p->failed ? FATAL : fail(p, p->lost_in, p->lost);
    }
    /* no call of this request made yet: a worker that was gone before it took the request
     * (killed between two) leaves no number of the last request's to be read as this one's */
    if (p->channel.shared) __atomic_store_n(&p->channel.in->making, 0, __ATOMIC_RELEASE);
    int sent = channel_send(&p->channel, &p->request);
    p->sets_sent = p->pending;
    p->pending = 0;
    buffer_clear(&p->request);
    if (sent) { buffer_clear(&p->pending_sets); p->step_sent = 0; return fail(p, call, sent); }
    return OK;
}

static Status exchange_receive(Proxy *p, const char *call, uint32_t *done);

/* What the FMU logged, at the start of a reply: to the master's logger, in order. */
static void forward_logs(Proxy *p, Buffer *r) {
    uint32_t nlogs = take_u32(r);
    for (uint32_t i = 0; i < nlogs && !r->short_read; i++) {
        Status status = take_i32(r);
        const char *category = take_text(r), *message = take_text(r);
        log_to_master(p, status, category ? category : "", message ? message : "");
    }
}
static const char *buffered_model_exchange_set(uint32_t kind);
static const char *deferred_lost(Proxy *p, const char *call);
static int lost_after_step(Proxy *p, int how);

/* A buffered set of ``kind`` (a value kind, or a Model Exchange code) of ``vr``: noted for the
 * reply, which says its status. */
static void note_buffered(Proxy *p, uint32_t kind, const ValueReference vr[], size_t nvr) {
    put_u32(&p->pending_sets, kind);
    put_u32(&p->pending_sets, (uint32_t)nvr);
    for (size_t i = 0; i < nvr; i++) put_u32(&p->pending_sets, vr[i]);
    p->pending++;
}

/* The buffered set ``kind`` / ``vr`` of ``sets`` (at its read position) refused with
 * ``status``, sent with ``call``: kept for the master's message (the first only: the batch
 * stopped there), and said in the log (not as the refusal: the master's line names the set). */
static void note_refused(Proxy *p, Buffer *sets, Status status, const char *call) {
    uint32_t kind = take_u32(sets), nvr = take_u32(sets);
    const char *type = kind < KIND_COUNT ? KIND_NAMES[p->fmi3][kind] : buffered_model_exchange_set(kind);
    char name[sizeof p->refused_call], message[200];
    snprintf(name, sizeof name, "%sSet%s", prefix(p), type ? type : "?");
    if (!p->refused) {
        p->refused = status;
        p->refused_kind = kind;
        memcpy(p->refused_call, name, sizeof name);
        buffer_clear(&p->refused_vr);
        const void *vr = take(sets, nvr * sizeof(uint32_t));
        if (vr) put(&p->refused_vr, vr, nvr * sizeof(uint32_t));
    }
    snprintf(message, sizeof message, "%s, buffered, was refused (status %d) when sent with %s", name, status, call);
    log_to_master(p, WARNING, ISOLATION_CATEGORY, message);
}

/* What the master asks of a failure of this instance (orchestrate.master.isolation.refused_set):
 * the status of the first buffered set its FMU refused (OK: none), the set's name into
 * ``call``, its value kind into ``*kind`` (a Model Exchange set's code: KIND_COUNT or more)
 * and up to ``room`` of its value references into ``vr``, their number ``*nvr``. */
Status orchestrate_proxy_refused_set(void *c, char *call, size_t call_room, uint32_t *kind, ValueReference vr[],
                                     size_t room, size_t *nvr) {
    Proxy *p = c;
    if (!p || !p->refused) return OK;
    snprintf(call, call_room, "%s", p->refused_call);
    *kind = p->refused_kind;
    *nvr = p->refused_vr.size / sizeof(uint32_t);
    memcpy(vr, p->refused_vr.data, (*nvr < room ? *nvr : room) * sizeof(uint32_t));
    return p->refused;
}

static Status exchange(Proxy *p, const char *call, uint32_t *done) {
    *done = 0;
    Status sent = exchange_send(p, call);
    return sent != OK ? sent : exchange_receive(p, call, done);
}

/* The reply to the request exchange_send sent (see exchange). */
static Status exchange_receive(Proxy *p, const char *call, uint32_t *done) {
    *done = 0;
    uint32_t sets = p->sets_sent;
    int got = channel_receive(&p->channel, &p->reply);
    /* a worker lost after the doStep of this request, in a get the proxy asked with it: the
     * reply up to that get from the checkpoint, the loss the next call's */
    if (got && !lost_after_step(p, got)) {
        call = deferred_lost(p, call);
        buffer_clear(&p->pending_sets);
        p->step_sent = 0;
        return fail(p, call, got);
    }
    p->step_sent = 0;
    p->served = 1;
    Buffer *r = &p->reply;
    forward_logs(p, r);
    uint32_t all = take_u32(r);
    Status refused = OK;
    Buffer *pending = &p->pending_sets;
    pending->read = 0;
    pending->short_read = 0;
    for (uint32_t i = 0; i < sets && i < all; i++) {
        Status status = take_i32(r);
        if (status >= ERROR) {
            note_refused(p, pending, status, call);
            refused = status;
        } else {
            take_u32(pending);
            take(pending, take_u32(pending) * sizeof(uint32_t));
        }
    }
    buffer_clear(pending);
    if (r->short_read) return fail(p, call, CHANNEL_CLOSED);
    if (refused) return refused;
    *done = all - sets;
    return OK;
}

/* The reply to the request sent, up to the status of its call that needs an answer. */
static Status answer(Proxy *p, const char *call) {
    uint32_t done;
    Status status = exchange_receive(p, call, &done);
    if (status != OK) return status;
    if (done < 1) return fail(p, call, CHANNEL_CLOSED);
    return take_i32(&p->reply);
}
/* One call that needs an answer: exchange, then its own status. */
static Status answered(Proxy *p, const char *call) {
    Status sent = exchange_send(p, call);
    return sent != OK ? sent : answer(p, call);
}

/* The name of this instance's doStep (a relaying worker lost between two calls is named by it). */
static const char *do_step_name(const Proxy *p) { return p->fmi3 ? "fmi3DoStep" : "fmi2DoStep"; }

/* A set made ``l``'s values stale: if a doStep brought them and nothing used them (an output
 * of an FMU whose inputs are set before it is got), the doSteps stop asking for them. */
static void made_stale(Learned *l) {
    if (l->valid && l->stepped && !l->used) l->with_step = 0;
    l->valid = l->stepped = 0;
}

static void forget_cache(Proxy *p) {
    for (int i = 0; i < p->nlearned; i++) p->learned[i].valid = p->learned[i].stepped = 0;
    p->since_step = 0;
}

static int is_independent(const Proxy *p, uint32_t kind, ValueReference vr) {
    uint64_t key = (uint64_t)kind << 32 | vr;
    return bsearch(&key, p->independent, p->nindependent, sizeof key, by_value) != NULL;
}

/* A set of ``vr``: the cached values it may change are no longer valid. */
static void forget_set(Proxy *p, uint32_t kind, const ValueReference vr[], size_t nvr) {
    for (int i = 0; i < p->nlearned; i++) {
        Learned *l = &p->learned[i];
        if (!l->valid) continue;
        if (!l->independent) { made_stale(l); continue; }
        for (size_t j = 0; j < l->nvr && l->kind == kind && l->valid; j++)
            for (size_t k = 0; k < nvr; k++)
                if (l->vr[j] == vr[k]) { made_stale(l); break; }
    }
}

static Status simple(Proxy *p, uint32_t which, const char *call) {
    forget_cache(p);
    start_call(p, OP_SIMPLE);
    put_u32(&p->request, which);
    Status status = answered(p, call);
    if (which == SIMPLE_EXIT_INITIALIZATION) p->stepping = status <= WARNING;
    if (which == SIMPLE_TERMINATE || which == SIMPLE_RESET) p->stepping = 0;
    return status;
}

/* How long a worker that connects (under Wine, whose first start sets up its prefix) may take. */
#define CONNECT_LIMIT_MS 300000

/* A worker that connects to a TCP port of this host (a Windows worker under Wine): argv's
 * element ``at`` becomes 127.0.0.1:<port>. */
static Proxy *spawn_connecting(Proxy *p, int at) {
    int listening = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    struct sockaddr_in address = {0};
    socklen_t size = sizeof address;
    address.sin_family = AF_INET;
    address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (listening < 0 || bind(listening, (struct sockaddr *)&address, sizeof address) || listen(listening, 1) ||
        getsockname(listening, (struct sockaddr *)&address, &size)) {
        if (listening >= 0) close(listening);
        return p;
    }
    char where[64];
    snprintf(where, sizeof where, "127.0.0.1:%d", ntohs(address.sin_port));
    free(pending_argv[at]);
    pending_argv[at] = strdup(where);
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, 1, p->log_path, O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_adddup2(&actions, 1, 2);
    extern char **environ;
    int spawned = posix_spawn(&p->pid, pending_argv[0], &actions, NULL, pending_argv, environ);
    posix_spawn_file_actions_destroy(&actions);
    free(pending_argv[at]);
    pending_argv[at] = strdup("ADDRESS");
    if (spawned) {
        p->pid = 0;
        close(listening);
        return p;
    }
    struct pollfd ready = {listening, POLLIN, 0};
    long long deadline = now_ms() + CONNECT_LIMIT_MS;
    int polled;
    do {
        polled = poll(&ready, 1, (int)(deadline - now_ms() > 0 ? deadline - now_ms() : 0));
    } while (polled < 0 && errno == EINTR);
    int connected = polled > 0 ? accept4(listening, NULL, NULL, SOCK_CLOEXEC) : -1;
    close(listening);
    if (connected < 0) {
        kill(p->pid, SIGKILL);
        reap(p, 5000);
        return p;
    }
    int on = 1;
    setsockopt(connected, IPPROTO_TCP, TCP_NODELAY, &on, sizeof on);
    p->channel.fd = connected;
    channel_timeout(&p->channel, p->timeout_ms);
    return p;
}

/* A descriptor the worker's own (0 to 4) cannot overwrite while they are set up: never dup2
 * onto itself or onto another that is still to be moved. */
static int above_worker_descriptors(int fd) {
    if (fd < 0 || fd > 4) return fd;
    int moved = fcntl(fd, F_DUPFD_CLOEXEC, 10);
    close(fd);
    return moved;
}

/* The shared region of a local worker's channel (protocol.h), mapped here: its descriptor for
 * the worker, or -1 where the stream carries everything (ORCHESTRATE_ISOLATION_TRANSPORT=stream,
 * or no memfd). ORCHESTRATE_ISOLATION_SPIN_US sets how long a receiver spins before it sleeps,
 * ORCHESTRATE_ISOLATION_SHARED_BYTES a lane's size (a test's small one sends bodies by the stream). */
static int shared_region(Proxy *p) {
    const char *transport = getenv("ORCHESTRATE_ISOLATION_TRANSPORT");
    if (transport && !strcmp(transport, "stream")) return -1;
    const char *spin = getenv("ORCHESTRATE_ISOLATION_SPIN_US");
    const char *capacity_text = getenv("ORCHESTRATE_ISOLATION_SHARED_BYTES");
    uint32_t capacity = capacity_text ? (uint32_t)strtoul(capacity_text, NULL, 10) : SHARED_CAPACITY;
    size_t size = shared_size(capacity);
    int fd = above_worker_descriptors(memfd_create("orchestrate-isolation", MFD_CLOEXEC));
    if (fd < 0) return -1;
    void *memory = MAP_FAILED;
    if (ftruncate(fd, (off_t)size) == 0)
        memory = mmap(NULL, size, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
    if (memory == MAP_FAILED) { close(fd); return -1; }
    SharedRegion *region = memory;
    region->capacity = capacity;
    region->spin_us = spin ? (uint32_t)strtoul(spin, NULL, 10) : SHARED_SPIN_US;
    channel_share(&p->channel, memory, 0);
    return fd;
}

static Proxy *spawn(const char *name, int fmi3) {
    if (!pending_argv) return NULL;
    Proxy *p = calloc(1, sizeof *p);
    p->fmi3 = fmi3;
    p->batched = pending_batched;
    p->name = strdup(name ? name : "");
    p->log_path = strdup(pending_log);
    p->log_kept = pending_log_kept;
    p->independent = malloc((pending_nindependent ? pending_nindependent : 1) * sizeof *p->independent);
    memcpy(p->independent, pending_independent, pending_nindependent * sizeof *p->independent);
    p->nindependent = pending_nindependent;
    p->channel.fd = -1;
    p->timeout_ms = pending_timeout > 0 ? (int)(pending_timeout * 1000 + 0.5) : -1;
    if (pending_fd >= 0) { /* a served FMU: connected already */
        p->channel.fd = pending_fd;
        p->peer = pending_peer;
        pending_fd = -1;
        pending_peer = NULL;
        channel_timeout(&p->channel, p->timeout_ms);
        return p;
    }
    for (int i = 0; pending_argv[i]; i++)
        if (!strcmp(pending_argv[i], "--connect") && pending_argv[i + 1]) return spawn_connecting(p, i + 1);
    int ends[2];
    if (socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, ends)) return p;
    ends[1] = above_worker_descriptors(ends[1]);
    /* the native worker's command (--fd 3 <binary>) with the region's descriptor: --fd 3 --shared 4 <binary> */
    int n = 0, native = pending_argv[1] && pending_argv[2] && !strcmp(pending_argv[1], "--fd");
    while (pending_argv[n]) n++;
    char **argv = calloc((size_t)n + 3, sizeof *argv);
    if (!argv) { close(ends[0]); close(ends[1]); return p; }
    int region = native ? shared_region(p) : -1;
    for (int i = 0, at = 0; i < n; i++) {
        argv[at++] = pending_argv[i];
        if (region >= 0 && i == 2) {
            argv[at++] = "--shared";
            argv[at++] = "4";
        }
    }
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, 1, p->log_path, O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_adddup2(&actions, 1, 2);
    posix_spawn_file_actions_adddup2(&actions, ends[1], 3);
    if (region >= 0) posix_spawn_file_actions_adddup2(&actions, region, 4);
    extern char **environ;
    int spawned = posix_spawn(&p->pid, argv[0], &actions, NULL, argv, environ);
    posix_spawn_file_actions_destroy(&actions);
    free(argv);
    close(ends[1]);
    if (region >= 0) close(region);
    if (spawned) {
        close(ends[0]);
        p->pid = 0;
        return p;
    }
    p->channel.fd = ends[0];
    channel_timeout(&p->channel, p->timeout_ms);
    return p;
}

static void release(Proxy *p) {
    if (!p) return;
    if (p->channel.fd >= 0) close(p->channel.fd);
    reap(p, p->timeout_ms < 0 ? 10000 : p->timeout_ms);
    if (p->channel.shared) munmap(p->channel.shared, shared_size(p->channel.shared->capacity));
    buffer_free(&p->channel.ahead);
    for (int i = 0; i < p->nlearned; i++) { free(p->learned[i].vr); free(p->learned[i].values); }
    for (size_t i = 0; i < p->ntexts; i++) free(p->texts[i]);
    free(p->texts);
    buffer_free(&p->request);
    buffer_free(&p->reply);
    buffer_free(&p->pending_sets);
    buffer_free(&p->refused_vr);
    buffer_free(&p->serialized);
    free(p->name);
    free(p->log_path);
    free(p->peer);
    free(p->independent);
    free(p);
}

/* The instance, or NULL after its failure (logged) was cleaned up. */
static Proxy *started(Proxy *p, const char *call) {
    if (!p) return NULL;
    if (p->channel.fd < 0) {
        char message[600];
        snprintf(message, sizeof message, "isolated FMU '%s': the worker process could not be started (%s)", p->name,
                 pending_argv ? pending_argv[0] : "no worker prepared");
        log_to_master(p, FATAL, ISOLATION_CATEGORY, message);
        release(p);
        return NULL;
    }
    if (answered(p, call) > WARNING) {
        if (!p->failed) {
            char message[300];
            snprintf(message, sizeof message, "isolated FMU '%s': %s failed in its worker process", p->name, call);
            log_to_master(p, ERROR, "logStatusError", message);
        }
        release(p);
        return NULL;
    }
    return p;
}

/* ---- values ---- */

static Status get_values(Proxy *p, uint32_t kind, const ValueReference vr[], size_t nvr, void *values, size_t nvalues,
                         const char *call) {
    Learned *found = NULL;
    if (kind != KIND_STRING) {
        for (int i = 0; i < p->nlearned; i++) {
            Learned *l = &p->learned[i];
            if (l->kind == kind && l->nvr == nvr && l->nvalues == nvalues && !memcmp(l->vr, vr, nvr * sizeof *vr)) {
                found = l;
                break;
            }
        }
        if (found && found->valid) { /* a refusal too: the FMU said it once, as it would in process */
            if (found->status <= WARNING) memcpy(values, found->values, nvalues * KIND_SIZE[kind]);
            found->used = 1;
            return found->status;
        }
    }
    int since_step = p->since_step;
    /* nothing set since the doStep: it could have brought these (again) */
    int could_have_stepped = since_step && !p->set_since_step && p->pending == 0;
    if (found && could_have_stepped) found->with_step = 1;
    start_call(p, OP_GET);
    put_u32(&p->request, kind);
    put_u64(&p->request, nvr);
    put(&p->request, vr, nvr * sizeof *vr);
    put_u64(&p->request, nvalues);
    /* the other gets the master makes between two doSteps, of values no longer valid: with
     * this one, so that the next of them is served from here */
    int ahead[MAX_LEARNED], nahead = 0;
    for (int i = 0; i < p->nlearned && since_step; i++) {
        Learned *l = &p->learned[i];
        if (l == found || l->valid) continue;
        if (could_have_stepped) l->with_step = 1;
        ahead[nahead++] = i;
        start_call(p, OP_GET);
        put_u32(&p->request, l->kind);
        put_u64(&p->request, l->nvr);
        put(&p->request, l->vr, l->nvr * sizeof *l->vr);
        put_u64(&p->request, l->nvalues);
    }
    uint32_t done;
    Status status = exchange(p, call, &done);
    if (status == OK && done < 1) status = fail(p, call, CHANNEL_CLOSED);
    if (status != OK) return status;
    status = take_i32(&p->reply);
    if (status <= WARNING && !p->failed) {
        if (kind == KIND_STRING) {
            for (size_t i = 0; i < p->ntexts; i++) free(p->texts[i]);
            free(p->texts);
            p->texts = calloc(nvalues ? nvalues : 1, sizeof *p->texts);
            p->ntexts = nvalues;
            for (size_t i = 0; i < nvalues; i++) {
                const char *text = take_text(&p->reply);
                p->texts[i] = text ? strdup(text) : NULL;
                ((const char **)values)[i] = p->texts[i];
            }
        } else {
            const void *bytes = take(&p->reply, nvalues * KIND_SIZE[kind]);
            if (!bytes) return fail(p, call, CHANNEL_CLOSED);
            memcpy(values, bytes, nvalues * KIND_SIZE[kind]);
        }
        for (int a = 0; a < nahead && (uint32_t)a + 1 < done; a++) {
            Learned *l = &p->learned[ahead[a]];
            l->status = take_i32(&p->reply);
            size_t n = l->status <= WARNING ? l->nvalues * KIND_SIZE[l->kind] : 0;
            const void *bytes = take(&p->reply, n);
            if (n && bytes) memcpy(l->values, bytes, n);
            l->valid = l->status <= WARNING ? bytes != NULL || !n : l->status < FATAL;
        }
        if (p->reply.short_read) return fail(p, call, CHANNEL_CLOSED);
    }
    p->since_step = since_step;
    if (kind != KIND_STRING && since_step && !found && p->nlearned < MAX_LEARNED && p->batched) { /* ask with each doStep */
        Learned *l = &p->learned[p->nlearned++];
        l->kind = kind;
        l->nvr = nvr;
        l->nvalues = nvalues;
        l->vr = malloc(nvr * sizeof *vr + 1);
        memcpy(l->vr, vr, nvr * sizeof *vr);
        l->values = malloc(nvalues * KIND_SIZE[kind] + 1);
        l->valid = l->stepped = l->used = 0;
        l->with_step = 1;
        l->independent = 1;
        for (size_t i = 0; i < nvr; i++) l->independent &= is_independent(p, kind, vr[i]);
    }
    return status;
}

static Status set_values(Proxy *p, uint32_t kind, const ValueReference vr[], size_t nvr, const void *values,
                         size_t nvalues, const char *call) {
    if (p->failed) return FATAL;
    forget_set(p, kind, vr, nvr);
    p->set_since_step = 1;
    start_call(p, OP_SET);
    put_u32(&p->request, kind);
    put_u64(&p->request, nvr);
    put(&p->request, vr, nvr * sizeof *vr);
    put_u64(&p->request, nvalues);
    put_values(&p->request, (int)kind, values, nvalues);
    if (!p->stepping || !p->batched) /* a parameter or a start value: its own status, as in process */
        return answered(p, call);
    note_buffered(p, kind, vr, nvr);
    return OK;
}

/* ---- gets deferred to the next doStep ----
 * A value the master reads only for its results row (no connection needs it before the FMU
 * steps) is asked with that FMU's next doStep, right before it: the FMU sees set, get, doStep
 * as in process, and one exchange fewer is made at the point. Only by the master's explicit
 * call (orchestrate_proxy_get_later), only where the values are not cached already and the
 * channel is a local worker's shared region. */

static const char *get_name(const Proxy *p, uint32_t kind) {
    static const char *names[2][KIND_COUNT] = {
        {"fmi2GetReal", "?", "?", "?", "?", "?", "fmi2GetInteger", "?", "?", "?", "fmi2GetBoolean", "?",
         "fmi2GetString"},
        {"fmi3GetFloat64", "fmi3GetFloat32", "fmi3GetInt8", "fmi3GetUInt8", "fmi3GetInt16", "fmi3GetUInt16",
         "fmi3GetInt32", "fmi3GetUInt32", "fmi3GetInt64", "fmi3GetUInt64", "?", "fmi3GetBoolean", "fmi3GetString"}};
    return kind < KIND_COUNT ? names[p->fmi3][kind] : "?";
}

static void deferred_begin(Proxy *p) {
    for (int i = 0; i < p->ndeferred; i++) {
        const Deferred *d = &p->deferred[i];
        start_call(p, OP_GET);
        put_u32(&p->request, d->kind);
        put_u64(&p->request, d->nvr);
        put(&p->request, d->vr, d->nvr * sizeof *d->vr);
        put_u64(&p->request, d->nvalues);
    }
    p->deferred_sent = p->ndeferred;
    p->ndeferred = 0;
}

/* The reply brought no answers (the worker gone, a buffered set refused): every deferred get
 * of it says ``status``. */
static void deferred_unanswered(Proxy *p, Status status) {
    for (int i = 0; i < p->deferred_sent; i++) *p->deferred[i].status = status;
    p->deferred_sent = 0;
}

/* The deferred gets' answers, taken from the reply before the doStep's (``*done`` less them):
 * each get's status to the master's, its values into the master's buffer. OK, or the status of
 * the get that stopped the request before the doStep (the FMU's log names it). */
static Status deferred_end(Proxy *p, uint32_t *done) {
    Status stopped = OK;
    for (int i = 0; i < p->deferred_sent; i++) {
        Deferred *d = &p->deferred[i];
        if (stopped != OK || (uint32_t)i >= *done) { *d->status = stopped != OK ? stopped : FATAL; continue; }
        Status status = take_i32(&p->reply);
        if (status <= WARNING) {
            const void *bytes = take(&p->reply, d->nvalues * KIND_SIZE[d->kind]);
            if (bytes) memcpy(d->values, bytes, d->nvalues * KIND_SIZE[d->kind]);
            else status = FATAL;
        }
        *d->status = status;
        if (status > WARNING) stopped = status;
    }
    uint32_t answered_here = (uint32_t)p->deferred_sent < *done ? (uint32_t)p->deferred_sent : *done;
    *done -= answered_here;
    p->deferred_sent = 0;
    return stopped;
}

/* The worker ended or hung with deferred gets in its request (``call``: the doStep's name):
 * the call it was making (the shared region's Lane.making) is the one the failure names. In a
 * deferred get: that get and those after it say Fatal. In the doStep: the gets' answers from
 * the checkpoint the worker wrote before it (their logs too), so that the row keeps them. */
static const char *deferred_lost(Proxy *p, const char *call) {
    if (!p->deferred_sent || !p->channel.shared) return call;
    uint32_t making = __atomic_load_n(&p->channel.in->making, __ATOMIC_ACQUIRE);
    uint32_t first = p->sets_sent + 1, stepping = first + (uint32_t)p->deferred_sent;
    if (making >= first && making < stepping) {
        for (uint32_t i = 0; i < (uint32_t)p->deferred_sent; i++)
            *p->deferred[i].status = i + first < making ? OK : FATAL;
        call = get_name(p, p->deferred[making - first].kind);
        p->deferred_sent = 0;
        return call;
    }
    uint32_t size = __atomic_load_n(&p->channel.in->checkpoint, __ATOMIC_ACQUIRE);
    if (making != stepping || size == ON_STREAM || size > p->channel.shared->capacity) return call;
    Buffer *r = &p->reply;
    buffer_clear(r);
    put(r, p->channel.in_body, size);
    forward_logs(p, r);
    uint32_t done = take_u32(r);
    for (uint32_t i = 0; i < p->sets_sent && !r->short_read; i++) take_i32(r);
    done = !r->short_read && done >= p->sets_sent ? done - p->sets_sent : 0;
    deferred_end(p, &done);
    return call;
}

/* The worker ended or hung (``how``) in a get that the request carried after its doStep (a
 * value the master got after the last doStep, asked again with this one): the doStep was
 * made, so its reply (and the deferred gets' before it) come from the checkpoint the worker
 * wrote before that get, into p->reply, and the failure is that of the next call that needs
 * an answer, named by the get the worker was making (in process the FMU fails in that get,
 * which the master makes next). 1 if so, else 0 (nothing taken). */
static int lost_after_step(Proxy *p, int how) {
    if (!p->step_sent || !p->channel.shared) return 0;
    uint32_t making = __atomic_load_n(&p->channel.in->making, __ATOMIC_ACQUIRE);
    uint32_t stepping = p->sets_sent + 1 + (uint32_t)p->deferred_sent;
    if (making <= stepping || making > stepping + (uint32_t)p->nstepped) return 0;
    uint32_t size = __atomic_load_n(&p->channel.in->checkpoint, __ATOMIC_ACQUIRE);
    if (size == ON_STREAM || size > p->channel.shared->capacity) return 0;
    buffer_clear(&p->reply);
    put(&p->reply, p->channel.in_body, size);
    p->lost = how;
    p->lost_in = get_name(p, p->learned[p->stepped[making - stepping - 1]].kind);
    return 1;
}

/* Ask for ``vr``'s values with this instance's next doStep (before it): -1, the values and the
 * get's status written to ``values`` and ``*status`` when that doStep's reply is taken
 * (orchestrate_proxy_step_end; the caller reads neither before); or, where the get is not
 * deferred (a cached value, a String, a remote or unbatched instance, not stepping), the
 * get's status at once, as fmi2Get / fmi3Get would return it. The caller makes the doStep by
 * orchestrate_proxy_step_begin / _end, or orchestrate_proxy_get_deferred_now first. */
int orchestrate_proxy_get_later(void *c, uint32_t kind, const ValueReference vr[], size_t nvr, void *values,
                                size_t nvalues, int *status) {
    Proxy *p = c;
    int defer = !p->failed && !p->lost && p->batched && p->stepping && p->channel.shared && kind != KIND_STRING &&
                p->ndeferred < MAX_LEARNED;
    for (int i = 0; i < p->nlearned && defer; i++) {
        const Learned *l = &p->learned[i];
        if (l->valid && l->kind == kind && l->nvr == nvr && l->nvalues == nvalues &&
            !memcmp(l->vr, vr, nvr * sizeof *vr))
            defer = 0; /* served from what the last doStep or get brought */
    }
    if (!defer) return get_values(p, kind, vr, nvr, values, nvalues, get_name(p, kind));
    p->deferred[p->ndeferred++] = (Deferred){kind, nvr, nvalues, vr, values, status};
    *status = OK;
    return -1;
}

/* The deferred gets made now, each by itself (the master will not step the instance: a run
 * interrupted after the row). */
void orchestrate_proxy_get_deferred_now(void *c) {
    Proxy *p = c;
    int n = p->ndeferred;
    p->ndeferred = 0;
    for (int i = 0; i < n; i++) {
        Deferred *d = &p->deferred[i];
        *d->status = get_values(p, d->kind, d->vr, d->nvr, d->values, d->nvalues, get_name(p, d->kind));
    }
}

/* doStep and, after it, the learned gets, sent (step_begin) and answered (step_end); FMI 3's
 * flags from the reply when ``flags``. */
static Status step_begin(Proxy *p, double time, double step, int no_set_prior, const char *call) {
    forget_cache(p);
    deferred_begin(p);
    start_call(p, OP_DO_STEP);
    put_f64(&p->request, time);
    put_f64(&p->request, step);
    put_i32(&p->request, no_set_prior);
    p->nstepped = 0;
    for (int i = 0; i < p->nlearned; i++) {
        Learned *l = &p->learned[i];
        if (!l->with_step) continue;
        p->stepped[p->nstepped++] = i;
        start_call(p, OP_GET);
        put_u32(&p->request, l->kind);
        put_u64(&p->request, l->nvr);
        put(&p->request, l->vr, l->nvr * sizeof *l->vr);
        put_u64(&p->request, l->nvalues);
    }
    p->step_sent = 1;
    return exchange_send(p, call);
}

static Status step_end(Proxy *p, int *flags, double *last, const char *call) {
    uint32_t done;
    Status status = exchange_receive(p, call, &done);
    if (status != OK) { deferred_unanswered(p, status); return status; }
    Status refused = deferred_end(p, &done);
    if (refused != OK) return refused;
    if (done < 1) return fail(p, call, CHANNEL_CLOSED);
    Buffer *r = &p->reply;
    status = take_i32(r);
    if (p->fmi3) {
        for (int i = 0; i < 3; i++) flags[i] = take_i32(r);
        *last = take_f64(r);
    }
    for (int s = 0; s < p->nstepped && (uint32_t)s + 1 < done; s++) {
        Learned *l = &p->learned[p->stepped[s]];
        l->status = take_i32(r);
        size_t n = l->status <= WARNING ? l->nvalues * KIND_SIZE[l->kind] : 0;
        const void *bytes = take(r, n);
        if (n && bytes) memcpy(l->values, bytes, n);
        /* a get the FMU refused right after its doStep is that get's answer until a set: the
         * master's own get returns it, and the FMU is not asked (and does not log) twice */
        l->valid = status <= WARNING && (l->status <= WARNING ? bytes != NULL || !n : l->status < FATAL);
        l->stepped = l->valid;
        l->used = 0;
    }
    if (r->short_read) return fail(p, call, CHANNEL_CLOSED);
    p->since_step = status <= WARNING;
    p->set_since_step = 0;
    return status;
}

static Status do_step(Proxy *p, double time, double step, int no_set_prior, int *flags, double *last,
                      const char *call) {
    Status sent = step_begin(p, time, step, no_set_prior, call);
    return sent != OK ? sent : step_end(p, flags, last, call);
}

/* A doStep in two halves, for a master that steps several isolated FMUs at once from one
 * thread (the compiled loop): send every FMU's doStep, then take every reply. Between the two
 * halves of one instance no other call of it may come. begin: OK, or the Fatal of a worker
 * already gone (step_end then returns it again). end: the doStep's status, and for FMI 3
 * terminateSimulation and lastSuccessfulTime. */
Status orchestrate_proxy_step_begin(void *c, double time, double step, int no_set_prior) {
    Proxy *p = c;
    return step_begin(p, time, step, no_set_prior, do_step_name(p));
}

Status orchestrate_proxy_step_end(void *c, int *terminate, double *last) {
    Proxy *p = c;
    if (p->failed) { deferred_unanswered(p, FATAL); return FATAL; } /* its request was not sent */
    int flags[3] = {0, 0, 0};
    double reached = 0;
    Status status = step_end(p, flags, &reached, do_step_name(p));
    if (terminate) *terminate = flags[1];
    if (last) *last = reached;
    return status;
}

/* ---- the relay (relay.h): the worker runs blocks of points, passing values to the others ---- */

/* Whether this instance's worker can take a relay plan: a local worker sharing a region, alive. */
int orchestrate_proxy_relay_capable(void *c) {
    Proxy *p = c;
    return p && p->channel.shared && !p->peer && !p->failed && !p->lost && p->pid > 0 && p->stepping;
}

/* One byte on the stream carrying the descriptor ``fd`` (SCM_RIGHTS); 0 when sent. */
static int send_descriptor(int socket, int fd) {
    char byte = 0;
    struct iovec part = {&byte, 1};
    union { struct cmsghdr header; char room[CMSG_SPACE(sizeof(int))]; } control;
    memset(&control, 0, sizeof control);
    struct msghdr message = {0};
    message.msg_iov = &part;
    message.msg_iovlen = 1;
    message.msg_control = control.room;
    message.msg_controllen = sizeof control.room;
    struct cmsghdr *header = CMSG_FIRSTHDR(&message);
    header->cmsg_level = SOL_SOCKET;
    header->cmsg_type = SCM_RIGHTS;
    header->cmsg_len = CMSG_LEN(sizeof(int));
    memcpy(CMSG_DATA(header), &fd, sizeof fd);
    ssize_t sent;
    do sent = sendmsg(socket, &message, MSG_NOSIGNAL); while (sent < 0 && errno == EINTR);
    return sent == 1 ? 0 : -1;
}

/* Hand the worker the relay's region (descriptor ``fd``), the plan's place in it (``n`` bytes
 * at ``at``) and which of its FMUs the worker's is (``me``): the worker's status; ERROR, with
 * nothing sent, where it cannot take one. */
Status orchestrate_proxy_relay_plan(void *c, int fd, int me, size_t at, size_t n) {
    Proxy *p = c;
    if (!orchestrate_proxy_relay_capable(p) || p->request.size + 28 > p->channel.shared->capacity) return ERROR;
    /* the descriptor ahead of the request: the worker takes it from the stream once it reads the request */
    if (send_descriptor(p->channel.fd, fd)) return fail(p, "the relay's plan", CHANNEL_CLOSED);
    forget_cache(p);
    start_call(p, OP_RELAY_PLAN);
    put_u32(&p->request, (uint32_t)me);
    put_u64(&p->request, at);
    put_u64(&p->request, n);
    return answered(p, "the relay's plan");
}

/* The name of the call the worker makes now (its state ``w`` in the region). */
static void relay_call_name(const Proxy *p, const RelayWorker *w, char *name, size_t room) {
    uint32_t call = __atomic_load_n(&w->call, __ATOMIC_ACQUIRE);
    const char *type = w->kind < KIND_COUNT ? KIND_NAMES[p->fmi3][w->kind] : NULL;
    if (call == GET + 1 || call == SET + 1)
        snprintf(name, room, "%s%s%s", prefix(p), call == GET + 1 ? "Get" : "Set", type ? type : "?");
    else
        snprintf(name, room, "%s", do_step_name(p));
}

/* Ask the worker to run points first .. last; the reply is awaited by relay_poll and taken by
 * relay_end. */
Status orchestrate_proxy_relay_begin(void *c, long long first, long long last) {
    Proxy *p = c;
    forget_cache(p);
    start_call(p, OP_RELAY_RUN);
    put_u64(&p->request, (uint64_t)first);
    put_u64(&p->request, (uint64_t)last);
    return exchange_send(p, do_step_name(p));
}

/* A relaying worker is lost (``how``) in ``call``: what its FMU logged in the block before the
 * call (the worker's checkpoint in the lane), then the loss, to the master's logger. */
static void relay_lost(Proxy *p, const char *call, int how) {
    uint32_t size = __atomic_load_n(&p->channel.in->checkpoint, __ATOMIC_ACQUIRE);
    if (size != ON_STREAM && size <= p->channel.shared->capacity) {
        buffer_clear(&p->reply);
        put(&p->reply, p->channel.in_body, size);
        forward_logs(p, &p->reply);
    }
    fail(p, call, how);
}

/* Where the block is: 1 the reply has come, 0 not yet, -1 the worker is lost: it crashed or
 * ended (named by the call it made, from its state ``worker`` in the region), or its call has
 * outlasted the call timeout (the worker killed); its message is logged and every later call
 * returns Fatal. */
int orchestrate_proxy_relay_poll(void *c, const void *worker) {
    Proxy *p = c;
    const RelayWorker *w = worker;
    if (p->failed) return -1;
    if (__atomic_load_n(&p->channel.in->posted, __ATOMIC_ACQUIRE) != p->channel.received) return 1;
    char name[48];
    if (peer_gone(&p->channel)) {
        if (__atomic_load_n(&p->channel.in->posted, __ATOMIC_ACQUIRE) != p->channel.received) return 1;
        relay_call_name(p, w, name, sizeof name);
        relay_lost(p, name, CHANNEL_CLOSED);
        return -1;
    }
    if (p->timeout_ms > 0 && __atomic_load_n(&w->call, __ATOMIC_ACQUIRE) &&
        relay_now_ns() - w->since_ns > (long long)p->timeout_ms * 1000000LL) {
        relay_call_name(p, w, name, sizeof name);
        relay_lost(p, name, CHANNEL_TIMEOUT);
        return -1;
    }
    return 0;
}

/* The block's reply: what the FMU logged, to the master's logger; its status. */
Status orchestrate_proxy_relay_end(void *c) { return answer(c, do_step_name(c)); }

/* ---- FMU states ---- */

static Status get_state(Proxy *p, void **state, const char *call) {
    forget_cache(p);
    start_call(p, OP_GET_STATE);
    put_u64(&p->request, (uint64_t)(uintptr_t)*state);
    Status status = answered(p, call);
    if (status <= WARNING && !p->failed) *state = (void *)(uintptr_t)take_u64(&p->reply);
    return status;
}

static Status state_call(Proxy *p, uint32_t op, void *state, const char *call) {
    forget_cache(p);
    start_call(p, op);
    put_u64(&p->request, (uint64_t)(uintptr_t)state);
    return answered(p, call);
}

static Status serialized_size(Proxy *p, void *state, size_t *size, const char *call) {
    forget_cache(p);
    start_call(p, OP_SERIALIZE);
    put_u64(&p->request, (uint64_t)(uintptr_t)state);
    Status status = answered(p, call);
    if (status > WARNING || p->failed) return status;
    uint64_t n = take_u64(&p->reply);
    const void *bytes = take(&p->reply, n);
    if (!bytes && n) return fail(p, call, CHANNEL_CLOSED);
    buffer_clear(&p->serialized);
    put(&p->serialized, bytes, n);
    p->serialized_state = (uint64_t)(uintptr_t)state;
    *size = n;
    return status;
}

static Status serialize(Proxy *p, void *state, unsigned char *bytes, size_t size, const char *call) {
    if (p->serialized_state != (uint64_t)(uintptr_t)state || p->serialized.size != size) {
        size_t n = 0;
        Status status = serialized_size(p, state, &n, call);
        if (status > WARNING) return status;
        if (n != size) return ERROR;
    }
    memcpy(bytes, p->serialized.data, size);
    return OK;
}

static Status deserialize(Proxy *p, const unsigned char *bytes, size_t size, void **state, const char *call) {
    forget_cache(p);
    start_call(p, OP_DESERIALIZE);
    put_u64(&p->request, size);
    put(&p->request, bytes, size);
    Status status = answered(p, call);
    if (status <= WARNING && !p->failed) *state = (void *)(uintptr_t)take_u64(&p->reply);
    return status;
}

static Status experiment(Proxy *p, int tolerance_defined, double tolerance, double start, int stop_defined,
                         double stop, const char *call) {
    forget_cache(p);
    start_call(p, OP_EXPERIMENT);
    put_i32(&p->request, tolerance_defined);
    put_f64(&p->request, tolerance);
    put_f64(&p->request, start);
    put_i32(&p->request, stop_defined);
    put_f64(&p->request, stop);
    return answered(p, call);
}

static Status debug_logging(Proxy *p, int on, size_t n, const char *const categories[], const char *call) {
    forget_cache(p);
    start_call(p, OP_DEBUG_LOGGING);
    put_i32(&p->request, on);
    put_u64(&p->request, n);
    for (size_t i = 0; i < n; i++) put_text(&p->request, categories[i]);
    return answered(p, call);
}

static void free_instance(Proxy *p) {
    if (!p) return;
    if (!p->failed && p->channel.fd >= 0) {
        start_call(p, OP_FREE);
        uint32_t done;
        if (exchange(p, p->fmi3 ? "fmi3FreeInstance" : "fmi2FreeInstance", &done) == OK) reap(p, 2000);
    }
    release(p);
}

/* ---- FMI 2.0 ---- */

const char *fmi2GetTypesPlatform(void) { return "default"; }
const char *fmi2GetVersion(void) { return "2.0"; }

void *fmi2Instantiate(const char *name, int type, const char *guid, const char *resources,
                      const Fmi2Callbacks *callbacks, int visible, int logging) {
    Proxy *p = spawn(name, 0);
    if (!p) return NULL;
    if (callbacks) p->callbacks = *callbacks;
    if (p->channel.fd >= 0) {
        start_call(p, OP_INSTANTIATE2);
        put_text(&p->request, name);
        put_i32(&p->request, type);
        put_text(&p->request, guid);
        put_text(&p->request, resources);
        put_i32(&p->request, visible);
        put_i32(&p->request, logging);
    }
    return started(p, "fmi2Instantiate");
}

void fmi2FreeInstance(void *c) { free_instance(c); }
Status fmi2SetDebugLogging(void *c, int on, size_t n, const char *const categories[]) {
    return debug_logging(c, on, n, categories, "fmi2SetDebugLogging");
}
Status fmi2SetupExperiment(void *c, int tolerance_defined, double tolerance, double start, int stop_defined,
                           double stop) {
    return experiment(c, tolerance_defined, tolerance, start, stop_defined, stop, "fmi2SetupExperiment");
}
Status fmi2EnterInitializationMode(void *c) {
    return simple(c, SIMPLE_ENTER_INITIALIZATION, "fmi2EnterInitializationMode");
}
Status fmi2ExitInitializationMode(void *c) { return simple(c, SIMPLE_EXIT_INITIALIZATION, "fmi2ExitInitializationMode"); }
Status fmi2Terminate(void *c) { return simple(c, SIMPLE_TERMINATE, "fmi2Terminate"); }
Status fmi2Reset(void *c) { return simple(c, SIMPLE_RESET, "fmi2Reset"); }

#define FMI2_ACCESS(Type, kind)                                                                                  \
    Status fmi2Get##Type(void *c, const ValueReference vr[], size_t n, void *values) {                          \
        return get_values(c, kind, vr, n, values, n, "fmi2Get" #Type);                                          \
    }                                                                                                           \
    Status fmi2Set##Type(void *c, const ValueReference vr[], size_t n, const void *values) {                    \
        return set_values(c, kind, vr, n, values, n, "fmi2Set" #Type);                                          \
    }
FMI2_ACCESS(Real, KIND_FLOAT64)
FMI2_ACCESS(Integer, KIND_INT32)
FMI2_ACCESS(Boolean, KIND_FMI2_BOOLEAN)
FMI2_ACCESS(String, KIND_STRING)

Status fmi2DoStep(void *c, double time, double step, int no_set_prior) {
    return do_step(c, time, step, no_set_prior, NULL, NULL, "fmi2DoStep");
}
Status fmi2CancelStep(void *c) {
    Proxy *p = c;
    forget_cache(p);
    start_call(p, OP_CANCEL);
    return answered(p, "fmi2CancelStep");
}
Status fmi2GetFMUstate(void *c, void **state) { return get_state(c, state, "fmi2GetFMUstate"); }
Status fmi2SetFMUstate(void *c, void *state) { return state_call(c, OP_SET_STATE, state, "fmi2SetFMUstate"); }
Status fmi2FreeFMUstate(void *c, void **state) {
    Status status = state_call(c, OP_FREE_STATE, *state, "fmi2FreeFMUstate");
    if (status <= WARNING) *state = NULL;
    return status;
}
Status fmi2SerializedFMUstateSize(void *c, void *state, size_t *size) {
    return serialized_size(c, state, size, "fmi2SerializedFMUstateSize");
}
Status fmi2SerializeFMUstate(void *c, void *state, unsigned char bytes[], size_t size) {
    return serialize(c, state, bytes, size, "fmi2SerializeFMUstate");
}
Status fmi2DeSerializeFMUstate(void *c, const unsigned char bytes[], size_t size, void **state) {
    return deserialize(c, bytes, size, state, "fmi2DeSerializeFMUstate");
}

static Status status_of(Proxy *p, uint32_t type, int which, void *value, const char *call) {
    forget_cache(p);
    start_call(p, OP_STATUS);
    put_u32(&p->request, type);
    put_i32(&p->request, which);
    Status status = answered(p, call);
    if (status > WARNING || p->failed) return status;
    if (type == STATUS_REAL) {
        *(double *)value = take_f64(&p->reply);
    } else if (type == STATUS_STRING) {
        const char *text = take_text(&p->reply);
        for (size_t i = 0; i < p->ntexts; i++) free(p->texts[i]);
        free(p->texts);
        p->texts = calloc(1, sizeof *p->texts);
        p->ntexts = 1;
        p->texts[0] = text ? strdup(text) : NULL;
        *(const char **)value = p->texts[0];
    } else {
        *(int *)value = take_i32(&p->reply);
    }
    return status;
}
Status fmi2GetStatus(void *c, int which, int *value) { return status_of(c, STATUS_STATUS, which, value, "fmi2GetStatus"); }
Status fmi2GetRealStatus(void *c, int which, double *value) {
    return status_of(c, STATUS_REAL, which, value, "fmi2GetRealStatus");
}
Status fmi2GetIntegerStatus(void *c, int which, int *value) {
    return status_of(c, STATUS_INTEGER, which, value, "fmi2GetIntegerStatus");
}
Status fmi2GetBooleanStatus(void *c, int which, int *value) {
    return status_of(c, STATUS_BOOLEAN, which, value, "fmi2GetBooleanStatus");
}
Status fmi2GetStringStatus(void *c, int which, const char **value) {
    return status_of(c, STATUS_STRING, which, value, "fmi2GetStringStatus");
}

/* What a co-simulation master does not call, not forwarded: Error, and a message saying so. */
static Status not_forwarded(Proxy *p, const char *call) {
    char message[200];
    snprintf(message, sizeof message, "%s is not forwarded to an isolated FMU", call);
    if (p) log_to_master(p, ERROR, "logStatusError", message);
    return ERROR;
}
Status fmi2GetDirectionalDerivative(void *c) { return not_forwarded(c, "fmi2GetDirectionalDerivative"); }
Status fmi2SetRealInputDerivatives(void *c) { return not_forwarded(c, "fmi2SetRealInputDerivatives"); }
Status fmi2GetRealOutputDerivatives(void *c) { return not_forwarded(c, "fmi2GetRealOutputDerivatives"); }

/* ---- FMI 3.0 ---- */

const char *fmi3GetVersion(void) { return "3.0"; }

/* An FMI 3.0 instance (``op``: OP_INSTANTIATE3 or OP_INSTANTIATE3_ME) in a new worker. */
static Proxy *instantiate3(uint32_t op, const char *name, const char *token, const char *resources, int visible,
                           int logging, void *environment, Fmi3Logger *logger, const char *call) {
    Proxy *p = spawn(name, 1);
    if (!p) return NULL;
    p->log3 = logger;
    p->environment3 = environment;
    if (p->channel.fd >= 0) {
        start_call(p, op);
        put_text(&p->request, name);
        put_text(&p->request, token);
        put_text(&p->request, resources);
        put_i32(&p->request, visible);
        put_i32(&p->request, logging);
    }
    return started(p, call);
}

void *fmi3InstantiateCoSimulation(const char *name, const char *token, const char *resources, _Bool visible,
                                  _Bool logging, _Bool event_mode, _Bool early_return,
                                  const ValueReference required[], size_t nrequired, void *environment,
                                  Fmi3Logger *logger, void *intermediate_update) {
    (void)event_mode; (void)early_return; (void)required; (void)nrequired; (void)intermediate_update;
    return instantiate3(OP_INSTANTIATE3, name, token, resources, visible, logging, environment, logger,
                        "fmi3InstantiateCoSimulation");
}

void fmi3FreeInstance(void *c) { free_instance(c); }
Status fmi3SetDebugLogging(void *c, _Bool on, size_t n, const char *const categories[]) {
    return debug_logging(c, on, n, categories, "fmi3SetDebugLogging");
}
Status fmi3EnterInitializationMode(void *c, _Bool tolerance_defined, double tolerance, double start,
                                   _Bool stop_defined, double stop) {
    return experiment(c, tolerance_defined, tolerance, start, stop_defined, stop, "fmi3EnterInitializationMode");
}
Status fmi3ExitInitializationMode(void *c) { return simple(c, SIMPLE_EXIT_INITIALIZATION, "fmi3ExitInitializationMode"); }
Status fmi3Terminate(void *c) { return simple(c, SIMPLE_TERMINATE, "fmi3Terminate"); }
Status fmi3Reset(void *c) { return simple(c, SIMPLE_RESET, "fmi3Reset"); }

#define FMI3_ACCESS(Type, kind)                                                                                  \
    Status fmi3Get##Type(void *c, const ValueReference vr[], size_t nvr, void *values, size_t n) {              \
        return get_values(c, kind, vr, nvr, values, n, "fmi3Get" #Type);                                       \
    }                                                                                                           \
    Status fmi3Set##Type(void *c, const ValueReference vr[], size_t nvr, const void *values, size_t n) {        \
        return set_values(c, kind, vr, nvr, values, n, "fmi3Set" #Type);                                       \
    }
FMI3_ACCESS(Float64, KIND_FLOAT64)
FMI3_ACCESS(Float32, KIND_FLOAT32)
FMI3_ACCESS(Int8, KIND_INT8)
FMI3_ACCESS(UInt8, KIND_UINT8)
FMI3_ACCESS(Int16, KIND_INT16)
FMI3_ACCESS(UInt16, KIND_UINT16)
FMI3_ACCESS(Int32, KIND_INT32)
FMI3_ACCESS(UInt32, KIND_UINT32)
FMI3_ACCESS(Int64, KIND_INT64)
FMI3_ACCESS(UInt64, KIND_UINT64)
FMI3_ACCESS(Boolean, KIND_FMI3_BOOLEAN)
FMI3_ACCESS(String, KIND_STRING)

Status fmi3DoStep(void *c, double time, double step, _Bool no_set_prior, _Bool *event, _Bool *terminate,
                  _Bool *early, double *last) {
    int flags[3] = {0, 0, 0};
    double reached = time;
    Status status = do_step(c, time, step, no_set_prior, flags, &reached, "fmi3DoStep");
    if (event) *event = flags[0] != 0;
    if (terminate) *terminate = flags[1] != 0;
    if (early) *early = flags[2] != 0;
    if (last) *last = reached;
    return status;
}
Status fmi3GetFMUState(void *c, void **state) { return get_state(c, state, "fmi3GetFMUState"); }
Status fmi3SetFMUState(void *c, void *state) { return state_call(c, OP_SET_STATE, state, "fmi3SetFMUState"); }
Status fmi3FreeFMUState(void *c, void **state) {
    Status status = state_call(c, OP_FREE_STATE, *state, "fmi3FreeFMUState");
    if (status <= WARNING) *state = NULL;
    return status;
}
Status fmi3SerializedFMUStateSize(void *c, void *state, size_t *size) {
    return serialized_size(c, state, size, "fmi3SerializedFMUStateSize");
}
Status fmi3SerializeFMUState(void *c, void *state, unsigned char bytes[], size_t size) {
    return serialize(c, state, bytes, size, "fmi3SerializeFMUState");
}
Status fmi3DeserializeFMUState(void *c, const unsigned char bytes[], size_t size, void **state) {
    return deserialize(c, bytes, size, state, "fmi3DeserializeFMUState");
}

#define NOT_FORWARDED3(name) \
    Status name(void *c) { return not_forwarded(c, #name); }
NOT_FORWARDED3(fmi3ActivateModelPartition)
NOT_FORWARDED3(fmi3EnterConfigurationMode)
NOT_FORWARDED3(fmi3EnterStepMode)
NOT_FORWARDED3(fmi3EvaluateDiscreteStates)
NOT_FORWARDED3(fmi3ExitConfigurationMode)
NOT_FORWARDED3(fmi3GetAdjointDerivative)
NOT_FORWARDED3(fmi3GetBinary)
NOT_FORWARDED3(fmi3GetClock)
NOT_FORWARDED3(fmi3GetDirectionalDerivative)
NOT_FORWARDED3(fmi3GetIntervalDecimal)
NOT_FORWARDED3(fmi3GetIntervalFraction)
NOT_FORWARDED3(fmi3GetNumberOfVariableDependencies)
NOT_FORWARDED3(fmi3GetOutputDerivatives)
NOT_FORWARDED3(fmi3GetShiftDecimal)
NOT_FORWARDED3(fmi3GetShiftFraction)
NOT_FORWARDED3(fmi3GetVariableDependencies)
NOT_FORWARDED3(fmi3SetBinary)
NOT_FORWARDED3(fmi3SetClock)
NOT_FORWARDED3(fmi3SetIntervalDecimal)
NOT_FORWARDED3(fmi3SetIntervalFraction)
NOT_FORWARDED3(fmi3SetShiftDecimal)
NOT_FORWARDED3(fmi3SetShiftFraction)
void *fmi3InstantiateScheduledExecution(void) { return NULL; } /* not forwarded */

/* ---- Model Exchange (FMI 2.0 and 3.0) ----
 * The master integrates the FMU (orchestrate.master.model_exchange): setTime and
 * setContinuousStates in continuous-time or event mode are buffered as the sets are (their
 * status returned by the next call that needs an answer), so that a right-hand side -- time,
 * states, derivatives -- is one exchange. */

/* pending_sets' codes of the buffered Model Exchange calls (past the value kinds) */
enum { BUFFERED_TIME = 0x100, BUFFERED_STATES };

static const char *buffered_model_exchange_set(uint32_t kind) {
    return kind == BUFFERED_TIME ? "Time" : kind == BUFFERED_STATES ? "ContinuousStates" : "?";
}

/* A setTime / setContinuousStates started (its arguments put): buffered when stepping and
 * batched, as a set is. */
static Status buffered(Proxy *p, uint32_t code, const char *call) {
    if (!p->stepping || !p->batched) return answered(p, call);
    note_buffered(p, code, NULL, 0);
    return OK;
}

static Status set_time(Proxy *p, double time, const char *call) {
    if (p->failed) return FATAL;
    forget_cache(p);
    start_call(p, OP_SET_TIME);
    put_f64(&p->request, time);
    return buffered(p, BUFFERED_TIME, call);
}

static Status set_states(Proxy *p, const double states[], size_t n, const char *call) {
    if (p->failed) return FATAL;
    forget_cache(p);
    start_call(p, OP_SET_STATES);
    put_u64(&p->request, n);
    put(&p->request, states, n * sizeof *states);
    return buffered(p, BUFFERED_STATES, call);
}

/* Derivatives, event indicators, states or nominals (ME_*) into ``values``. */
static Status model_exchange_get(Proxy *p, uint32_t which, double values[], size_t n, const char *call) {
    forget_cache(p);
    start_call(p, OP_ME_GET);
    put_u32(&p->request, which);
    put_u64(&p->request, n);
    Status status = answered(p, call);
    if (status > WARNING || p->failed) return status;
    const void *bytes = take(&p->reply, n * sizeof *values);
    if (!bytes && n) return fail(p, call, CHANNEL_CLOSED);
    memcpy(values, bytes, n * sizeof *values);
    return status;
}

/* newDiscreteStates / updateDiscreteStates: ``flags`` needed, terminate, nominals changed,
 * values changed, next event time defined; ``next`` that time. */
static Status update_discrete_states(Proxy *p, int flags[5], double *next, const char *call) {
    forget_cache(p);
    start_call(p, OP_UPDATE_DISCRETE);
    Status status = answered(p, call);
    if (status > WARNING || p->failed) return status;
    for (int i = 0; i < 5; i++) flags[i] = take_i32(&p->reply);
    *next = take_f64(&p->reply);
    return p->reply.short_read ? fail(p, call, CHANNEL_CLOSED) : status;
}

static Status completed_integrator_step(Proxy *p, int no_set_prior, int flags[2], const char *call) {
    forget_cache(p);
    start_call(p, OP_COMPLETED_STEP);
    put_i32(&p->request, no_set_prior);
    Status status = answered(p, call);
    if (status > WARNING || p->failed) return status;
    for (int i = 0; i < 2; i++) flags[i] = take_i32(&p->reply);
    return p->reply.short_read ? fail(p, call, CHANNEL_CLOSED) : status;
}

Status fmi2NewDiscreteStates(void *c, Fmi2EventInfo *info) {
    int flags[5] = {0};
    double next = 0;
    Status status = update_discrete_states(c, flags, &next, "fmi2NewDiscreteStates");
    info->needed = flags[0], info->terminate = flags[1], info->nominals_changed = flags[2];
    info->values_changed = flags[3], info->next_defined = flags[4], info->next = next;
    return status;
}
Status fmi2CompletedIntegratorStep(void *c, int no_set_prior, int *enter_event_mode, int *terminate) {
    int flags[2] = {0, 0};
    Status status = completed_integrator_step(c, no_set_prior, flags, "fmi2CompletedIntegratorStep");
    *enter_event_mode = flags[0];
    *terminate = flags[1];
    return status;
}
/* The calls of the same form in FMI 2.0 and 3.0 (the derivatives' names differ). */
#define MODEL_EXCHANGE_CALLS(prefix, Derivatives)                                                              \
    Status prefix##EnterEventMode(void *c) { return simple(c, SIMPLE_ENTER_EVENT_MODE, #prefix "EnterEventMode"); } \
    Status prefix##EnterContinuousTimeMode(void *c) {                                                           \
        return simple(c, SIMPLE_ENTER_CONTINUOUS_TIME_MODE, #prefix "EnterContinuousTimeMode");                 \
    }                                                                                                           \
    Status prefix##SetTime(void *c, double time) { return set_time(c, time, #prefix "SetTime"); }              \
    Status prefix##SetContinuousStates(void *c, const double x[], size_t n) {                                  \
        return set_states(c, x, n, #prefix "SetContinuousStates");                                             \
    }                                                                                                           \
    Status prefix##Derivatives(void *c, double dx[], size_t n) {                                               \
        return model_exchange_get(c, ME_DERIVATIVES, dx, n, #prefix #Derivatives);                            \
    }                                                                                                           \
    Status prefix##GetEventIndicators(void *c, double z[], size_t n) {                                         \
        return model_exchange_get(c, ME_EVENT_INDICATORS, z, n, #prefix "GetEventIndicators");                 \
    }                                                                                                           \
    Status prefix##GetContinuousStates(void *c, double x[], size_t n) {                                        \
        return model_exchange_get(c, ME_STATES, x, n, #prefix "GetContinuousStates");                          \
    }                                                                                                           \
    Status prefix##GetNominalsOfContinuousStates(void *c, double nominals[], size_t n) {                       \
        return model_exchange_get(c, ME_NOMINALS, nominals, n, #prefix "GetNominalsOfContinuousStates");       \
    }
MODEL_EXCHANGE_CALLS(fmi2, GetDerivatives)
MODEL_EXCHANGE_CALLS(fmi3, GetContinuousStateDerivatives)

void *fmi3InstantiateModelExchange(const char *name, const char *token, const char *resources, _Bool visible,
                                   _Bool logging, void *environment, Fmi3Logger *logger) {
    return instantiate3(OP_INSTANTIATE3_ME, name, token, resources, visible, logging, environment, logger,
                        "fmi3InstantiateModelExchange");
}
Status fmi3UpdateDiscreteStates(void *c, _Bool *needed, _Bool *terminate, _Bool *nominals_changed,
                                _Bool *values_changed, _Bool *next_defined, double *next) {
    int flags[5] = {0};
    double at = 0;
    Status status = update_discrete_states(c, flags, &at, "fmi3UpdateDiscreteStates");
    _Bool *out[5] = {needed, terminate, nominals_changed, values_changed, next_defined};
    for (int i = 0; i < 5; i++)
        if (out[i]) *out[i] = flags[i] != 0;
    if (next) *next = at;
    return status;
}
Status fmi3CompletedIntegratorStep(void *c, _Bool no_set_prior, _Bool *enter_event_mode, _Bool *terminate) {
    int flags[2] = {0, 0};
    Status status = completed_integrator_step(c, no_set_prior, flags, "fmi3CompletedIntegratorStep");
    if (enter_event_mode) *enter_event_mode = flags[0] != 0;
    if (terminate) *terminate = flags[1] != 0;
    return status;
}
static Status model_exchange_count(Proxy *p, uint32_t which, size_t *n, const char *call) {
    forget_cache(p);
    start_call(p, OP_ME_COUNT);
    put_u32(&p->request, which);
    Status status = answered(p, call);
    if (status > WARNING || p->failed) return status;
    *n = (size_t)take_u64(&p->reply);
    return p->reply.short_read ? fail(p, call, CHANNEL_CLOSED) : status;
}
Status fmi3GetNumberOfContinuousStates(void *c, size_t *n) {
    return model_exchange_count(c, 0, n, "fmi3GetNumberOfContinuousStates");
}
Status fmi3GetNumberOfEventIndicators(void *c, size_t *n) {
    return model_exchange_count(c, 1, n, "fmi3GetNumberOfEventIndicators");
}
