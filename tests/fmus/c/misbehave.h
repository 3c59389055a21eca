/* What tests/fmus/c/Hostile.c (FMI 2.0) and Hostile3.c (FMI 3.0) do from misbehave_time on,
 * by their parameter mode: 0 behave, 1 call exit(0), 2 call abort(), 3 write a field through
 * a null pointer, 4 spin forever, 5 take SLOW_STEP_S of wall time (a paced run's overrun:
 * tests/test_real_time.py), 6 refuse the call (it returns Error, its log saying why); and in
 * which call, by their parameter misbehave_in: 0 doStep, 1 the get of Float64 / Real values
 * (fmi2GetReal, fmi3GetFloat64: the output y a connection or the results row reads), 2 their
 * set (fmi2SetReal, fmi3SetFloat64: the input u a connection sets). The doStep from t, the
 * get and set while the FMU is at t, misbehave where t >= misbehave_time. */
#include <stddef.h>
#include <stdlib.h>
#include <time.h>

enum { BEHAVE, EXIT, ABORT, NULL_WRITE, SPIN, SLOW, REFUSE };
enum { IN_DO_STEP, IN_GET, IN_SET };  /* misbehave_in */
/* The mode an instance starts in: BEHAVE, unless compiled with -DINITIAL_MODE=n (an FMU that
 * misbehaves at its start values, for the compliance checker, which sets no parameter). */
#ifndef INITIAL_MODE
#define INITIAL_MODE BEHAVE
#endif

#ifdef RECORD_LOADERS
/* Compiled with -DRECORD_LOADERS, the binary appends the program of each process that loads
 * it to the file $HOSTILE_LOADERS: a test that a process never loads it. */
#include <stdio.h>
#include <unistd.h>
__attribute__((constructor)) static void record_loader(void) {
    const char *file = getenv("HOSTILE_LOADERS");
    char program[4096];
    ssize_t n = readlink("/proc/self/exe", program, sizeof program - 1);
    FILE *record = file && n > 0 ? fopen(file, "a") : NULL;
    if (!record) return;
    program[n] = 0;
    fprintf(record, "%s\n", program);
    fclose(record);
}
#endif
#define SLOW_STEP_S 0.1

/* Whether a call at ``time`` misbehaves: ``step`` (the step from ``time``, or the last step
 * for a get or set) sets the tolerance of a time that the sum of the steps reached. */
static int misbehaves_at(double time, double misbehave_time, double step) {
    return time >= misbehave_time - 1e-9 * step;
}

/* Do what ``mode`` says; 1 where the call is to refuse (REFUSE), else 0. */
static int misbehave(int mode) {
    switch (mode) {
    case EXIT: exit(0);
    case ABORT: abort();
    case NULL_WRITE: { /* a field of a struct through a null pointer: address 0 itself may be
                        * writable in some virtual machines, address 16 is not */
        volatile struct { double pad[2]; int field; } *volatile nothing = NULL;
        nothing->field = 1;
        break;
    }
    case SPIN: for (volatile unsigned long spin = 0;; spin++) {} break;
    case SLOW: {  /* a signal does not shorten the step */
        struct timespec pause = { 0, (long)(SLOW_STEP_S * 1e9) };
        while (nanosleep(&pause, &pause) != 0) {}
        break;
    }
    case REFUSE: return 1;
    default: break;
    }
    return 0;
}
