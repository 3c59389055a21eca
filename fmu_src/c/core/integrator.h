/* Fixed-step RK4 that lands exactly on the end of a communication step: the C twin of
 * fmu_src/auv_core/integrator.py.
 *
 * A communication step [t, t + h] is cut at the noise-slot boundaries inside it (the noise is
 * piecewise constant, so each piece is smooth) and at the kinks the caller names (where a
 * rate-limited torque reaches its command, actuators.c's torque_kinks), and each piece into
 * the fewest equal RK4 substeps no longer than ``max_step``. */
#ifndef AUV_INTEGRATOR_H
#define AUV_INTEGRATOR_H

#include <stdbool.h>
#include <stddef.h>

#define INTEGRATOR_MAX_STATE 16

/* f(t, state) of one piece: Python's closure returned by ``derivatives_in_piece`` becomes a
 * context that ``enter_piece`` prepares and ``derivatives`` reads. */
typedef struct {
    void (*enter_piece)(void *context, double piece_start, double piece_length);
    void (*derivatives)(void *context, double time, const double *state, double *rate);
    void *context;
} DerivativesInPiece;

/* The pieces of [start, start + step] cut at multiples of the slot length, one at a time
 * (Python's ``segments`` list, without its allocation). */
typedef struct {
    double start, step, end, slot_length, tolerance, boundary, previous;
    bool cut_at_slots, done;
} Segments;

void rk4_step(const DerivativesInPiece *f, double time, double *state, size_t size, double step);
void segments_begin(Segments *segments, double start, double step, const double *slot_length);
bool segments_next(Segments *segments, double *piece_start, double *piece_length);
void integrate_state(double *state, size_t size, const DerivativesInPiece *derivatives_in_piece,
                     double start, double step, double max_step, const double *slot_length,
                     const double *kinks, size_t kink_count);
/* The most RK4 steps one communication step may take (integrator.MAX_RK4_STEPS). */
#define MAX_RK4_STEPS 1000000
bool integration_work_problem(double step, double max_step, const double *slot_length, char *why,
                              size_t why_size);

#endif
