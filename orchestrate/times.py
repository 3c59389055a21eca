"""Communication points: the rules a run's start, stop and step must satisfy, shared by the
planner (before a run) and the SSP writer (before an archive is written)."""

import math

from .errors import OrchestrateError


def check_times(start_time, stop_time, step_size, whole_steps=True):
    for label, value in (("start time", start_time), ("stop time", stop_time), ("step size", step_size)):
        if not math.isfinite(value):
            raise OrchestrateError(f"{label} {value!r} is not a finite number")
    if step_size <= 0.0:
        raise OrchestrateError(f"step size {step_size!r} must be > 0")
    if stop_time < start_time:
        raise OrchestrateError(f"stop time {stop_time!r} is before start time {start_time!r}")
    check_time_resolution(start_time, stop_time, step_size)
    if whole_steps:
        communication_step_count(start_time, stop_time, step_size)


#: How exactly a communication point t0 + k h must be representable, in steps: doubles near
#: the run's times must lie closer together than this fraction of the step.
TIME_RESOLUTION = 1e-6
#: The most communication points a run may have (k and t0 + k h stay exact in a double).
MAX_STEPS = 2 ** 53


def smallest_resolved_step(start_time, stop_time):
    """The smallest step [s] the doubles near the run's times resolve (see TIME_RESOLUTION)."""
    return math.ulp(max(abs(start_time), abs(stop_time))) / TIME_RESOLUTION


def check_time_resolution(start_time, stop_time, step, what="step size"):
    """Refuse a step the doubles near the run's times cannot resolve: at t = 1e15 s doubles
    are 0.125 s apart, so steps of 0.01 s would give repeated time stamps and FMUs stepping
    from points they never reach."""
    if step < smallest_resolved_step(start_time, stop_time):
        spacing = math.ulp(max(abs(start_time), abs(stop_time)))
        raise OrchestrateError(
            f"{what} {step!r} is too fine for times up to {max(abs(start_time), abs(stop_time))!r} s: "
            f"doubles there are {spacing:.3g} s apart, more than {TIME_RESOLUTION:g} of a step, so "
            "communication points would not be distinct and exact (use a larger step, or times nearer 0)")


def communication_step_count(start_time, stop_time, step_size):
    """How many steps of ``step_size`` reach ``stop_time``; a last partial step is refused
    rather than silently shortened, but rounding noise (1e-9 of a step) is tolerated."""
    steps = (stop_time - start_time) / step_size
    if not steps <= MAX_STEPS:  # also inf (stop - start overflows) and NaN
        raise OrchestrateError(f"{start_time!r} .. {stop_time!r} s in steps of {step_size!r} is "
                               f"{steps:.3g} steps, more than the {MAX_STEPS} a run may have")
    count = round(steps)
    if abs(steps - count) > 1e-9 * max(1.0, steps):
        raise OrchestrateError(f"stop time {stop_time!r} is not start time {start_time!r} plus a "
                               f"whole number of steps of {step_size!r}")
    return count
