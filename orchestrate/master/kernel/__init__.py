"""The compiled stepping kernel (step_loop.c): build, load, and hand it a prepared system.

``step_loop.c`` is compiled at first use (orchestrate.compiled) into
``<build dir>/kernel/step_loop-<hash>.so``. Without a compiler (or when it fails)
``available()`` is false and says why, and the master runs its Python loop instead.

``CompiledLoop`` turns what master.simulate has prepared (Instances, CompiledStages, Ports:
all ctypes objects already) into the C structs of step_loop.c, sharing the very value
buffers, and runs blocks of communication points into a row buffer. The kernel keeps its
own copies of String values (freed by ``close``); a recorded text's cell holds its offset in
the block's arena, and ``text`` reads it back.
"""

import ctypes
from pathlib import Path

import numpy as np

from ... import compiled
from ...compiled import compiler  # noqa: F401  (the kernel's compiler, as tests and messages name it)
from ...errors import OrchestrateError
from ...interrupts import flag as interrupt_flag
from ...times import MAX_STEPS
from .. import last_words
from ..pacing import OVERRUN_POLICIES, paced_record

SOURCE = Path(__file__).resolve().parent / "step_loop.c"
FLAGS = ("-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-O2", "-fPIC", "-shared", "-pthread",
         # the same rounding as Python: no fused multiply-add, no fast-math
         "-ffp-contract=off")
#: step_loop.c's failure kinds
NO_FAILURE, FMI_STATUS, MOVED_VALUE_NOT_FINITE, RECORDED_VALUE_NOT_FINITE, INTERRUPTED, TEXT_REFUSED, \
    OUT_OF_MEMORY, OVERRUN = range(8)
#: which call failed, for FMI_STATUS
GET, SET, DO_STEP = range(3)
#: rows per block: the failure of a long run still reaches the writer block by block
BLOCK_ROWS = 1000
#: A paced run's block hands back to Python after this long: the writer, the progress line and
#: a signal's Python handler get their turn in the slack before a deadline
HAND_BACK_S = 0.1

class Fmu(ctypes.Structure):
    _fields_ = [("component", ctypes.c_void_p), ("do_step", ctypes.c_void_p), ("fmi3", ctypes.c_int),
                ("do_step_call", ctypes.c_longlong), ("step_begin", ctypes.c_void_p), ("step_end", ctypes.c_void_p)]


class Port(ctypes.Structure):
    _fields_ = [("fmu", ctypes.c_int), ("get", ctypes.c_void_p), ("set", ctypes.c_void_p),
                ("kind", ctypes.c_int), ("references", ctypes.c_void_p),
                ("values", ctypes.c_void_p), ("size", ctypes.c_size_t),
                ("owned", ctypes.c_void_p), ("owned_capacity", ctypes.c_void_p),
                ("get_call", ctypes.c_longlong), ("set_call", ctypes.c_longlong)]


class Texts(ctypes.Structure):
    _fields_ = [("arena", ctypes.c_void_p), ("capacity", ctypes.c_size_t), ("used", ctypes.c_size_t)]


class Move(ctypes.Structure):
    _fields_ = [("source_port", ctypes.c_int), ("source_index", ctypes.c_int),
                ("target_port", ctypes.c_int), ("target_index", ctypes.c_int),
                ("a", ctypes.c_double), ("b", ctypes.c_double)]


class Stage(ctypes.Structure):
    _fields_ = [(name, ctypes.c_int) for name in ("first_read", "read_count", "first_write",
                                                  "write_count", "first_move", "move_count")]


class Step(ctypes.Structure):
    _fields_ = [("inflow_stage", ctypes.c_int), ("fmu", ctypes.c_int)]


class Pace(ctypes.Structure):
    _fields_ = [("period", ctypes.c_double), ("on_overrun", ctypes.c_int), ("hand_back_ns", ctypes.c_longlong),
                ("lateness", ctypes.c_void_p), ("started", ctypes.c_int),
                ("start_ns", ctypes.c_longlong), ("block_ends_ns", ctypes.c_longlong),
                ("arrived", ctypes.c_longlong), ("arrived_ns", ctypes.c_longlong),
                ("overruns", ctypes.c_longlong), ("skipped", ctypes.c_longlong), ("late", ctypes.c_double)]


class System(ctypes.Structure):
    _fields_ = [("fmus", ctypes.POINTER(Fmu)), ("ports", ctypes.POINTER(Port)),
                ("stage_reads", ctypes.POINTER(ctypes.c_int)),
                ("stage_writes", ctypes.POINTER(ctypes.c_int)),
                ("moves", ctypes.POINTER(Move)), ("stages", ctypes.POINTER(Stage)),
                ("point_stages", ctypes.POINTER(ctypes.c_int)), ("point_stage_count", ctypes.c_int),
                ("steps_of_a_point", ctypes.POINTER(Step)), ("step_count", ctypes.c_int),
                ("recorded_ports", ctypes.POINTER(ctypes.c_int)), ("recorded_count", ctypes.c_int),
                ("start_time", ctypes.c_double), ("step_size", ctypes.c_double),
                ("steps", ctypes.c_longlong), ("record_every", ctypes.c_longlong),
                ("row_width", ctypes.c_int), ("interrupted", ctypes.POINTER(ctypes.c_int)),
                ("texts", ctypes.POINTER(Texts)), ("where", ctypes.POINTER(last_words.Where)),
                ("pool", ctypes.c_void_p), ("steps_at_once", ctypes.c_int), ("pace", ctypes.POINTER(Pace))]


class Failure(ctypes.Structure):
    _fields_ = [("kind", ctypes.c_int), ("fmu", ctypes.c_int), ("function", ctypes.c_int),
                ("status", ctypes.c_int), ("terminate", ctypes.c_int), ("reached", ctypes.c_double),
                ("move", ctypes.c_int), ("port", ctypes.c_int), ("k", ctypes.c_longlong)]


# ------------------------------------------------------------------------------ build, load
def library_path(cc):
    return compiled.library_path(SOURCE, FLAGS, cc)


def build():
    """Compile step_loop.c unless its build for this source, flags and compiler exists;
    returns the library's path. Raises OSError / CalledProcessError when it cannot."""
    return compiled.build(SOURCE, FLAGS)


def declare(loaded):
    function = loaded.orchestrate_run_points
    function.argtypes = [ctypes.POINTER(System), ctypes.c_longlong, ctypes.c_void_p,
                         ctypes.c_longlong, ctypes.POINTER(ctypes.c_longlong), ctypes.POINTER(Failure)]
    function.restype = ctypes.c_longlong
    loaded.orchestrate_free_texts.argtypes = [ctypes.POINTER(System), ctypes.c_int]
    loaded.orchestrate_free_texts.restype = None
    int_array = ctypes.POINTER(ctypes.c_int)
    loaded.orchestrate_pool_start.argtypes = [ctypes.POINTER(System), ctypes.c_int, int_array, int_array, int_array,
                                              ctypes.c_int]
    loaded.orchestrate_pool_start.restype = ctypes.c_void_p
    loaded.orchestrate_pool_stop.argtypes = [ctypes.c_void_p]
    loaded.orchestrate_pool_stop.restype = None


LIBRARY = compiled.Library(lambda: build(), "kernel", declare)


def library():
    """The loaded kernel, or None (``unavailable_reason()`` says why)."""
    return LIBRARY.get()


def available():
    return library() is not None


def unavailable_reason():
    return LIBRARY.unavailable_reason()


# ------------------------------------------------------------------------------ a prepared run
def address(function):
    return ctypes.cast(function, ctypes.c_void_p).value


def step_halves(instance):
    """(step_begin, step_end) of an isolated instance: its proxy's doStep in two halves
    (master/isolation/proxy.c); (None, None) for an FMU in process."""
    if not instance.isolated:
        return None, None
    dll = instance.fmu.dll
    return address(dll.orchestrate_proxy_step_begin), address(dll.orchestrate_proxy_step_end)


def array(kind, items):
    return (kind * max(1, len(items)))(*items)


class CompiledLoop:
    """One run's system in step_loop.c's structs.

    point_stages: the CompiledStages moved at every point k > 0; stepping_order:
    [(Instance, inflow CompiledStage or None)] in the order the FMUs step (an inflow is
    moved right before its FMU steps), as the plan's scheme gives them
    (Scheme.point_stages, Scheme.stepping_order); recorded: the Ports of a row.

    threads > 1 (stepping orders without inflows only): that many threads step each point,
    the caller's among them, each a fixed slice of the stepping order; the places in
    ``pinned`` (FMUs that must not step beside others) all go to the caller's thread.

    pacing (master.pacing.Pacing, or None): each point waits for its deadline; ``lateness``
    (s, by point) and ``pace`` (overruns, skipped periods) say how it went."""

    def __init__(self, plan, point_stages, stepping_order, recorded, threads=1, pinned=(), pacing=None):
        if not 0 <= plan.steps <= MAX_STEPS:  # step_loop.c counts points in a long long
            raise OrchestrateError(f"{plan.steps} steps: the compiled loop runs 0 .. {MAX_STEPS}")
        self.instances, self.ports, self.moves = [], [], []
        self.step_size = plan.step_size
        fmu_index, port_index = {}, {}

        def fmu(instance):
            if id(instance) not in fmu_index:
                fmu_index[id(instance)] = len(self.instances)
                self.instances.append(instance)
            return fmu_index[id(instance)]

        def port(values_port):
            if id(values_port) not in port_index:
                port_index[id(values_port)] = len(self.ports)
                self.ports.append(values_port)
                fmu(values_port.instance)
            return port_index[id(values_port)]

        for instance, _ in stepping_order:  # the FMUs in stepping order first
            fmu(instance)
        stages, reads, writes, moves = [], [], [], []

        def stage(compiled):
            """Append one CompiledStage; its index in ``stages``."""
            stages.append(Stage(len(reads), len(compiled.reads), len(writes), len(compiled.writes),
                                len(moves), len(compiled.moves)))
            reads.extend(port(p) for p in compiled.reads)
            writes.extend(port(p) for p in compiled.writes)
            for move in compiled.moves:
                _, i, _, j, a, b, source, target, _ = move
                moves.append(Move(port(source), i, port(target), j, a, b))
                self.moves.append(move)
            return len(stages) - 1

        point = [stage(compiled) for compiled in point_stages]
        steps = [Step(-1 if inflow is None else stage(inflow), fmu(instance)) for instance, inflow in stepping_order]
        recorded_ports = [port(p) for p in recorded]

        fmus = [Fmu(address(instance.component), address(instance.c_do_step), instance.prefix == "fmi3",
                    instance.do_step_call, *step_halves(instance))
                for instance in self.instances]
        owned = {}  # String ports: the kernel's copies of their texts, and the capacities
        c_ports = []
        for p in self.ports:
            if p.value_kind.move == "string":
                owned[id(p)] = ((ctypes.c_void_p * max(1, p.size.value))(),
                                (ctypes.c_size_t * max(1, p.size.value))())
            buffers = owned.get(id(p), (None, None))
            c_ports.append(Port(fmu(p.instance), address(p.accessor.c_get), address(p.accessor.c_set),
                                p.value_kind.code, address(p.references), address(p.values), p.size.value,
                                *(address(b) if b is not None else None for b in buffers),
                                p.accessor.get_call, p.accessor.set_call))
        self.row_width = 1 + sum(p.size.value for p in recorded)
        arrays = dict(fmus=array(Fmu, fmus), ports=array(Port, c_ports),
                      stage_reads=array(ctypes.c_int, reads), stage_writes=array(ctypes.c_int, writes),
                      moves=array(Move, moves), stages=array(Stage, stages),
                      point_stages=array(ctypes.c_int, point), steps_of_a_point=array(Step, steps),
                      recorded_ports=array(ctypes.c_int, recorded_ports))
        self.texts = Texts()
        self._arrays = (arrays, owned)  # kept alive here: System only points at them
        self.system = System(**arrays, point_stage_count=len(point), step_count=len(steps),
                             recorded_count=len(recorded_ports), start_time=plan.start_time,
                             step_size=plan.step_size, steps=plan.steps,
                             record_every=plan.record_every, row_width=self.row_width,
                             interrupted=ctypes.pointer(interrupt_flag), texts=ctypes.pointer(self.texts),
                             where=ctypes.pointer(last_words.WHERE))
        #: the row columns of the recorded String values
        self.text_columns, column = [], 1
        for p in recorded:
            if p.value_kind.move == "string":
                self.text_columns += range(column, column + p.size.value)
            column += p.size.value
        self.rows = np.empty((BLOCK_ROWS, self.row_width))
        self.rows_filled = ctypes.c_longlong()
        self.failure = Failure()
        self.pacing, self.pace = pacing, None
        if pacing is not None:
            self.lateness = np.full(plan.steps + 1, np.nan)
            self.pace = Pace(period=pacing.period(plan.step_size), on_overrun=OVERRUN_POLICIES.index(pacing.on_overrun),
                             hand_back_ns=int(HAND_BACK_S * 1e9), lateness=self.lateness.ctypes.data, arrived=-1)
            self.system.pace = ctypes.pointer(self.pace)
        self.threads = 1
        # every FMU of the point in a worker and nothing moving between their steps: each doStep
        # sent before any reply is awaited, the workers stepping at once with no thread here
        self.system.steps_at_once = int(threads == 1 and len(stepping_order) > 1 and all(
            inflow is None and instance.isolated for instance, inflow in stepping_order))
        if threads > 1:
            if any(inflow is not None for _, inflow in stepping_order):
                raise ValueError("threads step only a stepping order without inflows")
            slices = thread_slices(len(stepping_order), set(pinned), threads)
            if len(slices) > 1:
                self.start_pool(slices, not any(instance.isolated for instance, _ in stepping_order))

    def start_pool(self, slices, spin=True):
        places = [place for piece in slices for place in piece]
        firsts = [sum(len(piece) for piece in slices[:t]) for t in range(len(slices))]
        self._slices = (array(ctypes.c_int, places), array(ctypes.c_int, firsts),
                        array(ctypes.c_int, [len(piece) for piece in slices]))
        self.system.pool = library().orchestrate_pool_start(ctypes.byref(self.system), len(slices), *self._slices,
                                                            int(spin))
        self.threads = len(slices) if self.system.pool else 1  # no thread to be had: the caller alone

    def run(self, first, rows=BLOCK_ROWS):
        """Run points from ``first`` until ``rows`` rows (at most BLOCK_ROWS) are written, the
        end, or a failure: (the next point, the rows written, the Failure or None)."""
        after = library().orchestrate_run_points(
            ctypes.byref(self.system), first, self.rows.ctypes.data, min(rows, BLOCK_ROWS),
            ctypes.byref(self.rows_filled), ctypes.byref(self.failure))
        failed = self.failure.kind != NO_FAILURE
        return after, self.rows[:self.rows_filled.value], self.failure if failed else None

    def paced_record(self):
        """What results.json says of the pacing (master.pacing.paced_record)."""
        pace = self.pace
        reached = pace.arrived + 1
        return paced_record(self.pacing, self.lateness[:reached], pace.overruns, pace.skipped, reached,
                            self.step_size, (pace.arrived_ns - pace.start_ns) * 1e-9 if pace.started else None)

    def text(self, cell):
        """The recorded text whose cell (its offset in this block's arena) is ``cell``."""
        return ctypes.string_at(self.texts.arena + int(cell)).decode("utf-8")

    def close(self):
        """Stop the threads; free the kernel's copies of the texts (the String ports point
        nowhere after)."""
        if self.system.pool:
            library().orchestrate_pool_stop(self.system.pool)
            self.system.pool = None
        library().orchestrate_free_texts(ctypes.byref(self.system), len(self.ports))


def thread_slices(count, pinned, threads):
    """The places 0 .. count - 1 of a stepping order in ``threads`` slices as even as they
    can be, each contiguous but for the first, the caller's thread's, which holds every
    place in ``pinned`` (and is then larger where they are many)."""
    sizes = [count // threads + (t < count % threads) for t in range(threads)]
    free = [place for place in range(count) if place not in pinned]
    first = sorted(pinned) + free[:max(0, sizes[0] - len(pinned))]
    rest = free[len(first) - len(pinned):]
    others = threads - 1
    slices, start = [first], 0
    for t in range(others):
        size = len(rest) // others + (t < len(rest) % others)
        slices.append(rest[start:start + size])
        start += size
    return [piece for piece in slices if piece] or [[]]
