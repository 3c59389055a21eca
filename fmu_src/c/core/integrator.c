/* Fixed-step RK4 landing on communication points: see integrator.h. Each function is the
 * twin of the Python function of the same name in fmu_src/auv_core/integrator.py. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "integrator.h"

/* One classical Runge-Kutta step of size ``step`` (s) from ``state`` at ``time``, in place. */
void rk4_step(const DerivativesInPiece *f, double time, double *state, size_t size, double step)
{
    double k1[INTEGRATOR_MAX_STATE], k2[INTEGRATOR_MAX_STATE], k3[INTEGRATOR_MAX_STATE],
        k4[INTEGRATOR_MAX_STATE], probe[INTEGRATOR_MAX_STATE];
    const double half = 0.5 * step;
    double sixth;
    size_t i;
    f->derivatives(f->context, time, state, k1);
    for (i = 0; i < size; i++) probe[i] = state[i] + half * k1[i];
    f->derivatives(f->context, time + half, probe, k2);
    for (i = 0; i < size; i++) probe[i] = state[i] + half * k2[i];
    f->derivatives(f->context, time + half, probe, k3);
    for (i = 0; i < size; i++) probe[i] = state[i] + step * k3[i];
    f->derivatives(f->context, time + step, probe, k4);
    sixth = step / 6.0;
    for (i = 0; i < size; i++) state[i] = state[i] + sixth * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
}

/* Pieces (start, length) of [start, start + step] cut at multiples of ``slot_length``.
 * ``slot_length`` NULL means no cuts. A boundary closer than 1e-9 slot lengths to an end of
 * the step is taken to be that end, so communication points computed as k*h do not make
 * sliver pieces. */
void segments_begin(Segments *segments, double start, double step, const double *slot_length)
{
    memset(segments, 0, sizeof *segments);
    segments->start = segments->previous = start;
    segments->step = step;
    segments->end = start + step;
    segments->cut_at_slots = slot_length != NULL;
    if (slot_length != NULL) {
        segments->slot_length = *slot_length;
        segments->tolerance = 1e-9 * *slot_length;
        segments->boundary = (floor(start / *slot_length + 1e-9) + 1.0) * *slot_length;
    }
}

/* The next piece; false when there is none left. */
bool segments_next(Segments *segments, double *piece_start, double *piece_length)
{
    double cut;
    bool found;
    if (segments->done) {
        return false;
    }
    if (!segments->cut_at_slots) {
        /* One piece whose length is the step itself, as in Python: [(start, step)]. */
        *piece_start = segments->start;
        *piece_length = segments->step;
        segments->done = true;
        return true;
    }
    cut = segments->end;
    found = false;
    while (segments->boundary < segments->end - segments->tolerance) {
        const double boundary = segments->boundary;
        segments->boundary += segments->slot_length;
        if (boundary > segments->start + segments->tolerance) {
            cut = boundary;
            found = true;
            break;
        }
    }
    *piece_start = segments->previous;
    *piece_length = cut - segments->previous;
    segments->previous = cut;
    segments->done = !found;  /* the piece ending at the step's end is the last */
    return true;
}

/* True, and why, if integrating a step of ``step`` (s) with ``max_step`` and the slot length
 * would take more than MAX_RK4_STEPS RK4 steps (counting a piece per noise slot and one more;
 * the kinks' few pieces are left out of a bound meant for absurd counts). */
bool integration_work_problem(double step, double max_step, const double *slot_length, char *why,
                              size_t why_size)
{
    const double pieces = slot_length == NULL ? 1.0 : step / *slot_length + 1.0;
    const double steps = step / max_step + pieces;
    char slots[64] = "";
    if (steps <= MAX_RK4_STEPS) return false;
    if (slot_length != NULL) snprintf(slots, sizeof slots, " and noise slots of %g s", *slot_length);
    snprintf(why, why_size, "a step of %g s in RK4 steps of at most %g s%s takes up to %.3g RK4 steps, "
             "more than %d", step, max_step, slots, steps, MAX_RK4_STEPS);
    return true;
}

/* The state at ``start + step`` from ``state`` at ``start``, in place. ``kinks``: the
 * ``kink_count`` moments (s after ``start``, ascending, inside (0, step)) where the
 * derivatives have a kink besides the noise slots; the step is cut there first, then each
 * part at the slots. */
void integrate_state(double *state, size_t size, const DerivativesInPiece *derivatives_in_piece,
                     double start, double step, double max_step, const double *slot_length,
                     const double *kinks, size_t kink_count)
{
    size_t part;
    for (part = 0; part <= kink_count; part++) {
        const double part_start = part == 0 ? 0.0 : kinks[part - 1];
        const double part_end = part == kink_count ? step : kinks[part];
        Segments segments;
        double piece_start, piece_length;
        segments_begin(&segments, start + part_start, part_end - part_start, slot_length);
        while (segments_next(&segments, &piece_start, &piece_length)) {
            double count = ceil(piece_length / max_step - 1e-9), substep;
            long i;
            if (count < 1.0) count = 1.0;
            substep = piece_length / count;
            derivatives_in_piece->enter_piece(derivatives_in_piece->context, piece_start, piece_length);
            for (i = 0; i < (long)count; i++) {
                rk4_step(derivatives_in_piece, piece_start + (double)i * substep, state, size, substep);
            }
        }
    }
}
