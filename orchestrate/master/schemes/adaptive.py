"""The adaptive communication step: step doubling with rollback through FMU state, the
default scheme's moves within each step. It steps by itself (``own_loop``, in Python only)
and takes ``--tolerance``, ``--min-step`` and ``--max-step``; a row is written at every
accepted step, so it takes no ``--output-interval``."""

import ctypes
import math
from dataclasses import dataclass

import fmpy

from ...errors import OrchestrateError
from ...fmi.termination import TerminateRequested
from ...interrupts import check as check_interrupt
from ...times import check_time_resolution, smallest_resolved_step
from .. import last_words
from ..last_words import NOW
from ..steps import (MAY_SET_FMU_STATE_PRIOR, call, compile_stage, get_ports, move, raise_if_failed, record,
                     step, write_row)
from .base import Scheme


class Adaptive(Scheme):
    name = "adaptive"
    description = "the default scheme with an error-controlled communication step"
    options = frozenset({"iterate_loops", "tolerance", "min_step", "max_step"})
    refusals = {"output_interval": "a row is written at every accepted step"}

    def plan(self, plan, options):
        refusing = [name for name, c in plan.components.items()
                    if not c.model_description.coSimulation.canGetAndSetFMUstate]
        if refusing:
            raise OrchestrateError(f"--algorithm adaptive rolls FMUs back through their state, but "
                                   f"{', '.join(refusing)} cannot get and set its FMU state "
                                   f"(canGetAndSetFMUstate is false)")
        plan.adaptive = adaptive_stepping(options["tolerance"], options["min_step"], options["max_step"],
                                          plan.step_size, plan.start_time, plan.stop_time)
        super().plan(plan, options)

    def model_exchange_refusal(self, with_co_simulation):
        return ("it rolls every FMU back through its FMU state to retry a step; CVODE integrates the Model "
                "Exchange components with its own error control (--relative-tolerance)")

    def step_count(self, plan):
        """For the progress bar: the steps of the first step's size (the step varies)."""
        return max(1, math.ceil((plan.stop_time - plan.start_time) / plan.step_size - 1e-9))

    def kernel_refusal(self, plan):
        return "the adaptive scheme chooses its steps in Python (the compiled loop runs fixed steps)"

    def own_loop(self, plan, instances, recorded, writer, progress, statistics):
        return simulate_adaptive(plan, instances, recorded, writer, progress, statistics)


@dataclass
class AdaptiveStepping:
    """Error control of the adaptive communication step (see simulate_adaptive)."""
    tolerance: float
    min_step: float
    max_step: float


def adaptive_stepping(tolerance, min_step, max_step, step_size, start_time=0.0, stop_time=0.0):
    """Check the adaptive options; defaults: min 1e-6 s (or the smallest step the doubles of
    the run's times resolve, if larger), max 100 x the first step."""
    tolerance = 1e-4 if tolerance is None else tolerance
    if min_step is None:
        min_step = max(1e-6, smallest_resolved_step(start_time, stop_time))
    elif math.isfinite(min_step) and min_step > 0.0:  # the smallest step must still move the time on
        check_time_resolution(start_time, stop_time, min_step, "minimum step")
    max_step = 100.0 * step_size if max_step is None else max_step
    for label, value in (("tolerance", tolerance), ("minimum step", min_step),
                         ("maximum step", max_step)):
        if not (math.isfinite(value) and value > 0.0):
            raise OrchestrateError(f"{label} {value!r} must be a finite number > 0")
    if not min_step <= step_size <= max_step:
        raise OrchestrateError(f"the first step {step_size!r} must lie between the minimum step "
                               f"{min_step!r} and the maximum step {max_step!r}")
    return AdaptiveStepping(tolerance, min_step, max_step)


def simulate_adaptive(plan, instances, recorded, writer, progress, statistics):
    """The adaptive communication step: step doubling with rollback through FMU state.

    From t with step H, every FMU is saved, the system takes one step of H (values moved as
    in the default scheme), then is restored and takes two steps of H/2. The recorded
    numbers at t + H of the two (texts have no error) give the local error estimate
    max |one - two| / (tolerance (1 + |two|)). At most 1 the step is accepted, the FMUs stay
    in the two-half-step state (the more accurate one) and a row is written; above 1 the FMUs
    are restored to t and H shrinks. The coupling is a sampled hold, first order, so the
    local error goes as H^2: the next step is H (0.9 / error)^(1/2), at most twice and at
    least a fifth of H, within the minimum and maximum step. At the minimum step a step over
    tolerance is accepted and counted, so the run always ends. An FMU that asks to terminate
    in a trial step ends the run at the last accepted point (TerminateRequested from there:
    the rows up to it are written; master.simulate terminates the FMUs)."""
    control = plan.adaptive
    stages = [compile_stage(stage, instances) for stage in plan.stages]
    everyone = list(instances.values())
    t0, stop = plan.start_time, plan.stop_time
    time, step_size = t0, plan.step_size
    accepted = rejected = forced = 0
    smallest, largest = math.inf, 0.0
    record(writer, recorded, time)
    while stop - time > 1e-12 * max(1.0, abs(stop)):
        trial = min(step_size, stop - time)
        saved = [save_state(instance, time) for instance in everyone]
        try:
            advance(stages, everyone, time, trial, plan.iterate_loops)
            one_step = read_values(recorded, stages, time + trial, plan.iterate_loops)
            for instance, state in zip(everyone, saved):
                restore_state(instance, state, time)
            advance(stages, everyone, time, 0.5 * trial, plan.iterate_loops)
            advance(stages, everyone, time + 0.5 * trial, 0.5 * trial, plan.iterate_loops)
            two_steps = read_values(recorded, stages, time + trial, plan.iterate_loops)
            error = max((abs(a - b) / (control.tolerance * (1.0 + abs(b)))
                         for a, b in zip(one_step, two_steps)), default=0.0)
            at_minimum = trial <= control.min_step * (1.0 + 1e-12)
            if error <= 1.0 or at_minimum:
                forced += error > 1.0
                accepted += 1
                smallest, largest = min(smallest, trial), max(largest, trial)
                time += trial
                # the ports hold the two half steps' values at the new time (read_values)
                write_row(writer, recorded, time)
                growth = 2.0 if error == 0.0 else min(2.0, 0.9 / math.sqrt(error))
            else:
                rejected += 1
                for instance, state in zip(everyone, saved):
                    restore_state(instance, state, time)
                growth = max(0.2, 0.9 / math.sqrt(error))
        except TerminateRequested as request:  # the run ends at the last accepted point
            request.ended = time
            statistics.update(counts(accepted, rejected, forced, smallest, largest))
            raise
        finally:
            for instance, state in zip(everyone, saved):
                free_state(instance, state)
        step_size = min(control.max_step, max(control.min_step, trial * growth))
        if progress is not None:
            progress(min(plan.steps, round((time - t0) / plan.step_size)), plan.steps)
        check_interrupt(time)
    statistics.update(counts(accepted, rejected, forced, smallest, largest))
    return time


def counts(accepted, rejected, forced, smallest, largest):
    """The statistics of an adaptive run."""
    return dict(steps_accepted=accepted, steps_rejected=rejected, steps_over_tolerance_at_minimum=forced,
                smallest_step=smallest if accepted else None, largest_step=largest if accepted else None)


def advance(stages, everyone, time, step_size, iterate_loops):
    """One communication step of the default scheme from ``time``; the FMUs are told that
    they may be set back to a state before ``time`` (a rejected step is)."""
    NOW[0] = time
    for stage in stages:
        move(stage, time, iterate_loops)
    size = ctypes.c_double(step_size)
    for instance in everyone:
        step(instance, time, size, MAY_SET_FMU_STATE_PRIOR)


def read_values(recorded, stages, time, iterate_loops):
    """The recorded numbers at ``time``, after moving values along the connections (so
    feedthrough outputs see their inputs of that time); a text has no error to estimate."""
    NOW[0] = time
    for stage in stages:
        move(stage, time, iterate_loops)
    get_ports(recorded, time)
    return [value for recorded_port in recorded if recorded_port.value_kind.move != "string"
            for value in recorded_port.view]


def save_state(instance, time):
    name = "getFMUState" if instance.prefix == "fmi3" else "getFMUstate"
    last_words.note(instance.name, f"{instance.prefix}GetFMU{name[6:]}", time)
    try:
        return getattr(instance.fmu, name)()
    except fmpy.fmi1.FMICallException as error:
        raise_if_failed(error.status, instance, f"{instance.prefix}GetFMU{name[6:]}", time)


def restore_state(instance, state, time):
    name = "setFMUState" if instance.prefix == "fmi3" else "setFMUstate"
    call(lambda: getattr(instance.fmu, name)(state), instance, f"{instance.prefix}SetFMU{name[6:]}", time)


def free_state(instance, state):
    try:
        getattr(instance.fmu, "freeFMUState" if instance.prefix == "fmi3" else "freeFMUstate")(state)
    except Exception:  # a failure to free is no reason to hide the run's own error
        pass


ADAPTIVE = Adaptive()
