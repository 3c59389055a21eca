"""SIGINT and SIGTERM: a run ends "interrupted", its rows kept, and no FMU is blamed.

A Python FMU (pythonfmu) runs in this very interpreter, so an exception raised by a signal
handler while the FMU's code runs is raised inside the FMU, which pythonfmu turns into
fmi2Fatal ("FMU 'plant': fmi2DoStep returned fmi2Fatal ... KeyboardInterrupt"), and the FMU
is left half-way through its call. So while FMUs run (``deferred``), the two signals only
set a flag; the master looks at it between communication points (the compiled kernel reads
``flag`` itself) and stops there with ``Interrupted``, which carries the signal and the time
reached. Outside ``deferred`` the command line turns SIGTERM, like Python does SIGINT, into
an exception (``raise_on_signals``), so ``with`` blocks (scratch folders) still clean up.

Exit codes: 128 + the signal number, 130 for SIGINT and 143 for SIGTERM, as shells report a
process the signal killed.
"""

import ctypes
import signal
import threading
from contextlib import contextmanager

from .errors import OrchestrateError

SIGNALS = (signal.SIGINT, signal.SIGTERM)
#: 1 once a signal has arrived inside ``deferred``; the kernel's System points at it.
flag = ctypes.c_int(0)
_received = []
_depth = []  # one entry while a ``deferred`` is active


class Interrupted(OrchestrateError):
    """A run (or a command) ended by SIGINT or SIGTERM; ``time``: the point reached;
    ``during``: what it stopped, if not the co-simulation ("drawing the figures")."""

    def __init__(self, signal_number, time=None, during=None):
        name = signal.Signals(signal_number).name
        super().__init__(f"interrupted by {name}" + ("" if time is None else f" at t = {time:g} s")
                         + ("" if during is None else f" while {during}"))
        self.signal_number = signal_number
        self.time = time

    @property
    def exit_code(self):
        return 128 + self.signal_number


def pending():
    """The signal that arrived inside ``deferred``, or None."""
    return _received[0] if flag.value else None


def check(time):
    """Raise Interrupted at ``time`` if a signal has arrived."""
    if flag.value:
        raise Interrupted(_received[0], time)


def _note(signal_number, _frame):
    if not flag.value:
        _received[:] = [signal_number]
    flag.value = 1


@contextmanager
def deferred():
    """Within: SIGINT and SIGTERM only set ``flag`` (see the module docstring). Signals are
    delivered to the main thread only, so elsewhere (a sweep worker's thread) this changes
    nothing. The previous handlers are back afterwards; a signal that arrived and was not
    acted on is raised as Interrupted then, unless another exception is under way. Within
    another ``deferred`` this one changes nothing: the outer one keeps the signals from the
    run's end to its figures, say."""
    if threading.current_thread() is not threading.main_thread() or _depth:
        yield  # elsewhere nothing changes; inside another ``deferred``, that one acts
        return
    previous = {number: signal.getsignal(number) for number in SIGNALS}
    flag.value = 0
    _depth.append(True)
    for number in SIGNALS:
        signal.signal(number, _note)
    try:
        yield
    finally:
        _depth.pop()
        for number, handler in previous.items():
            signal.signal(number, handler)
    received = pending()
    flag.value = 0
    if received is not None:
        raise Interrupted(received)


def acknowledge():
    """Forget a signal that has been acted on (the run it ended reported it, or the command
    that caught its exception ended as it should)."""
    flag.value = 0
    _raised.clear()


#: The signals raise_on_signals turned into exceptions since its block began: an exception
#: raised where Python ignores it (an object's __del__, a callback) does not end the block,
#: so the block's end raises it again.
_raised = []


def _raise_sigterm(signal_number, _frame):
    _raised.append(signal_number)
    raise Interrupted(signal_number)


def _raise_sigint(signal_number, frame):
    _raised.append(signal_number)
    signal.default_int_handler(signal_number, frame)


@contextmanager
def raise_on_signals():
    """Within (in the main thread): SIGTERM raises Interrupted, as SIGINT raises
    KeyboardInterrupt, instead of ending the process without any cleanup; and a signal whose
    exception was swallowed where Python ignores exceptions (a dask Future's __del__, say)
    is raised as Interrupted when the block ends, so the command still ends interrupted."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {signal.SIGTERM: signal.signal(signal.SIGTERM, _raise_sigterm)}
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:  # not where it is ignored (nohup)
        previous[signal.SIGINT] = signal.signal(signal.SIGINT, _raise_sigint)
    _raised.clear()
    try:
        yield
    except BaseException:
        _raised.clear()  # the exception left the block: it is acted on there
        raise
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)
    if _raised:
        number = _raised[0]
        _raised.clear()
        raise Interrupted(number)
