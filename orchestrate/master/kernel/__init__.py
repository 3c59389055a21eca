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
import os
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
#: the relay's and the isolation messages' header, which step_loop.c includes
RELAY = (SOURCE.parent.parent / "isolation" / "relay.h", SOURCE.parent.parent / "isolation" / "protocol.h")
FLAGS = ("-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-O2", "-fPIC", "-shared", "-pthread",
         # the same rounding as Python: no fused multiply-add, no fast-math
         "-ffp-contract=off")
#: step_loop.c's failure kinds
NO_FAILURE, FMI_STATUS, MOVED_VALUE_NOT_FINITE, RECORDED_VALUE_NOT_FINITE, INTERRUPTED, TEXT_REFUSED, \
    OUT_OF_MEMORY, OVERRUN = range(8)
#: a relaying worker stopped because another failed or the run was interrupted (relay.h)
RELAY_STOPPED = 100
#: which call failed, for FMI_STATUS
GET, SET, DO_STEP = range(3)
#: rows per block: the failure of a long run still reaches the writer block by block
BLOCK_ROWS = 1000
#: A paced run's block hands back to Python after this long: the writer, the progress line and
#: a signal's Python handler get their turn in the slack before a deadline
HAND_BACK_S = 0.1
#: long longs between two threads' row counts in orchestrate_run_groups (step_loop.c's)
FILLED_STRIDE = 8

class Fmu(ctypes.Structure):
    _fields_ = [("component", ctypes.c_void_p), ("do_step", ctypes.c_void_p), ("fmi3", ctypes.c_int),
                ("do_step_call", ctypes.c_longlong), ("step_begin", ctypes.c_void_p), ("step_end", ctypes.c_void_p),
                ("get_later", ctypes.c_void_p), ("get_deferred_now", ctypes.c_void_p),
                ("relay_capable", ctypes.c_void_p), ("relay_plan", ctypes.c_void_p), ("relay_begin", ctypes.c_void_p),
                ("relay_poll", ctypes.c_void_p), ("relay_end", ctypes.c_void_p)]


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
                ("pool", ctypes.c_void_p), ("steps_at_once", ctypes.c_int), ("pace", ctypes.POINTER(Pace)),
                ("recorded_columns", ctypes.POINTER(ctypes.c_int)), ("records_time", ctypes.c_int),
                ("note_thread_where", ctypes.c_void_p)]


class Failure(ctypes.Structure):
    _fields_ = [("kind", ctypes.c_int), ("fmu", ctypes.c_int), ("function", ctypes.c_int),
                ("status", ctypes.c_int), ("terminate", ctypes.c_int), ("reached", ctypes.c_double),
                ("move", ctypes.c_int), ("port", ctypes.c_int), ("k", ctypes.c_longlong),
                ("phase", ctypes.c_int), ("at", ctypes.c_int)]


#: step_loop.c's parts of a communication point, in the order the loop runs them
POINT_TRANSFER, RECORDING, RECORDED_FINITE, STOPPING, STEPPING = range(5)


# ------------------------------------------------------------------------------ build, load
def library_path(cc):
    return compiled.library_path(SOURCE, FLAGS, cc, depends=RELAY)


def build():
    """Compile step_loop.c unless its build for this source, flags and compiler exists;
    returns the library's path. Raises OSError / CalledProcessError when it cannot."""
    return compiled.build(SOURCE, FLAGS, depends=RELAY)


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
    long_array = ctypes.POINTER(ctypes.c_longlong)
    loaded.orchestrate_run_groups.argtypes = [ctypes.POINTER(ctypes.POINTER(System)), ctypes.c_int, ctypes.c_longlong,
                                              ctypes.c_void_p, ctypes.c_longlong, long_array,
                                              ctypes.POINTER(Failure), long_array]
    loaded.orchestrate_run_groups.restype = None
    loaded.orchestrate_relay_start.argtypes = [ctypes.POINTER(System), *[ctypes.c_int] * 6, ctypes.c_longlong]
    loaded.orchestrate_relay_start.restype = ctypes.c_void_p
    loaded.orchestrate_relay_points.argtypes = [ctypes.c_void_p, ctypes.c_longlong, ctypes.c_void_p, ctypes.c_longlong,
                                                ctypes.POINTER(ctypes.c_longlong), ctypes.POINTER(Failure)]
    loaded.orchestrate_relay_points.restype = ctypes.c_longlong
    loaded.orchestrate_relay_stop.argtypes = [ctypes.c_void_p]
    loaded.orchestrate_relay_stop.restype = None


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


def proxy_functions(instance):
    """The Fmu fields from step_begin on of an isolated instance: its proxy's doStep in two
    halves, its gets deferred to the doStep, then its relay functions (master/isolation/proxy.c,
    relay.h); Nones for an FMU in process."""
    if not instance.isolated:
        return (None,) * 9
    dll = instance.fmu.dll
    return tuple(address(getattr(dll, f"orchestrate_proxy_{name}")) for name in (
        "step_begin", "step_end", "get_later", "get_deferred_now",
        "relay_capable", "relay_plan", "relay_begin", "relay_poll", "relay_end"))


def relay_wanted(fmus):
    """Whether the points of ``fmus`` isolated FMUs are relayed by their workers
    (master/isolation/relay.h). ORCHESTRATE_ISOLATION_RELAY: "0" never (the master carries
    every value), "1" always; by default where each worker can have a core, as each spins
    while it waits for the others (more, a fleet's, share the cores better through the
    master, whose waits give way to the workers that compute)."""
    chosen = os.environ.get("ORCHESTRATE_ISOLATION_RELAY", "auto")
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    return chosen == "1" or (chosen != "0" and fmus <= cores)


def array(kind, items):
    return (kind * max(1, len(items)))(*items)


class CompiledLoop:
    """One run's system in step_loop.c's structs.

    point_stages: the CompiledStages moved at every point k > 0; stepping_order:
    [(Instance, inflow CompiledStage or None)] in the order the FMUs step (an inflow is
    moved right before its FMU steps), as the plan's scheme gives them
    (Scheme.point_stages, Scheme.stepping_order); recorded: the Ports of a row.

    threads > 1: where the FMUs fall into groups that no connection joins (fmu_groups), each
    thread runs whole blocks of points for some of the groups (thread_groups), each with a
    System of its own over the same FMUs, ports and row buffer; else, in a stepping order
    without inflows, that many threads step each point, the caller's among them, each a
    fixed slice of the stepping order. Either way the places in ``pinned`` (FMUs that must not
    step beside others) all go to the caller's thread. A paced run is not run by groups: its
    points meet their deadlines one at a time.

    pacing (master.pacing.Pacing, or None): each point waits for its deadline; ``lateness``
    (s, by point) and ``pace`` (overruns, skipped periods) say how it went."""

    def __init__(self, plan, point_stages, stepping_order, recorded, threads=1, pinned=(), pacing=None):
        if not 0 <= plan.steps <= MAX_STEPS:  # step_loop.c counts points in a long long
            raise OrchestrateError(f"{plan.steps} steps: the compiled loop runs 0 .. {MAX_STEPS}")
        self.instances, self.ports, self.moves = [], [], []
        self.step_size = plan.step_size
        self._fmu_index, self._port_index, self._move_number = {}, {}, {}
        for instance, _ in stepping_order:  # the FMUs in stepping order first
            self._fmu(instance)
        self._plan, self._point_stages, self._stepping_order, self._recorded = plan, point_stages, stepping_order, recorded
        self.row_width = 1 + sum(p.size.value for p in recorded)
        self._columns = [1 + sum(p.size.value for p in recorded[:r]) for r in range(len(recorded))]
        self._whole = whole = self._arrays(None)  # every port and move gets its index here
        self._recorded_place = {self._port(p): r for r, p in enumerate(recorded)}

        fmus = [Fmu(address(instance.component), address(instance.c_do_step), instance.prefix == "fmi3",
                    instance.do_step_call, *proxy_functions(instance))
                for instance in self.instances]
        self._owned = {}  # String ports: the kernel's copies of their texts, and the capacities
        c_ports = []
        for p in self.ports:
            if p.value_kind.move == "string":
                self._owned[id(p)] = ((ctypes.c_void_p * max(1, p.size.value))(),
                                      (ctypes.c_size_t * max(1, p.size.value))())
            buffers = self._owned.get(id(p), (None, None))
            c_ports.append(Port(self._fmu(p.instance), address(p.accessor.c_get), address(p.accessor.c_set),
                                p.value_kind.code, address(p.references), address(p.values), p.size.value,
                                *(address(b) if b is not None else None for b in buffers),
                                p.accessor.get_call, p.accessor.set_call))
        self._shared = dict(fmus=array(Fmu, fmus), ports=array(Port, c_ports))
        self.texts = Texts()
        self.system = self._system(whole, self.texts, records_time=True)
        #: the row columns of the recorded String values
        self.text_columns = [column for p, first in zip(recorded, self._columns) if p.value_kind.move == "string"
                             for column in range(first, first + p.size.value)]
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
        self.parallel = None  # "groups" or "points", with threads
        self._groups = None
        isolated = any(instance.isolated for instance, _ in stepping_order)
        # every FMU of the point in a worker and nothing moving between their steps: each doStep
        # sent before any reply is awaited, the workers stepping at once with no thread here
        self.system.steps_at_once = int(threads == 1 and len(stepping_order) > 1 and all(
            inflow is None and instance.isolated for instance, inflow in stepping_order))
        # ... and where they may, the workers run whole blocks, passing each other the values
        # (master/isolation/relay.h): started at the first block, once the FMUs are initialized
        self._relay = None
        self._relay_to_try = bool(self.system.steps_at_once) and pacing is None and relay_wanted(len(self.instances))
        self._relay_failures = (Failure * len(self.instances))()
        if threads > 1:
            pieces = thread_groups(fmu_groups(point_stages, stepping_order), set(pinned), threads)
            # recorded texts share one arena; isolated FMUs' proxies are called from one thread;
            # a paced point waits for its deadline in the caller's thread
            if len(pieces) > 1 and not self.text_columns and not isolated and pacing is None:
                self.start_groups(pieces)
            elif not any(inflow is not None for _, inflow in stepping_order):
                slices = thread_slices(len(stepping_order), set(pinned), threads)
                if len(slices) > 1:
                    self.start_pool(slices, not isolated)

    # -------------------------------------------------------------- the structs
    def _fmu(self, instance):
        if id(instance) not in self._fmu_index:
            self._fmu_index[id(instance)] = len(self.instances)
            self.instances.append(instance)
        return self._fmu_index[id(instance)]

    def _port(self, values_port):
        if id(values_port) not in self._port_index:
            self._port_index[id(values_port)] = len(self.ports)
            self.ports.append(values_port)
            self._fmu(values_port.instance)
        return self._port_index[id(values_port)]

    def _arrays(self, places):
        """The arrays of a System over the FMUs stepping at ``places`` of the stepping order
        (None: every FMU): every point stage (empty where none of its ports is theirs, so
        that a point stage keeps its place), their steps, their recorded ports and columns."""
        chosen = None if places is None else {self._fmu(self._stepping_order[place][0]) for place in places}

        def ours(values_port):
            return chosen is None or self._fmu(values_port.instance) in chosen
        built = _Arrays()

        def stage(compiled):
            """Append the part of one CompiledStage that is ours; its index in ``stages``."""
            reads = [self._port(p) for p in compiled.reads if ours(p)]
            writes = [self._port(p) for p in compiled.writes if ours(p)]
            moves = [(position, move) for position, move in enumerate(compiled.moves) if ours(move[7])]
            built.stages.append(Stage(len(built.reads), len(reads), len(built.writes), len(writes),
                                      len(built.moves), len(moves)))
            built.stage_ports.append((reads, writes))
            built.reads += reads
            built.writes += writes
            for position, move in moves:
                _, i, _, j, a, b, source, target, _ = move
                built.moves.append(Move(self._port(source), i, self._port(target), j, a, b))
                key = (id(compiled), position)
                if key not in self._move_number:
                    self._move_number[key] = len(self.moves)
                    self.moves.append(move)
                built.move_numbers.append(self._move_number[key])
            return len(built.stages) - 1

        built.point = [stage(compiled) for compiled in self._point_stages]
        built.places = list(range(len(self._stepping_order))) if places is None else sorted(places)
        built.steps = [Step(-1 if inflow is None else stage(inflow), self._fmu(instance))
                       for instance, inflow in (self._stepping_order[place] for place in built.places)]
        mine = [(self._port(p), column) for p, column in zip(self._recorded, self._columns) if ours(p)]
        built.recorded = [port for port, _ in mine]
        built.columns = [column for _, column in mine]
        return built

    def _system(self, built, texts, records_time):
        arrays = dict(self._shared, stage_reads=array(ctypes.c_int, built.reads),
                      stage_writes=array(ctypes.c_int, built.writes), moves=array(Move, built.moves),
                      stages=array(Stage, built.stages), point_stages=array(ctypes.c_int, built.point),
                      steps_of_a_point=array(Step, built.steps), recorded_ports=array(ctypes.c_int, built.recorded),
                      recorded_columns=array(ctypes.c_int, built.columns))
        plan = self._plan
        system = System(**arrays, point_stage_count=len(built.point), step_count=len(built.steps),
                        recorded_count=len(built.recorded), start_time=plan.start_time,
                        step_size=plan.step_size, steps=plan.steps,
                        record_every=plan.record_every, row_width=self.row_width,
                        interrupted=ctypes.pointer(interrupt_flag), texts=ctypes.pointer(texts),
                        where=ctypes.pointer(last_words.WHERE), records_time=records_time,
                        note_thread_where=last_words.thread_where_setter())
        built.kept = (arrays, texts, self._owned)  # kept alive: System only points at them
        return system

    # -------------------------------------------------------------- threads
    def start_pool(self, slices, spin=True):
        places = [place for piece in slices for place in piece]
        firsts = [sum(len(piece) for piece in slices[:t]) for t in range(len(slices))]
        self._slices = (array(ctypes.c_int, places), array(ctypes.c_int, firsts),
                        array(ctypes.c_int, [len(piece) for piece in slices]))
        self.system.pool = library().orchestrate_pool_start(ctypes.byref(self.system), len(slices), *self._slices,
                                                            int(spin))
        self.threads = len(slices) if self.system.pool else 1  # no thread to be had: the caller alone
        self.parallel = "points" if self.system.pool else None

    def start_groups(self, pieces):
        self._groups = [self._arrays(places) for places in pieces]
        self._group_systems = [self._system(built, Texts(), records_time=t == 0) for t, built in enumerate(self._groups)]
        # each thread but the caller's notes its FMU calls in a Where of its own
        self._wheres = [last_words.ThreadWhere() for _ in self._groups[1:]]
        for system, own in zip(self._group_systems[1:], self._wheres):
            system.where = ctypes.pointer(own.where)
        count = len(pieces)
        self._group_pointers = (ctypes.POINTER(System) * count)(*(ctypes.pointer(s) for s in self._group_systems))
        # each thread's count of rows in a cache line of its own: it grows as the thread runs
        self._filled = (ctypes.c_longlong * (FILLED_STRIDE * count))()
        self._next = (ctypes.c_longlong * count)()
        self._failures = (Failure * count)()
        self.threads, self.parallel = count, "groups"

    # -------------------------------------------------------------- running
    def run(self, first, rows=BLOCK_ROWS):
        """Run points from ``first`` until ``rows`` rows (at most BLOCK_ROWS) are written, the
        end, or a failure: (the next point, the rows written, the Failure or None)."""
        if self._groups is not None:
            return self._run_groups(first, min(rows, BLOCK_ROWS))
        if self._relay_to_try:
            self._relay_to_try = False
            whole = self._whole
            self._relay = library().orchestrate_relay_start(
                ctypes.byref(self.system), len(self.instances), len(self.ports), len(whole.reads), len(whole.writes),
                len(whole.moves), len(whole.stages), BLOCK_ROWS) or None
        if self._relay is not None:
            return self._run_relay(first, min(rows, BLOCK_ROWS))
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

    def _run_groups(self, first, rows):
        count = len(self._groups)
        library().orchestrate_run_groups(self._group_pointers, count, first, self.rows.ctypes.data, rows,
                                         self._filled, self._failures, self._next)
        failed = [t for t in range(count) if self._failures[t].kind != NO_FAILURE]
        filled = self._filled[::FILLED_STRIDE]
        if not failed:  # independent groups over the same points: the same rows
            self.rows_filled.value = filled[0]
            return self._next[0], self.rows[:filled[0]], None
        # the failure the sequential loop meets first: the groups after it in a point ran on,
        # but no row past it is kept
        t = min(failed, key=self._sequence)
        ctypes.memmove(ctypes.byref(self.failure), ctypes.byref(self._failures[t]), ctypes.sizeof(Failure))
        built = self._groups[t]
        if self.failure.kind == MOVED_VALUE_NOT_FINITE:
            self.failure.move = built.move_numbers[self.failure.move]
        if self.failure.phase == STEPPING:
            self.failure.at = built.places[self.failure.at]
        self.rows_filled.value = min(filled)
        return self._next[t], self.rows[:self.rows_filled.value], self.failure

    @property
    def relayed(self):
        """Whether the workers relay this run's points (until close)."""
        return self._relay is not None

    def _run_relay(self, first, rows):
        after = library().orchestrate_relay_points(self._relay, first, self.rows.ctypes.data, rows,
                                                   ctypes.byref(self.rows_filled), self._relay_failures)
        rows_written = self.rows[:self.rows_filled.value]
        failed = [f for f, failure in enumerate(self._relay_failures) if failure.kind not in (NO_FAILURE, RELAY_STOPPED)]
        if not failed:
            return after, rows_written, None
        # the failure the sequential loop meets first: the workers after it in a point ran on
        # to its point at most, and no row past it is kept
        first_failed = min(failed, key=lambda f: self._sequence_of(self._relay_failures[f], self._whole))
        ctypes.memmove(ctypes.byref(self.failure), ctypes.byref(self._relay_failures[first_failed]),
                       ctypes.sizeof(Failure))
        return self.failure.k, rows_written, self.failure

    def _sequence(self, t):
        """Where the failure of group thread ``t`` is in the sequential loop's order of calls."""
        return self._sequence_of(self._failures[t], self._groups[t])

    def _sequence_of(self, failure, built):
        """Where ``failure`` of a System built as ``built`` is in the sequential loop's order of
        calls: (point, phase, the place of the call in that phase)."""
        if failure.phase == POINT_TRANSFER:
            where = (failure.at, *self._within(failure, built.point[failure.at], built))
        elif failure.phase in (RECORDING, RECORDED_FINITE):
            where = (self._recorded_place.get(failure.port, 0),)
        elif failure.phase == STEPPING:
            inflow = built.steps[failure.at].inflow_stage
            where = (built.places[failure.at],
                     *((1,) if failure.kind == FMI_STATUS and failure.function == DO_STEP
                       else (0, *self._within(failure, inflow, built))))
        else:
            where = ()
        return failure.k, failure.phase, where

    def _within(self, failure, stage, built):
        """The place of a failed call in a stage's order (its gets, its moves, its sets)."""
        reads, writes = built.stage_ports[stage]
        if failure.kind == MOVED_VALUE_NOT_FINITE:
            return 1, built.move_numbers[failure.move]
        if failure.kind == FMI_STATUS and failure.function == SET:
            return 2, writes.index(failure.port) if failure.port in writes else 0
        if failure.kind in (FMI_STATUS, TEXT_REFUSED):
            return 0, reads.index(failure.port) if failure.port in reads else 0
        return 1, 0

    def rows_so_far(self):
        """The rows of the block under way that every thread has written."""
        filled = self.rows_filled.value if self._groups is None else min(self._filled[::FILLED_STRIDE])
        return self.rows[:filled]

    def text(self, cell):
        """The recorded text whose cell (its offset in this block's arena) is ``cell``."""
        return ctypes.string_at(self.texts.arena + int(cell)).decode("utf-8")

    def close(self):
        """Stop the threads; free the kernel's copies of the texts (the String ports point
        nowhere after)."""
        if self.system.pool:
            library().orchestrate_pool_stop(self.system.pool)
            self.system.pool = None
        if self._relay is not None:
            library().orchestrate_relay_stop(self._relay)
            self._relay = None
        library().orchestrate_free_texts(ctypes.byref(self.system), len(self.ports))


class _Arrays:
    """What CompiledLoop._arrays builds for one System, and how its indices map to the whole's."""

    def __init__(self):
        self.stages, self.reads, self.writes, self.moves = [], [], [], []
        self.stage_ports = []    # per stage: (its read ports, its written ports)
        self.move_numbers = []   # per move: its index in CompiledLoop.moves
        self.point, self.places, self.steps, self.recorded, self.columns = [], [], [], [], []
        self.kept = None


def fmu_groups(point_stages, stepping_order):
    """The places of the stepping order in groups that no move joins (a fleet's vehicles): a
    list of lists of places, each in order, the groups by their first place."""
    place_of = {id(instance): place for place, (instance, _) in enumerate(stepping_order)}
    parent = list(range(len(stepping_order)))

    def root(place):
        while parent[place] != place:
            parent[place] = parent[parent[place]]
            place = parent[place]
        return place
    stages = list(point_stages) + [inflow for _, inflow in stepping_order if inflow is not None]
    for stage in stages:
        for move in stage.moves:
            ends = [place_of.get(id(port.instance)) for port in (move[6], move[7])]
            if None not in ends:
                parent[root(ends[0])] = root(ends[1])
    groups = {}
    for place in range(len(stepping_order)):
        groups.setdefault(root(place), []).append(place)
    return sorted(groups.values())


def thread_groups(groups, pinned, threads):
    """The groups (fmu_groups) shared among at most ``threads`` threads, each thread's places
    in order: every group with a place in ``pinned`` goes to the first, the caller's; the
    others, in order, in runs of about as many FMUs each, so that FMUs made one after the
    other (whose memory lies side by side) mostly share a thread, not a cache line between
    two."""
    pieces = [[] for _ in range(max(1, threads))]
    free = []
    for group in groups:
        if pinned.intersection(group):
            pieces[0].extend(group)
        else:
            free.append(group)
    total = len(pieces[0]) + sum(map(len, free))
    thread = 0
    for group in free:
        # the next thread once this one has its share of what is left
        share = (total - sum(map(len, pieces[:thread]))) / (len(pieces) - thread)
        if pieces[thread] and len(pieces[thread]) + len(group) / 2 > share and thread < len(pieces) - 1:
            thread += 1
        pieces[thread].extend(group)
    return [sorted(piece) for piece in pieces if piece] or [[]]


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
