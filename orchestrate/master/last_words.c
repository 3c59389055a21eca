/* The last words of a run whose FMU takes the process down: an FMU that calls exit(), aborts
 * or crashes (SIGSEGV, SIGBUS, SIGFPE, SIGILL) in the master's own process.
 *
 * While a run is armed (orchestrate/master/last_words.py), the master notes in
 * a ``Where`` struct of Python's which FMU call is under way (an index into the names Python prepared),
 * the communication time, and how many rows the results file holds. A C atexit handler and
 * fatal-signal handlers then write the run's failed sidecar and a one-line message on stderr
 * from templates Python prepared in advance, filling in those fields. They only call
 * async-signal-safe functions (open, write, close, rename, clock_gettime, sigaction, raise,
 * _exit) and format numbers themselves: the process state after a crash cannot be trusted
 * with more (no malloc, no stdio, no Python).
 *
 * A signal is then raised again with the handler found before, so the exit status still
 * shows it (134 for SIGABRT, 139 for SIGSEGV); exit() ends the process with status 1 instead
 * of the status the FMU gave, which would often be 0: a run cut short never looks like a
 * success.
 *
 * Templates are text in which "\001" and a letter stand for a field: c the component
 * (escaped for JSON in the sidecar), f the FMI function, t the simulated time, r the rows in
 * the results file, w the wall time since arming, h what happened ("called exit()", ...). */
#define _XOPEN_SOURCE 700  /* sigaltstack, SA_ONSTACK */
#include <errno.h>
#include <fcntl.h>
#include <signal.h>
#include <stdio.h>   /* rename only */
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

typedef struct {
    volatile long long call;   /* the FMU call under way: an index into the prepared names; -1 none */
    volatile double time;      /* the communication point it belongs to */
    volatile long long rows;   /* rows the results file holds */
} Where;

static Where nowhere = {-1, 0.0, 0};
static Where *volatile where = &nowhere;
/* A thread of the compiled loop's own notes of its FMU calls (step_loop.c: each thread that
 * steps FMUs notes in a Where of its own, since one shared would be written by every call of
 * every thread); NULL: the thread notes in ``where``. Initial-exec, so that the handler reads
 * it with a plain load, no allocation. */
static __thread Where *thread_where __attribute__((tls_model("initial-exec")));

/* The notes of the FMU call under way in this thread: its own, else the run's. */
static const Where *noted(void) { return thread_where ? thread_where : where; }

static volatile sig_atomic_t armed;
static int exit_handlers;  /* registered so far */
enum { MOST_EXIT_HANDLERS = 1000 };
static struct timespec armed_at;

/* prepared by Python, kept alive there while armed */
static const char *const *volatile components_json, *const *volatile components_text,
    *const *volatile functions;
static volatile long long call_count;
static const char *volatile sidecar_template, *volatile sidecar_path, *volatile sidecar_scratch;
static const char *volatile message_template;

enum { FATAL_SIGNALS = 5 };
static const int fatal_signals[FATAL_SIGNALS] = {SIGSEGV, SIGABRT, SIGBUS, SIGFPE, SIGILL};
static struct sigaction previous[FATAL_SIGNALS];
static char alternate_stack[1 << 16];   /* a stack overflow's SIGSEGV needs a stack of its own */

static void put(int fd, const char *text, size_t length) {
    while (length > 0) {
        ssize_t written = write(fd, text, length);
        if (written < 0 && errno == EINTR)
            continue;
        if (written <= 0)
            return;
        text += written;
        length -= (size_t)written;
    }
}

static void put_text(int fd, const char *text) { if (text) put(fd, text, strlen(text)); }

static void put_integer(int fd, long long value) {
    char digits[24];
    int n = 0;
    unsigned long long magnitude = value < 0 ? 0ULL - (unsigned long long)value : (unsigned long long)value;
    do { digits[sizeof digits - 1 - n++] = (char)('0' + magnitude % 10); magnitude /= 10; } while (magnitude);
    if (value < 0) digits[sizeof digits - 1 - n++] = '-';
    put(fd, digits + sizeof digits - n, (size_t)n);
}

/* A time in seconds with at most 9 decimals, trailing zeros dropped (0.5, 12, 1e-09 as
 * 0.000000001); beyond 1e15 s, or not finite, the whole seconds only. */
static void put_seconds(int fd, double value) {
    if (!(value == value) || value > 9e18 || value < -9e18) { put_text(fd, "0"); return; }
    if (value < 0) { put_text(fd, "-"); value = -value; }
    long long whole = (long long)value;
    long long fraction = value < 1e15 ? (long long)((value - (double)whole) * 1e9 + 0.5) : 0;
    if (fraction >= 1000000000LL) { whole += 1; fraction -= 1000000000LL; }
    put_integer(fd, whole);
    if (fraction == 0) return;
    char digits[10] = {'.'};
    int last = 9;
    for (int i = 9; i >= 1; i--) { digits[i] = (char)('0' + fraction % 10); fraction /= 10; }
    while (digits[last] == '0') last--;
    put(fd, digits, (size_t)last + 1);
}

static double seconds_since_armed(void) {
    struct timespec now;
    clock_gettime(CLOCK_MONOTONIC, &now);
    return (double)(now.tv_sec - armed_at.tv_sec) + 1e-9 * (double)(now.tv_nsec - armed_at.tv_nsec);
}

static void fill(int fd, const char *template, const char *how, int json) {
    long long call = noted()->call;
    int known = call >= 0 && call < call_count;
    for (const char *at = template; at && *at; at++) {
        if (*at != '\001' || !at[1]) { put(fd, at, 1); continue; }
        switch (*++at) {
        case 'c': put_text(fd, known ? (json ? components_json : components_text)[call] : "?"); break;
        case 'f': put_text(fd, known ? functions[call] : "a call the master did not note"); break;
        case 't': put_seconds(fd, noted()->time); break;
        case 'r': put_integer(fd, where->rows); break;
        case 'w': put_seconds(fd, seconds_since_armed()); break;
        case 'h': put_text(fd, how); break;
        default: break;
        }
    }
}

/* Once per process: the sidecar (written beside, then renamed over the "running" one) and the
 * message. */
static void speak(const char *how) {
    if (!armed)
        return;
    armed = 0;
    if (sidecar_template && sidecar_path && sidecar_scratch) {
        int fd = open(sidecar_scratch, O_WRONLY | O_CREAT | O_TRUNC, 0644);
        if (fd >= 0) {
            fill(fd, sidecar_template, how, 1);
            close(fd);
            rename(sidecar_scratch, sidecar_path);
        }
    }
    fill(2, message_template, how, 0);
}

static const char *signal_text(int signal_number) {
    switch (signal_number) {
    case SIGSEGV: return "crashed (SIGSEGV, an invalid memory access)";
    case SIGABRT: return "aborted (SIGABRT)";
    case SIGBUS: return "crashed (SIGBUS, an invalid memory access)";
    case SIGFPE: return "crashed (SIGFPE, an arithmetic fault)";
    default: return "crashed (SIGILL, an illegal instruction)";
    }
}

static void on_fatal_signal(int signal_number) {
    int saved = errno;
    speak(signal_text(signal_number));
    for (int i = 0; i < FATAL_SIGNALS; i++)
        if (fatal_signals[i] == signal_number)
            sigaction(signal_number, &previous[i], NULL);
    /* delivered again once this handler returns (a fault: when the instruction runs again),
     * to the handler found before: by default, the end of the process with this signal */
    raise(signal_number);
    errno = saved;
}

/* SIGINT and SIGTERM go to the handler found (orchestrate.interrupts: the run stops at the
 * next communication point). A second one while the same FMU call is still under way as at
 * the first means that call does not return: the run ends, failed, naming it. */
static volatile sig_atomic_t stop_signals;
static long long stop_call;
static double stop_time;
static struct sigaction previous_stop[2];
static const int stop_signal_numbers[2] = {SIGINT, SIGTERM};

static const char *stuck_text(int signal_number) {
    return signal_number == SIGINT ? "hung (a second SIGINT came before the call returned)"
                                   : "hung (a second SIGTERM came before the call returned)";
}

static void on_stop_signal(int signal_number) {
    int saved = errno;
    int i = signal_number == SIGINT ? 0 : 1;
    if (armed && stop_signals > 0 && where->call == stop_call && where->time == stop_time) {
        speak(stuck_text(signal_number));
        sigaction(signal_number, &previous_stop[i], NULL);
        struct sigaction fallback;
        memset(&fallback, 0, sizeof fallback);
        fallback.sa_handler = SIG_DFL;
        sigemptyset(&fallback.sa_mask);
        sigaction(signal_number, &fallback, NULL);
        raise(signal_number);  /* the end, by this signal, once the handler returns */
        errno = saved;
        return;
    }
    stop_signals++;
    stop_call = where->call;
    stop_time = where->time;
    const struct sigaction *found = &previous_stop[i];
    if (found->sa_flags & SA_SIGINFO) {
        siginfo_t info;
        memset(&info, 0, sizeof info);
        info.si_signo = signal_number;
        found->sa_sigaction(signal_number, &info, NULL);
    } else if (found->sa_handler == SIG_DFL) {  /* as before: the end, by this signal */
        sigaction(signal_number, found, NULL);
        raise(signal_number);
    } else if (found->sa_handler != SIG_IGN) {
        found->sa_handler(signal_number);
    }
    errno = saved;
}

/* Python's, run when an FMU calls exit(): exit() leaves the interpreter intact (it runs
 * the C handlers, not Python's finalization), so Python may still hand the rows it holds
 * to the results file before the sidecar is written. */
static int (*volatile farewell)(void);

void orchestrate_last_words_farewell(int (*python)(void)) { farewell = python; }

static void on_exit_called(void) {
    if (!armed)
        return;
    if (farewell)
        farewell();
    speak("called exit()");
    _exit(1);
}

/* exit() runs the handlers registered last first: those of the FMUs' libraries (C++ static
 * destructors) loaded since the last call would run before ours and may crash in a process an
 * FMU has left in disorder. Called once the FMUs are loaded, ours runs first (and only once:
 * it ends the process). */
void orchestrate_last_words_first_at_exit(void) {
    if (exit_handlers < MOST_EXIT_HANDLERS && atexit(on_exit_called) == 0)
        exit_handlers++;
}

/* Install the handlers and start listening; the names and templates set before hold. */
void orchestrate_last_words_arm(void) {
    orchestrate_last_words_first_at_exit();
    stack_t stack = {0};
    stack.ss_sp = alternate_stack;
    stack.ss_size = sizeof alternate_stack;
    sigaltstack(&stack, NULL);
    struct sigaction action;
    memset(&action, 0, sizeof action);
    action.sa_handler = on_fatal_signal;
    action.sa_flags = SA_ONSTACK;
    sigemptyset(&action.sa_mask);
    for (int i = 0; i < FATAL_SIGNALS; i++)
        sigaction(fatal_signals[i], &action, &previous[i]);
    stop_signals = 0;
    action.sa_handler = on_stop_signal;
    action.sa_flags = 0;
    for (int i = 0; i < 2; i++)
        sigaction(stop_signal_numbers[i], &action, &previous_stop[i]);
    clock_gettime(CLOCK_MONOTONIC, &armed_at);
    where->call = -1;
    where->rows = 0;
    armed = 1;
}

/* Stop listening and give the signals back to the handlers found when arming. */
void orchestrate_last_words_disarm(void) {
    if (!armed)
        return;
    armed = 0;
    for (int i = 0; i < FATAL_SIGNALS; i++)
        sigaction(fatal_signals[i], &previous[i], NULL);
    for (int i = 0; i < 2; i++)
        sigaction(stop_signal_numbers[i], &previous_stop[i], NULL);
}

/* The struct the master notes the call, time and rows in. */
void orchestrate_last_words_where(Where *noted) { where = noted; }

/* Where the calling thread notes its FMU calls from now on (NULL: in the run's Where). */
void orchestrate_last_words_thread_where(Where *own) { thread_where = own; }

/* The component (for JSON and for the terminal) and FMI function of each call index. */
void orchestrate_last_words_calls(long long count, const char *const *json, const char *const *text,
                                  const char *const *names) {
    call_count = 0;  /* a handler meanwhile names no call rather than a half-set one */
    components_json = json;
    components_text = text;
    functions = names;
    call_count = count;
}

/* The templates; a NULL sidecar template: no sidecar is written. */
void orchestrate_last_words_templates(const char *message, const char *sidecar, const char *path,
                                      const char *scratch) {
    sidecar_template = NULL;
    message_template = message;
    sidecar_path = path;
    sidecar_scratch = scratch;
    sidecar_template = sidecar;
}
