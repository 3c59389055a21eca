"""Fixed-step RK4 that lands exactly on the end of a communication step.

A communication step [t, t + h] is cut at the noise-slot boundaries inside it (the noise is
piecewise constant, so each piece is smooth) and at the kinks the caller names (where a
rate-limited torque reaches its command, ``actuators.torque_kinks``), and each piece into the
fewest equal RK4 substeps no longer than ``max_step``. The result then depends on the
communication grid only to integration accuracy.
"""

import math

#: The most RK4 steps one communication step may take: a step needing more (a tiny
#: integration step or noise slot) is refused instead of running for hours.
MAX_RK4_STEPS = 1_000_000


def rk4_step(derivatives, time, state, step):
    """One classical Runge-Kutta step of size ``step`` (s) from ``state`` at ``time``:

        k1 = f(t, s),  k2 = f(t + h/2, s + h/2 k1),  k3 = f(t + h/2, s + h/2 k2),
        k4 = f(t + h, s + h k3),  s(t + h) = s + h/6 (k1 + 2 k2 + 2 k3 + k4)
    """
    return rk4_stepper(len(state))(derivatives, time, state, step)


_STEPPERS = {}


def rk4_stepper(size):
    """``rk4_step`` for states of ``size`` values, its element-wise sums written out once per
    size (a Python loop or comprehension over the elements costs several times more, 60000
    times a run): the same operations in the same order, so the same bits."""
    if size not in _STEPPERS:
        s, a, b, c, d = ([f"{letter}{i}" for i in range(size)] for letter in "sabcd")

        def stage(factor, k):
            return ", ".join(f"{si} + {factor} * {ki}" for si, ki in zip(s, k)) + ","
        final = ", ".join(f"{si} + sixth * ({ai} + 2.0 * {bi} + 2.0 * {ci} + {di})"
                          for si, ai, bi, ci, di in zip(s, a, b, c, d))
        source = "\n".join((
            "def rk4(derivatives, time, state, step):",
            "    half = 0.5 * step",
            f"    {', '.join(s)}, = state",
            f"    {', '.join(a)}, = derivatives(time, state)",
            f"    {', '.join(b)}, = derivatives(time + half, ({stage('half', a)}))",
            f"    {', '.join(c)}, = derivatives(time + half, ({stage('half', b)}))",
            f"    {', '.join(d)}, = derivatives(time + step, ({stage('step', c)}))",
            "    sixth = step / 6.0",
            f"    return ({final},)"))
        namespace = {}
        exec(compile(source, f"<rk4 for {size} states>", "exec"), namespace)
        _STEPPERS[size] = namespace["rk4"]
    return _STEPPERS[size]


def segments(start, step, slot_length):
    """Pieces (start, length) of [start, start + step] cut at multiples of ``slot_length``.

    ``slot_length`` None means no cuts. A boundary closer than 1e-9 slot lengths to an end of
    the step is taken to be that end, so communication points computed as k*h do not make
    sliver pieces.
    """
    end = start + step
    if slot_length is None:
        return ((start, step),)
    tolerance = 1e-9 * slot_length
    boundary = (math.floor(start / slot_length + 1e-9) + 1) * slot_length
    if not boundary < end - tolerance:
        return ((start, end - start),)  # the usual case: no boundary inside the step
    cuts = [start]
    while boundary < end - tolerance:
        if boundary > start + tolerance:
            cuts.append(boundary)
        boundary += slot_length
    cuts.append(end)
    return [(a, b - a) for a, b in zip(cuts, cuts[1:])]


def integration_work_problem(step, max_step, slot_length=None):
    """Why integrating a step of ``step`` (s) with ``max_step`` and ``slot_length`` would take
    more than MAX_RK4_STEPS RK4 steps, or None (counting a piece per noise slot and one more;
    the kinks' few pieces are left out of a bound meant for absurd counts)."""
    pieces = 1.0 if slot_length is None else step / slot_length + 1.0
    steps = step / max_step + pieces
    if steps <= MAX_RK4_STEPS:
        return None
    slots = "" if slot_length is None else f" and noise slots of {slot_length:g} s"
    return (f"a step of {step:g} s in RK4 steps of at most {max_step:g} s{slots} takes up to "
            f"{steps:.3g} RK4 steps, more than {MAX_RK4_STEPS}")


def integrate_state(state, derivatives_in_piece, start, step, max_step, slot_length=None, kinks=()):
    """The state at ``start + step`` from ``state`` at ``start``.

    ``derivatives_in_piece(piece_start, piece_length)`` returns f(t, state) for that piece.
    ``kinks``: moments (s after ``start``, ascending, inside (0, step)) where f has a kink
    besides the noise slots; the step is cut there first, then each part at the slots.
    """
    rk4 = rk4_stepper(len(state))
    if not kinks:  # the usual case, without the loop over the parts
        return _integrate_part(rk4, state, derivatives_in_piece, start + 0.0, step - 0.0, max_step, slot_length)
    offsets = (0.0, *kinks, step)
    for part_start, part_end in zip(offsets, offsets[1:]):
        state = _integrate_part(rk4, state, derivatives_in_piece, start + part_start, part_end - part_start,
                                max_step, slot_length)
    return state


def _integrate_part(rk4, state, derivatives_in_piece, start, length, max_step, slot_length):
    for piece_start, piece_length in segments(start, length, slot_length):
        f = derivatives_in_piece(piece_start, piece_length)
        count = max(1, math.ceil(piece_length / max_step - 1e-9))
        substep = piece_length / count
        for i in range(count):
            state = rk4(f, piece_start + i * substep, state, substep)
    return state
