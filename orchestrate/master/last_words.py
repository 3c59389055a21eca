"""A run never ends in silence: when an FMU in the master's process calls exit(), aborts or
crashes, the run's sidecar says "failed" and one line on stderr names the component, the FMI
call and the simulated time, and the process does not exit with status 0.

Nothing of Python can run then (exit() from C skips Python's own exit handlers; after a
crash the interpreter's state cannot be trusted), so everything is prepared in advance and
last_words.c does the rest with async-signal-safe calls only: while a run is ``guarded``,
the loops note which FMU call is under way in ``WHERE`` (an index into the calls named here,
``call_id``), the communication time and the rows the results file holds (a store or two
per call, from Python and from the compiled loop); the failed sidecar and the message are
templates filled in with those (``expect_sidecar``). A signal is raised again afterwards, so
the exit status still shows it; exit() ends the process with status 1.

The rows kept: exit() leaves the interpreter intact (C runs its own exit handlers, not
Python's finalization), so there Python first hands every row it holds to the results file
and closes it (``farewell``). After a crash no Python runs: the rows kept are those the file
holds, whole blocks (results.writers writes whole blocks, so the file never ends inside a
row), and the rows gathered since the last block are lost with the process.

Built with the machine's C compiler at first use, as the compiled loop; without one a run is
not guarded. Process isolation (orchestrate.master.isolation) is the remedy for an FMU that
hangs or corrupts memory long before it crashes, which no handler in the same process can help.
"""

import ctypes
import json
import sys
from contextlib import contextmanager
from pathlib import Path

from .. import compiled
from ..errors import one_line
from ..scratch import remove_live_folders

SOURCE = Path(__file__).resolve().parent / "last_words.c"
FLAGS = ("-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-O2", "-fPIC", "-shared")
#: how the message ends: what would have contained the FMU
REMEDY = "run it isolated (orchestrate run --isolate NAME) to keep such an FMU from ending the run"
#: the fields of a template (last_words.c): "\x01" and a letter
COMPONENT, FUNCTION, TIME, ROWS, WALL_TIME, HOW = (f"\x01{letter}" for letter in "cftrwh")


class Where(ctypes.Structure):
    _fields_ = [("call", ctypes.c_longlong), ("time", ctypes.c_double), ("rows", ctypes.c_longlong)]


#: What the loops note, read by last_words.c's handlers; ``CALL`` and ``NOW`` are views on its
#: fields for the Python loop (a view's store is the cheapest Python has).
WHERE = Where(-1, 0.0, 0)


class ThreadWhere(ctypes.Structure):
    """The Where of one thread of the compiled loop, a cache line from any other's."""
    _fields_ = [("where", Where), ("padding", ctypes.c_char * 104)]


def thread_where_setter():
    """The C function a thread of the compiled loop calls with its own Where
    (orchestrate_last_words_thread_where), or None where the guard cannot be had."""
    library = LIBRARY.get()
    return None if library is None else ctypes.cast(library.orchestrate_last_words_thread_where, ctypes.c_void_p).value
_bytes = memoryview(WHERE).cast("B")
CALL = _bytes[Where.call.offset:Where.call.offset + 8].cast("q")
NOW = _bytes[Where.time.offset:Where.time.offset + 8].cast("d")


FAREWELL = ctypes.CFUNCTYPE(ctypes.c_int)


def declare(loaded):
    loaded.orchestrate_last_words_where.argtypes = [ctypes.POINTER(Where)]
    loaded.orchestrate_last_words_thread_where.argtypes = [ctypes.POINTER(Where)]
    loaded.orchestrate_last_words_calls.argtypes = [ctypes.c_longlong] + [ctypes.POINTER(ctypes.c_char_p)] * 3
    loaded.orchestrate_last_words_templates.argtypes = [ctypes.c_char_p] * 4
    loaded.orchestrate_last_words_farewell.argtypes = [FAREWELL]
    for name in ("where", "thread_where", "calls", "templates", "arm", "disarm", "first_at_exit", "farewell"):
        getattr(loaded, f"orchestrate_last_words_{name}").restype = None
    loaded.orchestrate_last_words_where(ctypes.byref(WHERE))


def build():
    """Compile last_words.c unless its build for this source, flags and compiler exists;
    returns the library's path (as master.kernel.build)."""
    return compiled.build(SOURCE, FLAGS)


LIBRARY = compiled.Library(build, "guard of the run's last words", declare)


class Calls:
    """The (component, FMI function) pairs of the run, numbered, in the C arrays the handlers
    read: the component escaped for JSON, as a line of text, and the function."""

    def __init__(self):
        self.index, self.arrays = {}, []

    def id(self, component, function):
        key = (component, function)
        found = self.index.get(key)
        if found is None:
            found = self.index[key] = len(self.index)
            texts = (json.dumps(component)[1:-1].encode(), one_line(component).encode("utf-8", "backslashreplace"),
                     function.encode("utf-8", "backslashreplace"))
            if found >= len(self.arrays[0] if self.arrays else ()):  # twice the room: amortized O(1)
                grown = [(ctypes.c_char_p * max(64, 2 * found))() for _ in texts]
                for old, new in zip(self.arrays, grown):
                    new[:found] = old[:found]
                self.arrays = grown
            for array, text in zip(self.arrays, texts):
                array[found] = text
            library = LIBRARY.get()
            if library is not None:  # the C side points into these arrays, which keep the texts
                library.orchestrate_last_words_calls(found + 1, *self.arrays)
        return found


_calls = Calls()
_kept = []  # the template bytes the C side points at


def call_id(component, function):
    """The number of ``function`` (an FMI function, as messages name it) of ``component``,
    to store in ``CALL`` (Python loop) or hand to the compiled loop."""
    return _calls.id(component, function)


def note(component, function, time=None):
    """Note a call about to be made (the set-up's calls, which are few)."""
    CALL[0] = call_id(component, function)
    if time is not None:
        NOW[0] = time


def note_rows(rows):
    """The results file now holds ``rows`` rows."""
    WHERE.rows = rows


def _templates(message, sidecar=None, path=None):
    library = LIBRARY.get()
    if library is None:
        return
    scratch = None if path is None else Path(path).with_suffix(".json.tmp")
    encoded = [None if text is None else (text.encode("utf-8", "backslashreplace") if isinstance(text, str)
                                           else bytes(text))
               for text in (message, sidecar, None if path is None else bytes(Path(path)),
                            None if scratch is None else bytes(scratch))]
    library.orchestrate_last_words_templates(*encoded)
    _kept[:] = encoded


def message(rows_kept):
    """The one line on stderr; ``rows_kept``: where the rows are (None: no results file)."""
    kept = f"; {ROWS} rows kept in {rows_kept}, results.json says failed" if rows_kept else ""
    return f"orchestrate: error: {failure_text()}{kept}; {REMEDY}\n"


def failure_text():
    return f"FMU '{COMPONENT}' {HOW} in {FUNCTION} at t = {TIME} s"


#: What ``farewell`` does before closing the writer: hand over the rows the compiled loop holds.
_hand_overs = []
_writer = []


def farewell():
    """An FMU called exit(): every row held goes to the writer, which is closed (the results
    file then holds them all, and says so through ``note_rows``), and the scratch folders are
    removed. Nothing may escape into C."""
    try:
        for hand_over in _hand_overs:
            hand_over()
        for writer in _writer:
            writer.close()
        remove_live_folders()  # Python's own exit handlers, which would, do not run
        sys.stdout.flush()  # what was printed goes before the message
        sys.stderr.flush()
    except BaseException:  # noqa: BLE001 (the rows already in the file are still counted)
        pass
    return 0


_farewell = FAREWELL(farewell)


@contextmanager
def guarded(start_time, writer):
    """Listen for the end of the process while the ``with`` runs (a run's whole simulate,
    whose rows go to ``writer``), with the message alone until ``expect_sidecar`` says where
    the sidecar goes."""
    global _calls
    _calls = Calls()
    CALL[0], NOW[0], WHERE.rows = -1, start_time, 0
    library = LIBRARY.get()
    if library is None:
        yield
        return
    _templates(message(None))
    _writer[:] = [writer]
    library.orchestrate_last_words_farewell(_farewell)
    library.orchestrate_last_words_arm()
    try:
        yield
    finally:
        library.orchestrate_last_words_disarm()
        _templates(None)
        _writer.clear()
        _hand_overs.clear()


def hand_over_at_exit(rows):
    """``rows()`` hands the rows a loop holds to the writer (None: the loop holds none)."""
    _hand_overs[:] = [] if rows is None else [rows]


def fmus_loaded():
    """The FMUs' libraries are loaded: the handler of exit() goes before what they registered."""
    library = LIBRARY.get()
    if library is not None:
        library.orchestrate_last_words_first_at_exit()


def expect_sidecar(path, record, results_file):
    """The run's sidecar goes to ``path``: if an FMU ends the process, it becomes ``record``
    (run_record's dict of the failed run: its "error", "time_reached", "rows" and
    "wall_time_s" are filled in here) and the message names ``results_file``."""
    failed = dict(record, status="failed", error=f"{failure_text()}; {REMEDY}",
                  time_reached=TIME, rows=ROWS, wall_time_s=WALL_TIME)
    text = json.dumps(failed, indent=2, allow_nan=False, default=str) + "\n"
    for field in (TIME, ROWS, WALL_TIME):  # the values that are numbers
        text = text.replace(json.dumps(field), field)
    for field in (COMPONENT, FUNCTION, TIME, HOW):  # inside the error's text
        text = text.replace(json.dumps(field)[1:-1], field)
    _templates(message(results_file), text, path)
