"""The master algorithm: run a ``Plan`` (orchestrate.master.plan) with fmpy.

Read top to bottom, ``simulate`` is the whole algorithm: instantiate every FMU, apply the
parameter bindings, initialize, move the initial outputs along the connections in
dependency order, then at each communication point t0 + k h move values along the
connections as the coupling scheme says, record a row, and step every FMU. The per-step
primitives are in ``steps``, the set-up in ``instances``, the coupling schemes (what moves
when, in which order the FMUs step, or a loop of their own) in ``schemes``.

A status above fmi2Warning stops the run with the FMU, function, status and time, after the
FMU's log messages have been printed. An FMU that asks to terminate (orchestrate.fmi.termination
says what counts) ends the run at the communication point its step started from, with
TerminateRequested: the rows up to that point are written and every FMU is terminated, as
at the stop time. A SIGINT or SIGTERM that arrived (orchestrate.interrupts) stops it at the
next communication point with Interrupted, the rows up to there written. A paced run
(``pacing``) waits at each point for its wall-clock deadline first (master.pacing).

For the fixed-step schemes the loop (``run_points``) also exists in C,
orchestrate/master/kernel/step_loop.c, step for step the same on the same ctypes buffers,
which runs it when a C compiler is there (``use_compiled_loop``): its results are
bit-identical and its failures give the same messages, made by the same functions here. It
cuts the master's own cost per FMU and step from microseconds to tens of nanoseconds
(benchmarks/master_overhead.py measures both).
"""

import ctypes
import os
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager

import numpy as np

from ..errors import OrchestrateError
from ..fmi.termination import TerminateRequested
from ..interrupts import Interrupted, pending
from ..interrupts import check as check_interrupt
from ..interrupts import flag as interrupt_flag
from ..python_fmu.exit_guard import is_pythonfmu_binary
from ..scratch import scratch_folder
from . import kernel, last_words
from .inputs import InputSetter
from .instances import UnpackedFmus, apply_parameters, initialize, instantiate, release
from .last_words import NOW
from .model_exchange import ModelExchangeSystem
from .pacing import Overrun, Pacer, precise_sleeps
from .steps import (VALUE_KINDS, FmuFailed, call, compile_stage, move, non_finite_move, raise_if_failed, record,
                    refused_text, report_non_finite, step, step_failed)

#: About how many points the compiled loop runs per call (see run_points_compiled).
POINTS_PER_CALL = 10000


def simulate(plan, writer, progress=None, statistics=None, loop="auto", unpacked=None, threads=None,
             isolation=None, pacing=None):
    """Run ``plan``, writing a row per communication point to ``writer`` (results.py).

    Returns the time reached. Raises FmuFailed when an FMU fails, TerminateRequested when one
    asks to terminate (every FMU terminated then); the rows up to there are in ``writer``.
    ``statistics``, a dict, receives the step counts of the adaptive algorithm. ``loop``
    chooses who runs the fixed-step schemes' points: "python" (run_points), "compiled" (the
    C kernel, run_points_compiled) or "auto" (the kernel when it can: see
    use_compiled_loop); the environment's ORCHESTRATE_LOOP overrides "auto".
    ``unpacked`` (instances.UnpackedFmus): FMUs extracted there once, for many runs; by
    default each run extracts its FMUs (each distinct archive once) into a scratch folder of
    its own. ``threads``: how many threads of the compiled loop step the FMUs of a point
    (None: as thread_count chooses). ``isolation`` (master.isolation.Isolation): the
    components that run in worker processes of their own (None: none). ``pacing``
    (pacing.Pacing): each point waits for its wall-clock deadline; ``statistics["real_time"]``
    receives how well it kept time."""
    # an FMU that ends the process (exit(), a crash) still leaves a failed run behind
    with scratch_folder("fmus") as scratch, last_words.guarded(plan.start_time, writer), precise_sleeps(pacing):
        unpacked = unpacked or UnpackedFmus(scratch)
        instances = {}
        try:
            for name, component in plan.components.items():
                instances[name] = instantiate(component, unpacked, isolation)
            last_words.fmus_loaded()
            time = plan.start_time
            apply_parameters(plan, instances)
            inputs = None if plan.inputs is None else \
                InputSetter(plan.inputs, instances[plan.inputs.component],
                            plan.components[plan.inputs.component].model_description)
            initialize(plan, instances, inputs)

            for stage in plan.initial_stages:
                move(compile_stage(stage, instances), time, plan.iterate_loops)
            model_exchange = None
            if plan.model_exchange is not None:  # their initial event iteration, with the inputs just set
                model_exchange = ModelExchangeSystem(plan.model_exchange, instances, plan, time)
                for stage in plan.initial_stages:  # what their outputs are after it
                    move(compile_stage(stage, instances), time, plan.iterate_loops)
            recorded = [p for name in plan.components for p in instances[name].recorded]
            writer.start([f"{p.instance.name}.{name}" for p in recorded for name in p.names],
                         [p.values for p in recorded],
                         [column_type(p.kind) for p in recorded for _ in p.names])
            for instance in instances.values():  # what an FMU logs from here on goes with its steps
                instance.log_mark = len(instance.log)
            try:
                time = run_steps(plan, instances, recorded, writer, progress, statistics, loop, inputs, threads,
                                 model_exchange, pacing)
            except TerminateRequested as request:
                terminate(instances, request.ended)
                raise
            terminate(instances, time)
            return time
        finally:
            for instance in instances.values():
                release(instance)


def run_steps(plan, instances, recorded, writer, progress, statistics, loop, inputs=None, threads=None,
              model_exchange=None, pacing=None):
    """The communication steps of the plan's scheme, by the loop chosen; the time reached.
    ``inputs`` (inputs.InputSetter, or None): set before the FMUs step from each point;
    ``threads``: how many threads of the compiled loop step the FMUs (None: chosen by size);
    ``model_exchange`` (model_exchange.ModelExchangeSystem): the components integrated, not
    stepped, advanced as one after the others have stepped; ``pacing``: see simulate."""
    scheme = plan.scheme
    compiled = use_compiled_loop(plan, loop)  # refuses loop="compiled" where the scheme cannot have it
    statistics = {} if statistics is None else statistics
    if scheme.own_loop is not None:  # a scheme that chooses its steps itself (adaptive)
        return scheme.own_loop(plan, instances, recorded, writer, progress, statistics)
    point_stages = scheme.point_stages(plan, instances)
    stepping_order = [(instance, inflow) for instance, inflow in scheme.stepping_order(plan, instances)
                      if not plan.components[instance.name].model_exchange]
    if compiled:
        count, pinned = thread_count(plan, stepping_order, threads, kernel.fmu_groups(point_stages, stepping_order))
        return run_points_compiled(plan, point_stages, stepping_order, recorded, writer, progress, count, pinned,
                                   statistics, pacing)
    pacer = None if pacing is None else Pacer(pacing, plan.steps + 1, plan.step_size)
    try:
        return run_points(plan, point_stages, stepping_order, recorded, writer, progress, inputs, model_exchange,
                          pacer)
    finally:
        if model_exchange is not None:
            statistics["events"] = len(model_exchange.events)
            statistics["event_times"] = list(model_exchange.events)
        if pacer is not None:  # a failed or interrupted run's too
            statistics["real_time"] = pacer.record()


def terminate(instances, time):
    """fmi2Terminate / fmi3Terminate of every FMU, at the end of a run (a terminate request's too)."""
    for instance in instances.values():
        call(instance.fmu.terminate, instance, f"{instance.prefix}Terminate", time)


def column_type(kind):
    """The results column type of a value kind: "Real", "Integer", "Boolean" or "String"."""
    return {"real": "Real", "integer": "Integer", "boolean": "Boolean", "string": "String"}[VALUE_KINDS[kind].move]


def run_points(plan, point_stages, stepping_order, recorded, writer, progress, inputs=None, model_exchange=None,
               pacer=None):
    """The fixed-step schemes' loop over the communication points, in Python.

    point_stages are moved at every point k > 0; ``stepping_order`` lists (Instance, inflow
    stage or None) in the order the FMUs step, an inflow being moved right before its FMU
    steps (the scheme's Scheme.point_stages and stepping_order say which); ``inputs`` (an
    inputs.InputSetter) are set before the steps, after the row; ``model_exchange`` (a
    model_exchange.ModelExchangeSystem) is integrated to the next point after the steps,
    its inputs as the point set them; ``pacer`` (pacing.Pacer) holds each point to its
    deadline. kernel/step_loop.c is this function in C, without ``inputs`` and
    ``model_exchange``."""
    t0, h, steps = plan.start_time, plan.step_size, plan.steps
    step_size = ctypes.c_double(h)
    with parallel_steps(stepping_order) as step_all:
        return run_points_stepping(plan, t0, h, steps, step_size, point_stages, stepping_order, recorded, writer,
                                   progress, inputs, step_all, model_exchange, pacer)


@contextmanager
def parallel_steps(stepping_order):
    """Where two or more FMUs of a point are isolated and nothing moves between the steps (no
    inflows), a function stepping all of the point's FMUs at once: a thread per FMU beyond the
    first, each waiting for its worker in a ctypes call, which lets the others run; else
    None."""
    instances = [instance for instance, _ in stepping_order]
    if sum(instance.isolated for instance in instances) < 2 or any(inflow for _, inflow in stepping_order):
        yield None
        return
    with ThreadPoolExecutor(len(instances) - 1, thread_name_prefix="isolated-step") as pool:
        def step_all(time, step_size):
            others = [pool.submit(step, instance, time, step_size) for instance in instances[1:]]
            try:
                step(instances[0], time, step_size)
            finally:
                for other in others:
                    other.result()  # the first failure in stepping order is raised
        yield step_all


def run_points_stepping(plan, t0, h, steps, step_size, point_stages, stepping_order, recorded, writer, progress,
                        inputs, step_all, model_exchange=None, pacer=None):
    """run_points' loop; ``step_all`` (parallel_steps): how the point's FMUs step, if at once."""
    time = t0
    for k in range(steps + 1):
        if pacer is not None:
            pacer.wait(k, t0)
        # the communication point from the integer k: no drift accumulates over a run
        time = t0 + k * h
        NOW[0] = time
        if k > 0:
            for stage in point_stages:
                move(stage, time, plan.iterate_loops)
        if k % plan.record_every == 0 or k == steps:
            record(writer, recorded, time)
        if progress is not None:
            progress(k, steps)
        if k == steps:
            break
        if interrupt_flag.value:
            check_interrupt(time)
        if inputs is not None:
            inputs.apply(time)
        if step_all is not None:
            step_all(time, step_size)
        else:
            for instance, inflow in stepping_order:
                if inflow is not None:
                    # each FMU sees what the ones before it have just produced (gauss-seidel)
                    move(inflow, time, False)
                step(instance, time, step_size)
        if model_exchange is not None:  # one ODE over the step, its inputs held
            model_exchange.advance(time, t0 + (k + 1) * h)
    return time


def use_compiled_loop(plan, loop="auto"):
    """Whether the C kernel runs the points. It runs what the plan's scheme allows
    (Scheme.kernel_refusal: not the iteration of algebraic loops), and without a C compiler
    there is none; "auto" then falls back to Python."""
    loop = os.environ.get("ORCHESTRATE_LOOP", "auto") if loop == "auto" else loop
    if loop not in ("auto", "python", "compiled"):
        raise OrchestrateError(f"unknown loop '{loop}' (choose from auto, python, compiled)")
    refusal = plan.scheme.kernel_refusal(plan) or \
        (None if plan.inputs is None else "the compiled loop does not set inputs from a table") or \
        (None if plan.model_exchange is None else "the compiled loop does not integrate Model Exchange components")
    if loop == "python" or (loop == "auto" and refusal is not None):
        return False
    if loop == "compiled" and refusal is not None:
        raise OrchestrateError(refusal)
    if loop == "compiled" and not kernel.available():
        raise OrchestrateError(kernel.unavailable_reason())
    return kernel.available()


#: The FMUs that may step in threads from which the compiled loop uses threads unasked, where
#: they fall into groups no connection joins (each thread runs whole blocks of points for its
#: groups, and the threads meet once a block), and where they do not (the threads meet twice
#: a point, which costs some 10 us, the AUV FMUs 1 to 3 us a step each).
#: benchmarks/fleet_scale.py --threads measures both ways.
AUTO_GROUP_THREADS_FROM = 8
AUTO_THREADS_FROM = 32


def thread_count(plan, stepping_order, requested=None, groups=None):
    """(threads, pinned places) of the compiled loop: the threads that run a point's FMUs,
    and the places in the stepping order that must step in the caller's thread.

    ``groups``: the places in groups that no connection joins (kernel.fmu_groups; None: one
    group). With two groups or more, each thread runs whole blocks of points for some of them,
    in every scheme; with one, threads step a point only where nothing moves between its steps
    (no inflows: not gauss-seidel). An FMU steps in the caller's thread when its
    modelDescription declares canBeInstantiatedOnlyOncePerProcess (it assumes one instance
    in a process, so two of its instances, or it beside another FMU, may share state with no
    lock) or when it is a pythonfmu FMU, by its generationTool or its binary (its doStep runs
    Python, which holds one lock for the process: threads would only take turns); with
    groups, its whole group does. Isolated FMUs (in worker processes) are not run by groups:
    their doSteps are sent at once, or by the threads of a point. ``requested``: a number of
    threads (1: the caller alone), or None: from AUTO_GROUP_THREADS_FROM FMUs that may run in
    threads with groups, from AUTO_THREADS_FROM without, one per core the load average leaves
    idle (without groups a busy core keeps every point waiting for its thread; with groups it
    only delays the end of a block, but two threads on a machine whose cores are taken were
    measured no faster than one), else 1."""
    if requested is not None and (isinstance(requested, bool) or not isinstance(requested, int) or requested < 1):
        raise OrchestrateError(f"threads: {requested!r} is not a number of threads (1 or more)")
    groups = groups if groups is not None else [list(range(len(stepping_order)))]
    pinned = tuple(place for place, (instance, _) in enumerate(stepping_order)
                   if must_step_alone(plan.components[instance.name], instance))
    if len(groups) > 1 and not any(instance.isolated for instance, _ in stepping_order):
        alone = set(pinned)
        free_groups = [group for group in groups if not alone.intersection(group)]
        free = sum(map(len, free_groups))
        if requested is None:
            requested = idle_cores() if free >= AUTO_GROUP_THREADS_FROM else 1
        return max(1, min(requested, len(free_groups) + bool(pinned))), pinned
    if any(inflow is not None for _, inflow in stepping_order):
        return 1, ()
    free = len(stepping_order) - len(pinned)
    isolated = sum(instance.isolated for instance, _ in stepping_order)
    if requested is None and isolated == len(stepping_order):
        requested = 1  # the compiled loop sends every doStep before it awaits a reply: the workers step at once
    elif requested is None and isolated > 1:  # their threads wait for the workers, which step at once
        requested = isolated + bool(free - isolated)
    elif requested is None:
        requested = idle_cores() if free >= AUTO_THREADS_FROM else 1
    return (min(requested, free + bool(pinned)) if free else 1), pinned


def idle_cores():
    """The cores the machine's other work leaves idle (by the 1-minute load average), at least 1."""
    return max(1, (os.cpu_count() or 1) - int(os.getloadavg()[0]))


def must_step_alone(component, instance):
    """Whether an FMU steps in the caller's thread only (thread_count says why): never an
    isolated one, whose thread only waits for its worker."""
    description = component.model_description
    return not instance.isolated and (
        bool(description.coSimulation.canBeInstantiatedOnlyOncePerProcess)
        or (description.generationTool or "").lower().startswith("pythonfmu") or is_pythonfmu_binary(instance.fmu.dll))


def run_points_compiled(plan, point_stages, stepping_order, recorded, writer, progress, threads=1, pinned=(),
                        statistics=None, pacing=None):
    """run_points by kernel/step_loop.c, a block of rows at a time: each block goes to the
    writer before the next is run, and a failure's message is made by the functions the
    Python loop uses (raise_if_failed, report_non_finite, non_finite_move), from what the kernel says
    failed where. ``threads``, ``pinned``: see thread_count; ``statistics["threads"]``
    receives the threads that stepped, ``statistics["relayed"]`` whether isolated workers relayed the
    values themselves, ``statistics["real_time"]`` how a paced run (``pacing``) kept time."""
    compiled = kernel.CompiledLoop(plan, point_stages, stepping_order, recorded, threads, pinned, pacing)
    if statistics is not None:
        statistics["threads"] = compiled.threads
        if compiled.parallel:
            statistics["parallel"] = compiled.parallel
    # back in Python every POINTS_PER_CALL points or so: a signal's Python handler (native
    # FMUs run no Python) and the writer get their turn, whatever the output interval
    rows_per_call = max(1, POINTS_PER_CALL // plan.record_every)
    k = 0
    # an FMU that calls exit() inside a block: the block's rows so far go to the results too
    last_words.hand_over_at_exit(
        lambda: hand_rows_to(writer, compiled, compiled.rows_so_far()))
    try:
        while k <= plan.steps:
            first = k
            k, rows, failure = compiled.run(first, rows_per_call)
            error = None
            if failure is not None and failure.kind == kernel.INTERRUPTED:
                error = Interrupted(pending(), plan.start_time + failure.k * plan.step_size)
            elif failure is not None and failure.kind == kernel.OVERRUN:
                error = Overrun(failure.k, plan.start_time + failure.k * plan.step_size, plan.step_size,
                                compiled.pace.late)
            elif failure is not None:
                try:
                    raise_kernel_failure(compiled, failure, plan.start_time + failure.k * plan.step_size)
                except (FmuFailed, TerminateRequested) as failed:
                    error = failed
            hand_rows_to(writer, compiled, rows)
            if progress is not None:
                for point in range(first, min(k, plan.steps + 1)):
                    progress(point, plan.steps)
            if error is not None:
                raise error
    finally:
        last_words.hand_over_at_exit(None)
        if compiled.relayed and statistics is not None:
            statistics["relayed"] = True  # the workers passed each other the values (isolation/relay.h)
        if pacing is not None and statistics is not None:
            statistics["real_time"] = compiled.paced_record()
        compiled.close()
    return plan.start_time + plan.steps * plan.step_size


def hand_rows_to(writer, compiled, rows):
    """A block's rows to the writer, a text's cell (its offset in the block's arena) made its index."""
    for column in compiled.text_columns:
        offsets, where = np.unique(rows[:, column], return_inverse=True)  # each text once
        rows[:, column] = np.array([writer.text_id(compiled.text(cell)) for cell in offsets])[where]
    writer.append_rows(rows)


def raise_kernel_failure(compiled, failure, time):
    if failure.kind == kernel.FMI_STATUS:
        instance = compiled.instances[failure.fmu]
        if failure.function == kernel.DO_STEP:  # FMI 3: the kernel read terminateSimulation
            fmi3 = instance.prefix == "fmi3"
            step_failed(instance, failure.status, time, compiled.step_size, bool(failure.terminate) if fmi3 else None,
                        failure.reached if fmi3 else None)
            raise AssertionError("a doStep the kernel reported did not fail")
        port = compiled.ports[failure.port]
        if failure.function == kernel.GET:
            raise_if_failed(failure.status, instance, port.accessor.get_name, time)
        raise_if_failed(failure.status, instance, port.accessor.set_name, time, port.names)
    elif failure.kind == kernel.TEXT_REFUSED:
        refused_text(compiled.ports[failure.port], time)
    elif failure.kind == kernel.OUT_OF_MEMORY:
        raise MemoryError(f"the compiled loop ran out of memory copying the texts of String values at t = {time:g} s")
    elif failure.kind == kernel.MOVED_VALUE_NOT_FINITE:
        source, i, _, _, a, b, source_port, _, _ = compiled.moves[failure.move]
        non_finite_move(source_port, i, a * source[i] + b, time)
    report_non_finite(compiled.ports[failure.port], time)
    raise AssertionError(f"the kernel reported failure {failure.kind} that does not fail")
