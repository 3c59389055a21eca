"""Terminate requests: when a doStep asks the master to end the simulation, one rule for the
master (orchestrate.master) and the compliance checks (orchestrate.check.driver).

The standards: FMI 2.0.3 §4.2.3, fmi2DoStep returns fmi2Discard and
fmi2GetBooleanStatus(fmi2Terminated) answers fmi2True (the slave wants the simulation to
end); FMI 3.0 'Co-Simulation', fmi3DoStep sets terminateSimulation (the importer is to call
fmi3Terminate). Either is legal: the run ends at the communication point the step started
from, and every FMU is terminated as at a normal end.

One thing is not what it seems: a pythonfmu 0.7 FMU answers fmi2Terminated true after *any*
discarded step, a refused one too. So a discard is a terminate request only if the FMU
logged no refusal (a message of status discard or worse) since it began stepping: an FMU that
explains a refusal is refusing, not asking to stop. (An FMU that only says "terminated" is
taken at its word.)
"""

import ctypes

#: fmi2StatusKind values (fmi2FunctionTypes.h)
FMI2_LAST_SUCCESSFUL_TIME, FMI2_TERMINATED = 2, 3
#: fmi2Discard / fmi3Discard; fmi2Warning
DISCARD, WARNING = 2, 1


class TerminateRequested(Exception):
    """An FMU asked to terminate in the step from ``time`` by ``step_size`` (``reached``: the
    time it says it got to, None if it does not say); ``component``: its instance's name, or
    None where only one FMU is driven; ``ended``: the communication point the run ended at
    (``time``, unless the master says otherwise: the adaptive loop ends at its last accepted
    point, which a half step may lie after)."""

    def __init__(self, time, step_size, reached=None, component=None):
        who = "the FMU" if component is None else f"FMU '{component}'"
        super().__init__(f"{who} asked to terminate in the step from t = {time!r} s by {step_size!r} s"
                         + (f" (at t = {reached!r} s)" if reached is not None else ""))
        self.time, self.step_size, self.reached, self.component = time, step_size, reached, component
        self.ended = time

    def describe(self):
        """One line for a summary: which FMU, where, and where the run ended."""
        who = "the FMU" if self.component is None else f"FMU '{self.component}'"
        at = f" (it reached t = {self.reached:g} s)" if self.reached is not None else ""
        return (f"{who} asked to terminate in the step from t = {self.time:g} s{at}; "
                f"the run ended at t = {self.ended:g} s")

    def record(self):
        """As plain data, for results.json."""
        return {"component": self.component, "step_from": self.time, "step_size": self.step_size,
                "reached": self.reached, "ended": self.ended}


def refusal_logged(messages, since=0):
    """Whether ``messages`` ([(status, text)], orchestrate.fmi.log) from index ``since`` on hold
    one of status discard or worse: the FMU explained a refusal."""
    return any(status >= DISCARD for status, _ in messages[since:])


def is_terminate_request(status, asks, messages, since=0):
    """Whether a doStep that returned ``status`` asked to terminate: it says so (``asks``:
    FMI 3.0 terminateSimulation, FMI 2.0 fmi2Terminated after a discard) with status ok or
    warning (FMI 3.0) or discard, and for a discard the FMU logged no refusal since ``since``
    (see the module docstring). Error and fatal are failures whatever the flag says."""
    if not asks:
        return False
    if status <= WARNING:
        return True
    return status == DISCARD and not refusal_logged(messages, since)


def fmi2_discard_asks_to_terminate(dll, component, messages, since=0):
    """Whether an FMI 2.0 doStep's fmi2Discard is a terminate request: the FMU logged no
    refusal since ``since`` and answers fmi2Terminated true. It is asked only then, so that
    nothing it logs for that call stands in for the reason of a refusal."""
    return not refusal_logged(messages, since) and fmi2_terminated(dll, component)


def fmi2_terminated(dll, component):
    """fmi2GetBooleanStatus(fmi2Terminated) of an FMI 2.0 instance: True only if it answers
    fmi2True with status ok (an FMU may not support the call)."""
    value = ctypes.c_int(0)
    status = dll.fmi2GetBooleanStatus(ctypes.c_void_p(component), FMI2_TERMINATED, ctypes.byref(value))
    return status <= WARNING and bool(value.value)


def fmi2_last_successful_time(dll, component):
    """fmi2GetRealStatus(fmi2LastSuccessfulTime), or None when the FMU does not say."""
    value = ctypes.c_double()
    status = dll.fmi2GetRealStatus(ctypes.c_void_p(component), FMI2_LAST_SUCCESSFUL_TIME, ctypes.byref(value))
    return value.value if status <= WARNING else None
