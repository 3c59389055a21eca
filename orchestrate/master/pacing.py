"""Paced runs: every communication point t_k = t0 + k h waits for its wall-clock deadline.

The deadline of point k is ``start + (k h) / factor`` on the monotonic clock, ``start`` being
the moment point 0 is reached: each deadline is computed from the start, never by adding
sleeps, so no error accumulates. At point k the loop first looks at the clock: if it is
already past the deadline, the step before (from t_{k-1}, its moves and its row included)
*overran* it. Then it sleeps until the deadline and notes the point's *lateness*, how long
after its deadline it woke (or arrived, when it overran), before the point's moves, row and
steps. So the values of t_k are read at about the wall time of t_k, and the step to t_{k+1}
is computed during the period that ends at the next deadline.

What an overrun does (``on_overrun``):

- ``keep``: the schedule stays; late points run at once until the loop has caught up (each
  point that arrives late counts as one overrun).
- ``skip``: the deadlines already passed are given up: the late point waits for the next
  deadline of the grid ``start + j h / factor`` still ahead, and every later point keeps
  that shift (the schedule moves by whole periods, its phase kept; the periods given up
  are counted, ``skipped_periods``). Simulated time then falls behind the wall clock.
- ``fail``: the run ends at the point the overrunning step started from, status
  "failed", the message naming the step and how late it ended.

A signal (SIGINT, SIGTERM) cuts a sleep short: the point then runs at once, unpaced and
unmeasured, and the loop stops after its row, as in an unpaced run.

The compiled loop (kernel/step_loop.c, ``pace_point``) does the same in C with
clock_nanosleep on CLOCK_MONOTONIC and an absolute deadline, noting each lateness into a
preallocated array; ``Pacer`` is the Python loop's. Only the fixed-step schemes are paced: an
adaptive run rolls its FMUs back and repeats steps, which a wall clock (or the hardware
beyond it) cannot do.
"""

import ctypes
import math
import platform
import sys
import time as clock
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from ..errors import OrchestrateError
from ..interrupts import flag as interrupt_flag

#: --on-overrun's choices; their index is step_loop.c's ON_OVERRUN_* code
OVERRUN_POLICIES = ("keep", "skip", "fail")
#: The longest paced run (s of wall time), well inside the kernel's nanoseconds in 64 bits
LONGEST_PACED_RUN_S = 1e9
#: The longest sleep in one piece: a signal that lands in another thread still gets its answer
SLEEP_SLICE = 0.1


#: Linux's prctl options for the timer slack of the calling thread (linux/prctl.h)
PR_SET_TIMERSLACK, PR_GET_TIMERSLACK = 29, 30
#: sched_setattr / sched_getattr, by machine (the C library has no wrapper for them)
SCHED_ATTR_CALLS = {"x86_64": (314, 315), "aarch64": (274, 275)}
#: The time slice a paced thread asks for (ns): Linux 6.12 and later let a task with a shorter
#: slice preempt the running one sooner when it wakes; earlier kernels ignore it
PACED_SLICE_NS = 100_000


class SchedAttr(ctypes.Structure):  # struct sched_attr (linux/sched/types.h)
    _fields_ = [("size", ctypes.c_uint32), ("policy", ctypes.c_uint32), ("flags", ctypes.c_uint64),
                ("nice", ctypes.c_int32), ("priority", ctypes.c_uint32), ("runtime", ctypes.c_uint64),
                ("deadline", ctypes.c_uint64), ("period", ctypes.c_uint64),
                ("util_min", ctypes.c_uint32), ("util_max", ctypes.c_uint32)]


@contextmanager
def precise_sleeps(pacing):
    """Within, on Linux, for a paced run (``pacing`` not None), the calling thread's sleeps end
    within 1 ns of their time rather than Linux's default 50 us (its timer slack, which lets
    the kernel batch wake-ups), and it asks for a short time slice (PACED_SLICE_NS) so that
    on a busy machine its wake-ups wait less for the running task; both are restored after.
    Neither needs a privilege; a real-time (SCHED_FIFO) thread has neither anyway."""
    if pacing is None or not sys.platform.startswith("linux"):
        yield
        return
    libc = ctypes.CDLL(None, use_errno=True)
    earlier_slack = libc.prctl(PR_GET_TIMERSLACK, 0, 0, 0, 0)
    slack_set = earlier_slack > 0 and libc.prctl(PR_SET_TIMERSLACK, 1, 0, 0, 0) == 0
    earlier_slice = short_slice(libc)
    try:
        yield
    finally:
        if slack_set:
            libc.prctl(PR_SET_TIMERSLACK, earlier_slack, 0, 0, 0)
        if earlier_slice is not None:
            set_attributes(libc, earlier_slice)


def short_slice(libc):
    """Ask for a PACED_SLICE_NS slice, the scheduling policy kept; the attributes before, or
    None where nothing was changed (another machine, a real-time policy, a refusal)."""
    calls = SCHED_ATTR_CALLS.get(platform.machine())
    earlier = SchedAttr()
    if calls is None or libc.syscall(calls[1], 0, ctypes.byref(earlier), ctypes.sizeof(earlier), 0) != 0 \
            or earlier.policy != 0:  # SCHED_OTHER only
        return None
    shorter = SchedAttr.from_buffer_copy(earlier)
    shorter.runtime = PACED_SLICE_NS
    return earlier if set_attributes(libc, shorter) else None


def set_attributes(libc, attributes):
    attributes.size = ctypes.sizeof(attributes)
    return libc.syscall(SCHED_ATTR_CALLS[platform.machine()][0], 0, ctypes.byref(attributes), 0) == 0


class Overrun(OrchestrateError):
    """A paced run with on_overrun "fail" whose step ended after the next deadline."""

    def __init__(self, k, time, step_size, late):
        super().__init__(f"real time: the step from t = {time:g} s to {time + step_size:g} s (step {k + 1}) "
                         f"ended {late * 1e3:.3g} ms after its deadline (--on-overrun fail)")
        self.time = time


@dataclass(frozen=True)
class Pacing:
    """What a paced run asks: ``factor`` simulated seconds per wall second, ``on_overrun``."""
    factor: float = 1.0
    on_overrun: str = "keep"

    def __post_init__(self):
        if isinstance(self.factor, bool) or not isinstance(self.factor, (int, float)) \
                or not math.isfinite(self.factor) or self.factor <= 0:
            raise OrchestrateError(f"real-time factor {self.factor!r}: give a finite number > 0 "
                                   f"(1: as fast as the wall clock, 2: twice as fast)")
        if self.on_overrun not in OVERRUN_POLICIES:
            raise OrchestrateError(f"on overrun '{self.on_overrun}': choose from {', '.join(OVERRUN_POLICIES)}")

    def check(self, plan):
        """Refuse a scheme that chooses its own steps (see the module docstring), and a run
        longer than the deadlines' clock counts (nanoseconds in 64 bits: some 290 years)."""
        if plan.scheme.own_loop is not None:
            raise OrchestrateError(f"a paced run (--real-time) takes a fixed-step scheme: the {plan.algorithm} "
                                   f"scheme chooses its steps and rolls the FMUs back to repeat them, which "
                                   f"the wall clock cannot follow")
        wall = (plan.stop_time - plan.start_time) / self.factor
        if wall > LONGEST_PACED_RUN_S:
            raise OrchestrateError(f"real-time factor {self.factor:g}: the run would take {wall:.3g} s of wall "
                                   f"time; a paced run takes at most {LONGEST_PACED_RUN_S:g} s (about 30 years)")

    def period(self, step_size):
        """Wall seconds between two deadlines."""
        return step_size / self.factor


class Pacer:
    """The Python loop's pacing of ``points`` points (see the module docstring)."""

    def __init__(self, pacing, points, step_size):
        self.pacing = pacing
        self.period = pacing.period(step_size)
        self.step_size = step_size
        self.lateness = np.full(points, np.nan)
        self.overruns = self.skipped = 0
        self.start = None
        self.reached = 0  # the points reached
        self.last = None  # the clock when the last one was

    def wait(self, k, t0):
        """Wait for point k's deadline; raise Overrun if the step before it overran under "fail"."""
        now = clock.monotonic()
        if self.start is None:
            self.start = now
        deadline = self.start + (k + self.skipped) * self.period
        self.reached, self.last = k + 1, now
        if now > deadline:
            self.overruns += 1
            if self.pacing.on_overrun == "fail":
                raise Overrun(k - 1, t0 + (k - 1) * self.step_size, self.step_size, now - deadline)
            if self.pacing.on_overrun == "skip":
                missed = math.floor((now - deadline) / self.period) + 1
                self.skipped += missed
                deadline += missed * self.period
        while now < deadline:
            if interrupt_flag.value:  # the point runs at once; the loop stops after its row
                return
            clock.sleep(min(deadline - now, SLEEP_SLICE))
            now = clock.monotonic()
        self.lateness[k] = now - deadline
        self.last = now

    def record(self):
        """What results.json says of the pacing (paced_record)."""
        return paced_record(self.pacing, self.lateness[:self.reached], self.overruns, self.skipped,
                            self.reached, self.step_size, None if self.start is None else self.last - self.start)


def paced_record(pacing, lateness, overruns, skipped, points_reached, step_size, wall):
    """What results.json and the summary say of a paced run: the factor asked and achieved
    (simulated over wall time from point 0 to the last point reached), the lateness
    percentiles of the points paced (s), the overruns and the skipped periods."""
    lateness = lateness[np.isfinite(lateness)]
    simulated = max(0, points_reached - 1) * step_size
    percentiles = np.percentile(lateness, [50, 99, 99.9]) if len(lateness) else [None] * 3
    return {"factor": pacing.factor, "on_overrun": pacing.on_overrun,
            "achieved_factor": simulated / wall if wall else None,
            "points_paced": int(len(lateness)),
            "lateness_s": {"p50": maybe_float(percentiles[0]), "p99": maybe_float(percentiles[1]),
                           "p99_9": maybe_float(percentiles[2]),
                           "max": float(lateness.max()) if len(lateness) else None},
            "overruns": int(overruns), "skipped_periods": int(skipped)}


def maybe_float(value):
    return None if value is None else float(value)


def describe(record):
    """The summary line of a paced run."""
    late = record["lateness_s"]
    achieved = record["achieved_factor"]
    figures = ", ".join(f"{name.replace('_', '.')} {late[name] * 1e3:.3g}"
                        for name in ("p50", "p99", "p99_9", "max") if late[name] is not None)
    return (f"factor {record['factor']:g} asked, " + ("-" if achieved is None else f"{achieved:.4g}") + " achieved; "
            + (f"lateness ms {figures}; " if figures else "")
            + f"{record['overruns']} overrun{'s' * (record['overruns'] != 1)} (on overrun {record['on_overrun']}"
            + (f", {record['skipped_periods']} periods skipped)" if record["on_overrun"] == "skip" else ")"))
