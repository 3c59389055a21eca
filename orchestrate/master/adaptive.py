"""The adaptive communication step: step doubling with rollback through FMU state."""

import ctypes
import math

import fmpy

from ..fmi.termination import TerminateRequested
from ..interrupts import check as check_interrupt
from .steps import MAY_SET_FMU_STATE_PRIOR, call, check, compile_stage, get_ports, move, record, step, write_row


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
    for stage in stages:
        move(stage, time, iterate_loops)
    size = ctypes.c_double(step_size)
    for instance in everyone:
        step(instance, time, size, MAY_SET_FMU_STATE_PRIOR)


def read_values(recorded, stages, time, iterate_loops):
    """The recorded numbers at ``time``, after moving values along the connections (so
    feedthrough outputs see their inputs of that time); a text has no error to estimate."""
    for stage in stages:
        move(stage, time, iterate_loops)
    get_ports(recorded, time)
    return [value for recorded_port in recorded if recorded_port.value_kind.move != "string"
            for value in recorded_port.view]


def save_state(instance, time):
    name = "getFMUState" if instance.prefix == "fmi3" else "getFMUstate"
    try:
        return getattr(instance.fmu, name)()
    except fmpy.fmi1.FMICallException as error:
        check(error.status, instance, f"{instance.prefix}GetFMU{name[6:]}", time)


def restore_state(instance, state, time):
    name = "setFMUState" if instance.prefix == "fmi3" else "setFMUstate"
    call(lambda: getattr(instance.fmu, name)(state), instance, f"{instance.prefix}SetFMU{name[6:]}", time)


def free_state(instance, state):
    try:
        getattr(instance.fmu, "freeFMUState" if instance.prefix == "fmi3" else "freeFMUstate")(state)
    except Exception:  # a failure to free is no reason to hide the run's own error
        pass
