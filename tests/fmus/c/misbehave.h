/* What tests/fmus/c/Hostile.c (FMI 2.0) and Hostile3.c (FMI 3.0) do in doStep from
 * misbehave_time on, by their parameter mode: 0 behave, 1 call exit(0), 2 call abort(),
 * 3 write a field through a null pointer, 4 spin forever, 5 take SLOW_STEP_S of wall time
 * (a paced run's overrun: tests/test_real_time.py). */
#include <stddef.h>
#include <stdlib.h>
#include <time.h>

enum { BEHAVE, EXIT, ABORT, NULL_WRITE, SPIN, SLOW };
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

static void misbehave(int mode) {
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
    default: break;
    }
}
