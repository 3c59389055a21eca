"""The master algorithm: run a ``Plan`` (orchestrate.plan) with fmpy.

Read top to bottom, ``simulate`` is the whole algorithm: instantiate every FMU, apply the
parameter bindings, initialize, move the initial outputs along the connections in
dependency order, then at each communication point t0 + k h move values along the
connections as the coupling scheme says, record a row, and step every FMU.

The per-step loop calls the FMUs' C functions directly, without fmpy's wrappers and without
ctypes argument conversion: every argument is a ctypes object prepared once (``Port``),
values are moved through memoryviews, so the master's own work per FMU and step is a few
Python statements and C calls. A status above fmi2Warning stops the run with the FMU,
function, status and time, after the FMU's log messages have been printed.

For the fixed-step schemes that loop (``run_points``) also exists in C,
orchestrate/kernel/step_loop.c, step for step the same on the same ctypes buffers, which runs
it when a C compiler is there (``use_compiled_loop``): its results are bit-identical and its
failures give the same messages, made by the same functions here. It cuts the master's own
cost per FMU and step from microseconds to tens of nanoseconds
(benchmarks/master_overhead.py measures both).
"""

import ctypes
import math
import os
import shutil
import sys
import tempfile
from ctypes import byref
from dataclasses import dataclass, field

import fmpy
import numpy as np
import pythonfmu_exit_guard
from fmpy.fmi3 import FMU3Slave
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2True)

from . import kernel
from .errors import OrchestrateError
from .plan import Stage

NO_SET_FMU_STATE_PRIOR = ctypes.c_int(fmi2True)  # only the adaptive algorithm rolls FMUs back
MAY_SET_FMU_STATE_PRIOR = ctypes.c_int(0)
STATUS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
LOOP_TOLERANCE = 1e-12       # relative change at which a fixed-point iteration has converged
LOOP_MAX_ITERATIONS = 100


class FmuFailed(OrchestrateError):
    """An FMU call returned fmi2Discard, fmi2Error or fmi2Fatal (or produced NaN/Inf).

    ``cause``: "discard", "error", "fatal" (the status returned), "non-finite" (a value the
    master refused), "loop" (an algebraic loop that did not converge) or "instantiation"."""

    def __init__(self, message, time, cause):
        super().__init__(message)
        self.time = time
        self.cause = cause


@dataclass
class Instance:
    name: str
    fmu: object                       # fmpy FMU2Slave or FMU3Slave
    component: object                 # the instance handle, as a c_void_p
    get_real: object                  # the C functions, without argtypes (see raw_function)
    set_real: object
    do_step: object
    log: list = field(default_factory=list)
    prefix: str = "fmi2"              # of the FMI names, for messages
    function_names: tuple = ()        # of get_real, set_real, do_step
    recorded: object = None           # Port of the variables written to the results


@dataclass
class Port:
    """Value references of one FMU and a value buffer for them, allocated once."""
    instance: Instance
    references: object                # ctypes array of fmi2ValueReference
    values: object                    # ctypes array of fmi2Real, passed to the FMU
    size: object                      # c_size_t
    view: object                      # memoryview of ``values``: fast element access
    names: list                       # the variable names, for messages


@dataclass
class CompiledStage:
    reads: list                       # Ports to get
    writes: list                      # Ports to set
    moves: list                       # (source values, i, target values, j, a, b, source Port)
    loop: list = None                 # variable names of an algebraic loop to iterate


def simulate(plan, writer, progress=None, statistics=None, loop="auto"):
    """Run ``plan``, writing a row per communication point to ``writer`` (results.py).

    Returns the time reached. Raises FmuFailed when an FMU fails; the rows up to the
    failure are in ``writer`` then. ``statistics``, a dict, receives the step counts of the
    adaptive algorithm. ``loop`` chooses who runs the fixed-step schemes' points: "python"
    (run_points), "compiled" (the C kernel, run_points_compiled) or "auto" (the kernel when
    it can: see use_compiled_loop); the environment's ORCHESTRATE_LOOP overrides "auto"."""
    scratch = tempfile.mkdtemp(prefix="orchestrate_fmus_")
    instances = {}
    try:
        for name, component in plan.components.items():
            instances[name] = instantiate(component, scratch)
        time = plan.start_time
        apply_parameters(plan, instances)
        initialize(plan, instances)

        for stage in plan.initial_stages:
            move(compile_stage(stage, instances), time, plan.iterate_loops)
        recorded = [instances[name].recorded for name in plan.components]
        writer.start([f"{p.instance.name}.{name}" for p in recorded for name in p.names],
                     [p.values for p in recorded])
        if plan.algorithm == "adaptive":
            return simulate_adaptive(plan, instances, recorded, writer, progress,
                                     {} if statistics is None else statistics)

        if plan.algorithm == "gauss-seidel":
            # no moves at the point itself: each FMU's inflow is moved right before it steps
            point_stages = []
            sweep = [(instances[name], compile_inflow(plan, name, instances)) for name in plan.order]
        else:
            point_stages = [compile_stage(stage, instances) for stage in plan.stages]
            sweep = [(instance, None) for instance in instances.values()]
        if use_compiled_loop(plan, loop):
            time = run_points_compiled(plan, point_stages, sweep, recorded, writer, progress)
        else:
            time = run_points(plan, point_stages, sweep, recorded, writer, progress)
        for instance in instances.values():
            call(instance.fmu.terminate, instance, f"{instance.prefix}Terminate", time)
        return time
    finally:
        for instance in instances.values():
            release(instance)
        shutil.rmtree(scratch, ignore_errors=True)


def run_points(plan, point_stages, sweep, recorded, writer, progress):
    """The fixed-step schemes' loop over the communication points, in Python.

    point_stages are moved at every point k > 0 (default, jacobi); ``sweep`` lists
    (Instance, inflow stage or None) in stepping order, an inflow being moved right before
    its FMU steps (gauss-seidel). kernel/step_loop.c is this function in C."""
    t0, h, steps = plan.start_time, plan.step_size, plan.steps
    step_size = ctypes.c_double(h)
    for k in range(steps + 1):
        # the communication point from the integer k: no drift accumulates over a run
        time = t0 + k * h
        if k > 0:
            for stage in point_stages:
                move(stage, time, plan.iterate_loops)
        if k % plan.record_every == 0 or k == steps:
            record(writer, recorded, time)
        if progress is not None:
            progress(k, steps)
        if k == steps:
            break
        for instance, inflow in sweep:
            if inflow is not None:
                # gauss-seidel: each FMU sees what the ones before it have just produced
                move(inflow, time, False)
            step(instance, time, step_size)
    return time


def use_compiled_loop(plan, loop="auto"):
    """Whether the C kernel runs the points. It does not iterate algebraic loops (the Python
    loop does), and without a C compiler there is none; "auto" then falls back to Python."""
    loop = os.environ.get("ORCHESTRATE_LOOP", "auto") if loop == "auto" else loop
    if loop not in ("auto", "python", "compiled"):
        raise OrchestrateError(f"unknown loop '{loop}' (choose from auto, python, compiled)")
    iterating = plan.iterate_loops and any(stage.loop for stage in plan.stages)
    if loop == "python" or (loop == "auto" and iterating):
        return False
    if loop == "compiled" and iterating:
        raise OrchestrateError("the compiled loop does not iterate algebraic loops")
    if loop == "compiled" and not kernel.available():
        raise OrchestrateError(kernel.unavailable_reason())
    return kernel.available()


def run_points_compiled(plan, point_stages, sweep, recorded, writer, progress):
    """run_points by kernel/step_loop.c, a block of rows at a time: each block goes to the
    writer before the next is run, and a failure's message is made by the functions the
    Python loop uses (check, report_non_finite, non_finite_move), from what the kernel says
    failed where."""
    compiled = kernel.CompiledLoop(plan, point_stages, sweep, recorded)
    k = 0
    while k <= plan.steps:
        first = k
        k, rows, failure = compiled.run(first)
        error = None
        if failure is not None:
            try:
                raise_kernel_failure(compiled, failure, plan.start_time + failure.k * plan.step_size)
            except FmuFailed as failed:
                error = failed
        write_rows(writer, rows, recorded)
        if progress is not None:
            for point in range(first, min(k, plan.steps + 1)):
                progress(point, plan.steps)
        if error is not None:
            raise error
    return plan.start_time + plan.steps * plan.step_size


def raise_kernel_failure(compiled, failure, time):
    if failure.kind == kernel.FMI_STATUS:
        instance = compiled.instances[failure.fmu]
        check(failure.status, instance, instance.function_names[failure.function], time)
    elif failure.kind == kernel.MOVED_VALUE_NOT_FINITE:
        source, i, _, _, a, b, source_port = compiled.moves[failure.move]
        non_finite_move(source_port, i, a * source[i] + b, time)
    report_non_finite(compiled.ports[failure.port], time)
    raise AssertionError(f"the kernel reported failure {failure.kind} that does not fail")


def write_rows(writer, rows, recorded):
    """Rows made by the kernel to ``writer``: in one go if it can take them (ResultWriter),
    else row by row through its ``append`` from the recorded ports' buffers."""
    if hasattr(writer, "append_rows"):
        writer.append_rows(rows)
        return
    views = [np.ctypeslib.as_array(p.values) for p in recorded]
    for row in rows:
        offset = 1
        for view in views:
            view[:] = row[offset:offset + len(view)]
            offset += len(view)
        writer.append(float(row[0]))


def simulate_adaptive(plan, instances, recorded, writer, progress, statistics):
    """The adaptive communication step: step doubling with rollback through FMU state.

    From t with step H, every FMU is saved, the system takes one step of H (values moved as
    in the default scheme), then is restored and takes two steps of H/2. The recorded
    variables at t + H of the two give the local error estimate
    max |one - two| / (tolerance (1 + |two|)). At most 1 the step is accepted, the FMUs stay
    in the two-half-step state (the more accurate one) and a row is written; above 1 the FMUs
    are restored to t and H shrinks. The coupling is a sampled hold, first order, so the
    local error goes as H^2: the next step is H (0.9 / error)^(1/2), at most twice and at
    least a fifth of H, within the minimum and maximum step. At the minimum step a step over
    tolerance is accepted and counted, so the run always ends."""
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
        finally:
            for instance, state in zip(everyone, saved):
                free_state(instance, state)
        step_size = min(control.max_step, max(control.min_step, trial * growth))
        if progress is not None:
            progress(min(plan.steps, round((time - t0) / plan.step_size)), plan.steps)
    statistics.update(steps_accepted=accepted, steps_rejected=rejected,
                      steps_over_tolerance_at_minimum=forced,
                      smallest_step=smallest if accepted else None,
                      largest_step=largest if accepted else None)
    for instance in everyone:
        call(instance.fmu.terminate, instance, f"{instance.prefix}Terminate", time)
    return time


def advance(stages, everyone, time, step_size, iterate_loops):
    """One communication step of the default scheme from ``time``; the FMUs are told that
    they may be set back to a state before ``time`` (a rejected step is)."""
    for stage in stages:
        move(stage, time, iterate_loops)
    size = ctypes.c_double(step_size)
    for instance in everyone:
        step(instance, time, size, MAY_SET_FMU_STATE_PRIOR)


def read_values(recorded, stages, time, iterate_loops):
    """The recorded variables at ``time``, after moving values along the connections (so
    feedthrough outputs see their inputs of that time)."""
    for stage in stages:
        move(stage, time, iterate_loops)
    get_ports(recorded, time)
    return [value for recorded_port in recorded for value in recorded_port.view]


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


# ------------------------------------------------------------------------------ set-up
def instantiate(component, scratch):
    """Extract and instantiate one FMU (FMI 2 or 3 co-simulation); an Instance whose C
    functions all take (component, ...) the FMI 2 way, whatever the FMU's version."""
    model_description = component.model_description
    unzip_directory = fmpy.extract(str(component.fmu_path), unzipdir=f"{scratch}/{component.name}")
    fmi3 = component.fmi_version == "3.0"
    pythonfmu_exit_guard.install()  # any pythonfmu FMU, ours or not, may be among them
    fmu = (FMU3Slave if fmi3 else FMU2Slave)(
        guid=model_description.guid, unzipDirectory=unzip_directory,
        modelIdentifier=model_description.coSimulation.modelIdentifier, instanceName=component.name)
    log = LOGS[component.name] = []
    try:
        # pythonfmu FMUs send nothing, not even errors, to the logger unless logging is on
        if fmi3:
            fmu.instantiate(loggingOn=True, logMessage=fmi3_logger(component.name))
        else:
            fmu.instantiate(callbacks=shared_callbacks(), loggingOn=True)
    except Exception:
        fmu.freeLibrary()
        function = "fmi3InstantiateCoSimulation" if fmi3 else "fmi2Instantiate"
        raise FmuFailed(f"FMU '{component.name}': {function} failed", None, "instantiation") from None
    handle = ctypes.c_void_p(fmu.component)
    names = FMI3_FUNCTIONS if fmi3 else FMI2_FUNCTIONS
    functions = fmi3_functions(fmu) if fmi3 else [raw_function(fmu, name) for name in names]
    instance = Instance(component.name, fmu, handle, *functions, log,
                        prefix="fmi3" if fmi3 else "fmi2", function_names=names)
    instance.recorded = port(instance, component.recorded)
    return instance


FMI2_FUNCTIONS = ("fmi2GetReal", "fmi2SetReal", "fmi2DoStep")
FMI3_FUNCTIONS = ("fmi3GetFloat64", "fmi3SetFloat64", "fmi3DoStep")


def fmi3_functions(fmu):
    """fmi3GetFloat64, fmi3SetFloat64 and fmi3DoStep behind FMI 2 signatures. fmi3DoStep's
    event and early-return flags are not used: the master asks for neither."""
    get_float64, set_float64, do_step = (raw_function(fmu, name) for name in FMI3_FUNCTIONS)
    event, terminate, early = ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool()
    flags = (ctypes.pointer(event), ctypes.pointer(terminate), ctypes.pointer(early),
             ctypes.pointer(ctypes.c_double()))
    promise = {True: ctypes.c_bool(True), False: ctypes.c_bool(False)}

    def get_real(instance, references, size, values):
        return get_float64(instance, references, size, values, size)

    def set_real(instance, references, size, values):
        return set_float64(instance, references, size, values, size)

    def step(instance, time, step_size, no_set_prior):
        return do_step(instance, time, step_size, promise[bool(no_set_prior.value)], *flags)
    return get_real, set_real, step


#: Every warning and error of every FMU instance, by instance name (= component name).
#: FMI 2 FMUs share one logger because fmpy's native proxy, which formats their
#: printf-style messages, forwards to a single Python logger per process.
LOGS = {}
_callbacks = None


def keep_and_show(name, status, message):
    """Print warnings and worse to stderr as they come, so that an FMU's explanation
    precedes the master's error line, and keep them for that line."""
    if status < 1:
        return
    text = message.decode("utf-8", "replace")
    LOGS.setdefault(name, []).append((status, text))
    label = STATUS[status] if status < len(STATUS) else status
    print(f"[{name}] {label}: {text}", file=sys.stderr, flush=True)


def fmi2_logger(environment, instance_name, status, category, message):
    keep_and_show(instance_name.decode("utf-8", "replace") if instance_name else "?", status, message)


def fmi3_logger(name):
    """FMI 3 log messages carry no instance name, so each instance gets its own logger."""
    return lambda environment, status, category, message: keep_and_show(name, status, message)


def shared_callbacks():
    global _callbacks
    if _callbacks is None:
        from fmpy.logging import addLoggerProxy
        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(fmi2_logger)
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)
        addLoggerProxy(byref(callbacks))
        _callbacks = callbacks
    return _callbacks


def apply_parameters(plan, instances):
    for name, variable, value in plan.parameter_values:
        instance = instances[name]
        # fmpy's setters are named after the FMI type: setReal (FMI 2), setFloat64 (FMI 3)...
        setter = getattr(instance.fmu, f"set{variable.type}")
        call(lambda: setter([variable.valueReference], [value]), instance,
             f"{instance.prefix}Set{variable.type} ({variable.name} = {value!r})", plan.start_time)


def initialize(plan, instances):
    start, stop = plan.start_time, plan.stop_time
    for instance in instances.values():
        fmu = instance.fmu
        if instance.prefix == "fmi2":
            call(lambda: fmu.setupExperiment(startTime=start, stopTime=stop), instance,
                 "fmi2SetupExperiment", start)
            call(fmu.enterInitializationMode, instance, "fmi2EnterInitializationMode", start)
        else:
            call(lambda: fmu.enterInitializationMode(startTime=start, stopTime=stop), instance,
                 "fmi3EnterInitializationMode", start)
        call(fmu.exitInitializationMode, instance, f"{instance.prefix}ExitInitializationMode", start)


def call(function, instance, name, time):
    """Call an fmpy wrapper, turning its exception into FmuFailed."""
    try:
        function()
    except fmpy.fmi1.FMICallException as error:
        check(error.status, instance, name, time)


def release(instance):
    try:
        instance.fmu.freeInstance()
    except Exception:  # a failed FMU may refuse even this; the run's error matters more
        pass


def raw_function(fmu, name):
    """A fresh handle on the FMU's C function ``name`` with no argtypes, so a call passes
    ready ctypes objects through unconverted (half the cost of fmpy's prototyped handle)."""
    function = fmu.dll[name]  # indexing, unlike attribute access, is not cached by ctypes
    function.restype = ctypes.c_int
    return function


def port(instance, variables):
    size = len(variables)
    values = (ctypes.c_double * size)()
    return Port(instance, (ctypes.c_uint * size)(*[v.valueReference for v in variables]),
                values, ctypes.c_size_t(size), memoryview(values).cast("B").cast("d"),
                [v.name for v in variables])


def compile_stage(stage, instances):
    """Ports and moves for one Stage: one get per source FMU, one set per target FMU."""
    reads, writes = {}, {}
    for link in stage.links:
        reads.setdefault(link.source_component, {})[link.source.name] = link.source
        writes.setdefault(link.target_component, {})[link.target.name] = link.target
    read_ports = {name: port(instances[name], list(v.values())) for name, v in reads.items()}
    write_ports = {name: port(instances[name], list(v.values())) for name, v in writes.items()}
    moves = []
    for link in stage.links:
        source = read_ports[link.source_component]
        target = write_ports[link.target_component]
        moves.append((source.view, source.names.index(link.source.name),
                      target.view, target.names.index(link.target.name),
                      link.a, link.b, source))
    return CompiledStage(list(read_ports.values()), list(write_ports.values()), moves, stage.loop)


def compile_inflow(plan, name, instances):
    """The Gauss-Seidel stage of one FMU: every link into it."""
    return compile_stage(Stage([link for link in plan.links if link.target_component == name]), instances)


# ------------------------------------------------------------------------------ per step
def move(stage, time, iterate):
    """Read the stage's sources, set its targets; an algebraic loop is repeated until the
    moved values stop changing (fixed-point iteration)."""
    transfer(stage, time)
    if stage.loop is None or not iterate:
        return
    previous = [values[i] for _, _, values, i, *_ in stage.moves]
    for _ in range(LOOP_MAX_ITERATIONS):
        transfer(stage, time)
        current = [values[i] for _, _, values, i, *_ in stage.moves]
        if all(abs(c - p) <= LOOP_TOLERANCE * max(1.0, abs(c)) for c, p in zip(current, previous)):
            return
        previous = current
    raise FmuFailed(f"algebraic loop {' -> '.join(stage.loop)} did not converge in "
                    f"{LOOP_MAX_ITERATIONS} iterations at t = {time:g} s", time, "loop")


def transfer(stage, time):
    get_ports(stage.reads, time)
    for source, i, target, j, a, b, source_port in stage.moves:
        value = a * source[i] + b
        if value - value != 0.0:  # NaN or Inf: x - x is 0 only for finite x
            non_finite_move(source_port, i, value, time)
        target[j] = value
    for write in stage.writes:
        instance = write.instance
        status = instance.set_real(instance.component, write.references, write.size, write.values)
        if status > 1:
            check(status, instance, instance.function_names[1], time)


def non_finite_move(source_port, i, value, time):
    """Raise for a moved value that is NaN or Inf: the source's own, or made so by the
    connection's unit conversion and transformation."""
    report_non_finite(source_port, time)
    raise FmuFailed(f"FMU '{source_port.instance.name}': '{source_port.names[i]}' = "
                    f"{source_port.values[i]!r} overflows to {value!r} through its connection's "
                    f"unit conversion and transformation at t = {time:g} s", time, "non-finite")


def get_ports(ports, time):
    """Fill each port's values from its FMU."""
    for values_port in ports:
        instance = values_port.instance
        status = instance.get_real(instance.component, values_port.references,
                                   values_port.size, values_port.values)
        if status > 1:
            check(status, instance, instance.function_names[0], time)


def record(writer, recorded, time):
    get_ports(recorded, time)
    write_row(writer, recorded, time)


def write_row(writer, recorded, time):
    """Append the values the recorded ports hold now, refusing NaN and Inf."""
    writer.append(time)
    for recorded_port in recorded:
        total = sum(recorded_port.view)
        if total - total != 0.0:
            report_non_finite(recorded_port, time)


def report_non_finite(values_port, time):
    for name, value in zip(values_port.names, values_port.values):
        if not math.isfinite(value):
            raise FmuFailed(f"FMU '{values_port.instance.name}': '{name}' is {value!r} at "
                            f"t = {time:g} s", time, "non-finite")


def step(instance, time, step_size, no_set_prior=None):
    status = instance.do_step(instance.component, ctypes.c_double(time), step_size,
                              NO_SET_FMU_STATE_PRIOR if no_set_prior is None else no_set_prior)
    if status > 1:
        check(status, instance, instance.function_names[2], time)


def check(status, instance, function, time):
    if status <= 1:
        return
    label = STATUS[status] if status < len(STATUS) else f"illegal status {status}"
    at = "" if time is None else f" at t = {time:g} s"
    last = next((text for level, text in reversed(instance.log) if level >= 2), None)
    reason = f": {' '.join(last.split())[:300]}" if last else ""
    raise FmuFailed(f"FMU '{instance.name}': {function} returned {instance.prefix}{label}{at}{reason}",
                    time, label.lower())
