/* One exchange between two processes, both ways, by the means isolation could use: a Unix
* socket pair (the message stream), shared memory with a futex wake-up at every message, and
* shared memory with both sides spinning (what a local worker's shared region does while the
* other side answers within its spin), and the same with both processes on one core, yielding
* it between looks (what a hand-over costs where more processes spin than there are cores:
* every message waits for a switch between the two). Prints the round trip of each in
* microseconds (benchmarks/isolation_cost.py compiles and runs it). */
#define _GNU_SOURCE
#include <linux/futex.h>
#include <sched.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <sys/mman.h>
#include <sys/socket.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

static double now(void) {
   struct timespec t;
   clock_gettime(CLOCK_MONOTONIC, &t);
   return t.tv_sec + t.tv_nsec * 1e-9;
}

static void await_value(atomic_int *word, int wanted) {
   int seen;
   while ((seen = atomic_load(word)) != wanted) syscall(SYS_futex, word, FUTEX_WAIT, seen, NULL, NULL, 0);
}

static void post(atomic_int *word, int value) {
   atomic_store(word, value);
   syscall(SYS_futex, word, FUTEX_WAKE, 1, NULL, NULL, 0);
}

/* Microseconds per exchange both ways between this process and a child, both spinning on
 * ``word``: pausing between looks, or with ``yield`` giving up the core between looks. */
static double spinning_round_trip(atomic_int *word, int n, int yield) {
   atomic_store(word, 0);
   if (!fork()) {
       for (int i = 0; i < n; i++) {
           while (atomic_load(word) != 2 * i + 1) yield ? (void)sched_yield() : __builtin_ia32_pause();
           atomic_store(word, 2 * i + 2);
       }
       _exit(0);
   }
   double start = now();
   for (int i = 0; i < n; i++) {
       atomic_store(word, 2 * i + 1);
       while (atomic_load(word) != 2 * i + 2) yield ? (void)sched_yield() : __builtin_ia32_pause();
   }
   double round_trip = (now() - start) / n * 1e6;
   wait(NULL);
   return round_trip;
}

int main(int argc, char **argv) {
   int n = argc > 1 ? atoi(argv[1]) : 20000, size = argc > 2 ? atoi(argv[2]) : 200;
   char *message = calloc(1, (size_t)size);
   int ends[2];
   if (socketpair(AF_UNIX, SOCK_STREAM, 0, ends)) return 1;
   if (!fork()) {
       for (int i = 0; i < n; i++)
           if (read(ends[1], message, size) <= 0 || write(ends[1], message, size) <= 0) break;
       _exit(0);
   }
   double start = now();
   for (int i = 0; i < n; i++)
       if (write(ends[0], message, size) <= 0 || read(ends[0], message, size) <= 0) return 1;
   printf("socketpair %.2f\n", (now() - start) / n * 1e6);
   wait(NULL);
   atomic_int *word = mmap(NULL, 4096, PROT_READ | PROT_WRITE, MAP_SHARED | MAP_ANONYMOUS, -1, 0);
   if (!fork()) {
       for (int i = 0; i < n; i++) {
           await_value(word, 2 * i + 1);
           post(word, 2 * i + 2);
       }
       _exit(0);
   }
   start = now();
   for (int i = 0; i < n; i++) {
       post(word, 2 * i + 1);
       await_value(word, 2 * i + 2);
   }
   printf("futex %.2f\n", (now() - start) / n * 1e6);
   wait(NULL);
   printf("spin %.2f\n", spinning_round_trip(word, n, 0));
   cpu_set_t one;
   CPU_ZERO(&one);
   CPU_SET(sched_getcpu(), &one);
   if (sched_setaffinity(0, sizeof one, &one)) return 1; /* the child inherits the core */
   printf("one_core %.2f\n", spinning_round_trip(word, n, 1));
   return 0;
}
