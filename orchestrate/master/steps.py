"""The master's per-step primitives: ports (value buffers allocated once), stages compiled
from the plan, moving values along connections, stepping an FMU, and turning a refused call
or a NaN into ``FmuFailed`` with the FMU, function, status, time and the FMU's own message.

Every argument of the per-step C calls is a ctypes object prepared once (``Port``) and values
are moved through memoryviews, so the master's own work per FMU and step is a few Python
statements and C calls.

A port holds values of one FMI type (``VALUE_KINDS``: Float64, Float32, the integer types,
Boolean, String), got and set with that type's functions. A move carries a Real value through the
connection's factor and offset (in double, as SSP says), an integer as an integer (exactly,
through 64 bits: the planner allows only widening connections), a Boolean as true or
false and a String as its text. Recorded values go to the rows as doubles: exact for every integer up to 2^53, and a
wider Int64 / UInt64 value stops the run rather than be rounded; a String goes to the
writer as its text.

A String port's buffer is an array of char pointers. What fmi2GetString / fmi3GetString
hand back is valid only until the next call into that FMU, so the get copies every text at
once into bytes the array itself owns (``text_getter``), and checks it: a null pointer or
bytes that are not UTF-8 (FMI strings are UTF-8) stop the run, naming the variable.
"""

import ctypes
import math
from dataclasses import dataclass, field

import fmpy
from fmpy.fmi2 import fmi2True

from ..errors import OrchestrateError
from ..fmi.log import STATUS
from . import last_words
from .last_words import CALL
from ..fmi.termination import (DISCARD, TerminateRequested, fmi2_discard_asks_to_terminate,
                               fmi2_last_successful_time, is_terminate_request)

NO_SET_FMU_STATE_PRIOR = ctypes.c_int(fmi2True)  # only the adaptive algorithm rolls FMUs back
MAY_SET_FMU_STATE_PRIOR = ctypes.c_int(0)
LOOP_TOLERANCE = 1e-12       # relative change at which a fixed-point iteration has converged
LOOP_MAX_ITERATIONS = 100
#: Added to an FMI 3 doStep's status by its wrapper (instances.fmi3_do_step) when the FMU set
#: terminateSimulation, so that ``step`` tests one number, as for FMI 2.
ASKED_TO_TERMINATE = 16
#: What a String port's get returns (text_getter) when a text is a null pointer or not UTF-8.
TEXT_REFUSED = 32


class FmuFailed(OrchestrateError):
    """An FMU call returned fmi2Discard, fmi2Error or fmi2Fatal (or produced NaN/Inf).

    ``cause``: "discard", "error", "fatal" (the status returned), "non-finite" (a value the
    master refused), "loop" (an algebraic loop that did not converge) or "instantiation".
    ``component``: the FMU instance that failed or gave the value, if one did;
    ``fmu_message``: the last message of status discard or worse it logged (on one line,
    whole), or None: its own explanation, which orchestrate.outcomes classifies."""

    def __init__(self, message, time, cause, component=None, fmu_message=None):
        super().__init__(message)
        self.time = time
        self.cause = cause
        self.component = component
        self.fmu_message = fmu_message


@dataclass(frozen=True)
class ValueKind:
    """How values of one FMI type sit in a buffer: its C type, the memoryview format, and
    whether a move treats it as Real, Integer or Boolean (step_loop.c has the same codes)."""
    code: int
    ctype: object
    view_format: str                  # None: the view is the ctypes array itself (String)
    move: str                         # "real", "integer", "boolean" or "string"
    exact_in_double: bool = True      # every value converts to a double exactly


#: kind name -> ValueKind; step_loop.c's VALUE_* codes are the ``code``s.
VALUE_KINDS = {
    "float64": ValueKind(0, ctypes.c_double, "d", "real"),
    "float32": ValueKind(1, ctypes.c_float, "f", "real"),
    "int8": ValueKind(2, ctypes.c_int8, "b", "integer"),
    "uint8": ValueKind(3, ctypes.c_uint8, "B", "integer"),
    "int16": ValueKind(4, ctypes.c_int16, "h", "integer"),
    "uint16": ValueKind(5, ctypes.c_uint16, "H", "integer"),
    "int32": ValueKind(6, ctypes.c_int32, "i", "integer"),
    "uint32": ValueKind(7, ctypes.c_uint32, "I", "integer"),
    "int64": ValueKind(8, ctypes.c_int64, "q", "integer", exact_in_double=False),
    "uint64": ValueKind(9, ctypes.c_uint64, "Q", "integer", exact_in_double=False),
    "fmi2_boolean": ValueKind(10, ctypes.c_int, "i", "boolean"),   # fmi2Boolean is an int
    "fmi3_boolean": ValueKind(11, ctypes.c_bool, "?", "boolean"),  # fmi3Boolean is a bool
    "string": ValueKind(12, ctypes.c_char_p, None, "string"),      # fmi2String / fmi3String
}
#: FMI type -> value kind, per FMI version (the function suffix: fmi.driver's FMI2_ACCESSORS /
#: FMI3_ACCESSORS)
FMI2_VALUE_KINDS = {"Real": "float64", "Integer": "int32", "Enumeration": "int32",
                    "Boolean": "fmi2_boolean", "String": "string"}
FMI3_VALUE_KINDS = {"Float64": "float64", "Float32": "float32",
                    **{f"{sign}Int{bits}": f"{sign.lower()}int{bits}"
                       for sign in ("", "U") for bits in (8, 16, 32, 64)},
                    "Enumeration": "int64", "Boolean": "fmi3_boolean", "String": "string"}
#: The largest integer every double between -it and it represents exactly.
EXACT_INTEGER_LIMIT = 2 ** 53


def value_kind_of(prefix, fmi_type):
    """The ValueKind name of an FMI type for an instance of ``prefix`` ("fmi2" or "fmi3")."""
    return (FMI3_VALUE_KINDS if prefix == "fmi3" else FMI2_VALUE_KINDS)[fmi_type]


@dataclass
class Accessor:
    """The get and set functions of one value kind of one instance: ``get`` / ``set`` take
    (component, references, size, values) whatever the FMI version (FMI 3 ones wrapped),
    ``c_get`` / ``c_set`` the FMU's own functions for step_loop.c."""
    get: object
    set: object
    get_name: str
    set_name: str
    c_get: object
    c_set: object
    get_call: int = -1                # their numbers in last_words
    set_call: int = -1


@dataclass
class Instance:
    name: str
    fmu: object                       # fmpy FMU2Slave or FMU3Slave
    component: object                 # the instance handle, as a c_void_p
    accessors: dict                   # value kind name -> Accessor
    do_step: object                   # fmi2DoStep (FMI 3: wrapped), without argtypes
    c_do_step: object                 # the FMU's own doStep, for step_loop.c
    log: list = field(default_factory=list)
    prefix: str = "fmi2"              # of the FMI names, for messages
    do_step_name: str = "fmi2DoStep"
    recorded: list = field(default_factory=list)   # Ports of the variables written to the results
    terminate_simulation: object = None            # FMI 3: the c_bool doStep fills in, and
    last_successful_time: object = None            # the c_double
    log_mark: int = 0                              # messages logged before stepping began
    do_step_call: int = -1                         # its number in last_words
    isolated: bool = False                         # in a worker process (master.isolation)
    refused_set: object = None                     # isolated: isolation.refused_set of it, no arguments


@dataclass
class Port:
    """Value references of one FMU's variables of one value kind and a value buffer for
    them, allocated once."""
    instance: Instance
    references: object                # ctypes array of value references
    values: object                    # ctypes array of the kind's C type, passed to the FMU
    size: object                      # c_size_t
    view: object                      # memoryview of ``values``: fast element access
    names: list                       # the variable names, for messages
    kind: str = "float64"             # VALUE_KINDS name
    accessor: Accessor = None

    @property
    def value_kind(self):
        return VALUE_KINDS[self.kind]


@dataclass
class Stage:
    """Links moved together: read all sources, then set all targets. ``loop`` stages are
    repeated until their values settle (fixed-point iteration)."""
    links: list
    loop: list = None        # the variables of the algebraic loop, in cycle order


@dataclass
class CompiledStage:
    reads: list                       # Ports to get
    writes: list                      # Ports to set
    moves: list                       # (source values, i, target values, j, a, b, source Port)
    loop: list = None                 # variable names of an algebraic loop to iterate


def call(function, instance, name, time):
    """Call an fmpy wrapper, turning its exception into FmuFailed."""
    last_words.note(instance.name, name, time)
    try:
        function()
    except fmpy.fmi1.FMICallException as error:
        raise_if_failed(error.status, instance, name, time)


def port(instance, variables):
    """A Port of ``variables``, all of one value kind, of ``instance``."""
    size = len(variables)
    kinds = {value_kind_of(instance.prefix, v.type) for v in variables}
    assert len(kinds) <= 1, kinds
    kind = kinds.pop() if kinds else "float64"
    value_kind = VALUE_KINDS[kind]
    values = (value_kind.ctype * size)()
    if value_kind.view_format is None:  # String: indexing the array gives (a copy of) the text
        view = values
    else:
        view = memoryview(values).cast("B").cast(value_kind.view_format) if size else memoryview(b"")
    return Port(instance, (ctypes.c_uint * size)(*[v.valueReference for v in variables]),
                values, ctypes.c_size_t(size), view, [v.name for v in variables], kind,
                instance.accessors.get(kind))


def ports_in_order(instance, variables):
    """Ports of ``variables`` in their order, one per run of variables of one value kind."""
    runs = []
    for variable in variables:
        kind = value_kind_of(instance.prefix, variable.type)
        if runs and runs[-1][0] == kind:
            runs[-1][1].append(variable)
        else:
            runs.append((kind, [variable]))
    return [port(instance, members) for _, members in runs]


def compile_stage(stage, instances):
    """Ports and moves for one Stage: one get per source FMU and value kind, one set per
    target FMU and value kind. A move is (source view, i, target view, j, a, b, source Port,
    target Port, how the value moves: MOVE_REAL, MOVE_INTEGER or MOVE_BOOLEAN)."""
    reads, writes, keys = {}, {}, []
    for link in stage.links:
        # the ports by (component, value kind), found by key, not by search: near-linear in links
        source_key = (link.source_component, value_kind_of(instances[link.source_component].prefix,
                                                            link.source.type))
        target_key = (link.target_component, value_kind_of(instances[link.target_component].prefix,
                                                            link.target.type))
        reads.setdefault(source_key, {})[link.source.name] = link.source
        writes.setdefault(target_key, {})[link.target.name] = link.target
        keys.append((source_key, target_key))
    read_ports = {key: port(instances[key[0]], list(v.values())) for key, v in reads.items()}
    write_ports = {key: port(instances[key[0]], list(v.values())) for key, v in writes.items()}
    moves = []
    index = {id(p): {name: i for i, name in enumerate(p.names)}
             for p in (*read_ports.values(), *write_ports.values())}
    for link, (source_key, target_key) in zip(stage.links, keys):
        source, target = read_ports[source_key], write_ports[target_key]
        moves.append((source.view, index[id(source)][link.source.name],
                      target.view, index[id(target)][link.target.name],
                      link.a, link.b, source, target, move_kind(source, target)))
    return CompiledStage(list(read_ports.values()), list(write_ports.values()), moves, stage.loop)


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
        if all(settled(c, p) for c, p in zip(current, previous)):
            return
        previous = current
    raise FmuFailed(f"algebraic loop {' -> '.join(stage.loop)} did not converge in "
                    f"{LOOP_MAX_ITERATIONS} iterations at t = {time:g} s", time, "loop")


def settled(current, previous):
    """Whether a moved value stopped changing: a number within LOOP_TOLERANCE, a text equal."""
    if isinstance(current, bytes) or current is None:
        return current == previous
    return abs(current - previous) <= LOOP_TOLERANCE * max(1.0, abs(current))


MOVE_REAL, MOVE_INTEGER, MOVE_BOOLEAN, MOVE_BOOLEAN_TO_INT, MOVE_STRING = \
    "real", "integer", "boolean", "boolean to int", "string"


def move_kind(source, target):
    """How a value moves from Port ``source`` to Port ``target`` (decided once, not per step)."""
    kind = source.value_kind.move
    if kind == "boolean" and target.kind != "fmi3_boolean":
        return MOVE_BOOLEAN_TO_INT
    return {"real": MOVE_REAL, "integer": MOVE_INTEGER, "boolean": MOVE_BOOLEAN, "string": MOVE_STRING}[kind]


def transfer(stage, time):
    get_ports(stage.reads, time)
    for source, i, target, j, a, b, source_port, _, kind in stage.moves:
        if kind is MOVE_REAL:
            value = a * source[i] + b
            if value - value != 0.0:  # NaN or Inf: x - x is 0 only for finite x
                non_finite_move(source_port, i, value, time)
            target[j] = value
        elif kind is MOVE_INTEGER:
            target[j] = source[i]
        elif kind is MOVE_BOOLEAN:  # true is anything but 0
            target[j] = source[i] != 0
        elif kind is MOVE_BOOLEAN_TO_INT:  # to an fmi2Boolean
            target[j] = int(source[i] != 0)
        else:  # MOVE_STRING: the source's own copy of the text; the target array keeps it
            target[j] = source[i]
    for write in stage.writes:
        instance, accessor = write.instance, write.accessor
        CALL[0] = accessor.set_call
        status = accessor.set(instance.component, write.references, write.size, write.values)
        if status > 1:
            raise_if_failed(status, instance, accessor.set_name, time, write.names)


def non_finite_move(source_port, i, value, time):
    """Raise for a moved value that is NaN or Inf: the source's own, or made so by the
    connection's unit conversion and transformation."""
    report_non_finite(source_port, time)
    instance = source_port.instance
    raise FmuFailed(f"FMU '{instance.name}': '{source_port.names[i]}' = "
                    f"{source_port.values[i]!r} overflows to {value!r} through its connection's "
                    f"unit conversion and transformation at t = {time:g} s", time, "non-finite",
                    instance.name, last_refusal(instance))


def get_ports(ports, time):
    """Fill each port's values from its FMU."""
    for values_port in ports:
        instance, accessor = values_port.instance, values_port.accessor
        CALL[0] = accessor.get_call
        status = accessor.get(instance.component, values_port.references,
                              values_port.size, values_port.values)
        if status > 1:
            if status == TEXT_REFUSED and values_port.value_kind.move == "string":
                refused_text(values_port, time)  # else an FMU's own (illegal) status
            raise_if_failed(status, instance, accessor.get_name, time)


def text_getter(c_get, fmi3):
    """fmi2GetString / fmi3GetString behind the master's get signature: the texts are copied
    into the array's own bytes right after the call (the FMU's pointers die with its next
    call) and checked; TEXT_REFUSED if one is a null pointer or not UTF-8."""
    def get(component, references, size, values):
        status = c_get(component, references, size, values, size) if fmi3 else \
            c_get(component, references, size, values)
        if status > 1:
            return status
        texts = values[:]
        values[:] = texts  # the array now points at (and keeps) these copies
        for text in texts:
            if text is None or not utf8(text):
                return TEXT_REFUSED
        return status
    return get


def utf8(text):
    try:
        text.decode("utf-8")
    except UnicodeDecodeError:
        return False
    return True


def refused_text(values_port, time):
    """Raise for the first text of a String port that is a null pointer or not UTF-8 (none:
    return)."""
    instance, function = values_port.instance, values_port.accessor.get_name
    for name, text in zip(values_port.names, values_port.values):
        if text is None:
            problem = "a null pointer, not a string"
        elif not utf8(text):
            problem = f"{text[:80]!r}, which is not UTF-8 text (FMI strings are UTF-8)"
        else:
            continue
        raise FmuFailed(f"FMU '{instance.name}': {function} gave '{name}' = {problem} at t = {time:g} s",
                        time, "non-finite", instance.name, last_refusal(instance))


def record(writer, recorded, time):
    get_ports(recorded, time)
    write_row(writer, recorded, time)


def write_row(writer, recorded, time):
    """Append the values the recorded ports hold now, refusing NaN and Inf, and an integer
    a double would round (the row is kept, as the compiled loop keeps it). Texts were
    checked when they were got."""
    writer.append(time)
    for recorded_port in recorded:
        value_kind = recorded_port.value_kind
        if value_kind.move == "real":
            total = sum(recorded_port.view)
            if total - total != 0.0:
                report_non_finite(recorded_port, time)
        elif not value_kind.exact_in_double:
            if any(abs(value) > EXACT_INTEGER_LIMIT for value in recorded_port.view):
                report_non_finite(recorded_port, time)


def report_non_finite(values_port, time):
    """Raise for the first recorded value of the port that is NaN, infinite, or an integer
    beyond what a double holds exactly."""
    for name, value in zip(values_port.names, values_port.values):
        instance = values_port.instance
        if values_port.value_kind.move != "real":
            if abs(value) > EXACT_INTEGER_LIMIT:
                raise FmuFailed(f"FMU '{instance.name}': '{name}' = {value} at t = {time:g} s is beyond "
                                f"2^53, which the results cannot hold exactly", time, "non-finite",
                                instance.name, last_refusal(instance))
        elif not math.isfinite(value):
            # an FMU that refused its inputs may say so in its log and give NaN (pythonfmu
            # FMUs cannot return fmi2Error from a get): its message goes with the failure
            last = last_refusal(instance)
            raise FmuFailed(f"FMU '{instance.name}': '{name}' is {value!r} at t = {time:g} s"
                            + (f": {last[:300]}" if last else ""), time, "non-finite", instance.name, last)


def step(instance, time, step_size, no_set_prior=None):
    CALL[0] = instance.do_step_call  # its time: noted once per point by the loop
    status = instance.do_step(instance.component, ctypes.c_double(time), step_size,
                              NO_SET_FMU_STATE_PRIOR if no_set_prior is None else no_set_prior)
    if status > 1:
        asked = instance.terminate_simulation
        if asked is not None and asked.value:  # FMI 3: its wrapper added ASKED_TO_TERMINATE
            step_failed(instance, status - ASKED_TO_TERMINATE, time, step_size.value, True,
                        instance.last_successful_time.value)
        else:
            step_failed(instance, status, time, step_size.value)


def step_failed(instance, status, time, step_size, asks=None, reached=None):
    """After a doStep from ``time`` that returned ``status`` above warning or asked to
    terminate (``asks``: FMI 3's terminateSimulation, with ``reached`` its lastSuccessfulTime;
    FMI 2 is asked here, after a discard): raise TerminateRequested where
    orchestrate.fmi.termination's rule says it is one, else FmuFailed."""
    if instance.prefix == "fmi2" and status == DISCARD:
        asks = fmi2_discard_asks_to_terminate(instance.fmu.dll, instance.component.value, instance.log,
                                              instance.log_mark)
    if asks and is_terminate_request(status, asks, instance.log, instance.log_mark):
        if reached is None and instance.prefix == "fmi2":
            reached = fmi2_last_successful_time(instance.fmu.dll, instance.component.value)
        raise TerminateRequested(time, step_size, reached, instance.name)
    raise_if_failed(status, instance, instance.do_step_name, time)


def raise_if_failed(status, instance, function, time, names=()):
    """Raise FmuFailed for a status above fmi2Warning of ``function`` (a set: of the variables
    ``names``), naming the FMU, the status, the time and the FMU's own last refusal. An
    isolated FMU's failure that is a set it refused, sent with this call, names that set: the
    call that failed in process."""
    if status <= 1:
        return
    refused = instance.refused_set() if instance.refused_set is not None else None
    if refused is not None:
        status, function, names = refused
    label = STATUS[status] if status < len(STATUS) else f"illegal status {status}"
    of = f" of {', '.join(repr(name) for name in names)}" if names else ""
    at = "" if time is None else f" at t = {time:g} s"
    last = last_refusal(instance)
    reason = f": {last[:300]}" if last else ""
    raise FmuFailed(f"FMU '{instance.name}': {function}{of} returned {instance.prefix}{label}{at}{reason}",
                    time, label.lower(), instance.name, last)


def last_refusal(instance):
    """The last message of status discard or worse the instance logged, on one line; None."""
    return last_refusal_in(instance.log)


def last_refusal_in(log):
    """The last message of status discard or worse in ``log`` ((level, text) pairs), on one line; None."""
    last = next((text for level, text in reversed(log) if level >= 2), None)
    return " ".join(last.split()) if last else None
