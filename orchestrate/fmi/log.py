"""The FMUs' log messages, kept per instance and shown as they come.

FMI 2.0 FMUs share one logger because fmpy's native proxy, which formats their printf-style
messages, forwards to a single Python function per process; FMI 3.0 messages carry no
instance name, so each FMI 3.0 instance gets a logger of its own. Either way every warning
and error lands in ``LOGS[instance name]``, so the master can end its one-line error with the
FMU's own explanation, and a test can ask what an instance said.
"""

import sys
from ctypes import byref

import fmpy
from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
from fmpy.logging import addLoggerProxy

STATUS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
#: Every warning and error of every FMU instance, by instance name: [(status, text)].
LOGS = {}
#: Print what an FMU logs to stderr as it comes (the master's error line follows it).
SHOW = {"enabled": True}
_callbacks = None


#: The category of what the isolation proxy (orchestrate/master/isolation/proxy.c) says of a
#: worker it lost: kept, not shown, as the master's error line says it.
ISOLATION_CATEGORY = "orchestrate.isolation"


def keep_and_show(name, status, message, category=None):
    """Keep warnings and worse, and print them to stderr, so that an FMU's explanation
    precedes the master's error line (the isolation proxy's own message is not printed)."""
    if status < 1:
        return
    text = message.decode("utf-8", "replace") if isinstance(message, bytes) else str(message)
    LOGS.setdefault(name, []).append((status, text))
    if SHOW["enabled"] and category not in (ISOLATION_CATEGORY, ISOLATION_CATEGORY.encode()):
        label = STATUS[status] if status < len(STATUS) else status
        print(f"[{name}] {label}: {text}", file=sys.stderr, flush=True)


def fmi2_logger(environment, instance_name, status, category, message):
    keep_and_show(instance_name.decode("utf-8", "replace") if instance_name else "?", status, message, category)


def fmi3_logger(name):
    """A logger for one FMI 3.0 instance (its messages carry no instance name)."""
    return lambda environment, status, category, message: keep_and_show(name, status, message, category)


def shared_callbacks():
    """The FMI 2.0 callback functions, made once per process (see the module docstring)."""
    global _callbacks
    if _callbacks is None:
        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(fmi2_logger)
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)
        addLoggerProxy(byref(callbacks))
        _callbacks = callbacks
    return _callbacks


def instantiate_logged(fmu, name, fmi3, logging_on=True):
    """``fmu.instantiate`` (fmpy's, of an FMI 2.0 or 3.0 instance named ``name``, either
    interface) with its warnings and errors kept in ``LOGS[name]``, a new list from here on
    (the instance's, returned; kept before the instantiate may raise, so that the caller can
    read why) and shown; raises as fmpy does when the FMU gives no instance."""
    kept = LOGS[name] = []
    if fmi3:
        fmu.instantiate(loggingOn=logging_on, logMessage=fmi3_logger(name))  # fmpy keeps the callback alive
    else:
        fmu.instantiate(callbacks=shared_callbacks(), loggingOn=logging_on)
    return kept


def last_error(name=None, least=2):
    """The last message of status ``least`` (discard) or worse an instance logged (of any
    instance if ``name`` is None), on one line and at most 300 characters; None if none."""
    names = [name] if name else list(LOGS)
    # from the end: an FMU that logged an error at each of 10^5 calls is asked after each
    last = next((text for n in reversed(names) for level, text in reversed(LOGS.get(n, [])) if level >= least),
                None)
    return None if last is None else " ".join(last.split())[:300]
