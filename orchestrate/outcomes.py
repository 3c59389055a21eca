"""How a run ended: its status, and for a run a model stopped at the edge of its region of
validity, where (component, variable, value, bound, time).

- ``ok``: the run reached its stop time.
- ``left_region``: after the start, an FMU refused to go on because a value left the region
  in which its model holds (a control law's validity bound, say), as the system's
  application recognizes from the FMU's own message (``Application.region_exit``). A finding
  about the system: the model was asked outside its assumptions, nothing blew up.
- ``diverged``: after the start, an FMU refused to go on (discard or error) for any other
  reason, or a value became NaN or infinite: the trajectory reached values the models or
  the numerics cannot take.
- ``failed``: the run could not start (instantiation, a refused parameter, initialization),
  an FMU returned fatal, or anything else broke.
- ``interrupted``: SIGINT or SIGTERM ended the run at a communication point
  (orchestrate.interrupts); the rows up to it are kept. (A sweep's runs are never this: its
  workers are not signalled one by one.)
- ``terminated``: an FMU asked to terminate (FMI 2.0 fmi2Discard with fmi2Terminated, FMI
  3.0 terminateSimulation; orchestrate.fmi.termination says what counts), which the standard
  allows: the run ended cleanly at the communication point that FMU's step started from, the
  rows up to it kept, every FMU terminated. Which FMU and when: the request
  (``TerminateRequested``: component, step_from, reached, ended).

The rule is generic: which messages mean "left the region" is the application's to say.
"""

from dataclasses import asdict, dataclass

from . import apps

STATUSES = ("ok", "left_region", "diverged", "failed", "interrupted", "terminated")
#: Causes of master.FmuFailed that, once the run has left its start time, are a result about
#: the trajectory (left_region or diverged) rather than a run that could not be made.
DIVERGENCE_CAUSES = ("discard", "error", "non-finite")


@dataclass(frozen=True)
class RegionExit:
    """Where a run left its model's region of validity: ``component``.``variable`` had
    ``value`` at ``time`` (s), outside ``bound`` (the model's own statement of it)."""
    component: str
    variable: str
    value: float
    bound: str
    time: float

    def describe(self):
        return (f"{self.component}.{self.variable} = {self.value:.6g} is outside {self.bound} "
                f"at t = {self.time:g} s")

    def record(self):
        """As plain data, for results.json and a sweep's row."""
        return asdict(self)


def failure_outcome(failure, start_time, models):
    """(status, RegionExit or None) of a run that ``failure`` (master.FmuFailed) stopped;
    ``models``: {component: model identifier} of the system, to find its application."""
    started = failure.time is not None and failure.time > start_time
    if failure.cause not in DIVERGENCE_CAUSES or not started:
        return "failed", None
    region = region_exit(failure, models)
    return ("left_region", region) if region is not None else ("diverged", None)


def region_exit(failure, models):
    """The RegionExit the system's application reads in the failing FMU's message, or None."""
    if failure.component is None or not failure.fmu_message:
        return None
    application = apps.application_for(models)
    if application is None:
        return None
    found = application.region_exit(models.get(failure.component), failure.fmu_message)
    if found is None:
        return None
    variable, value, bound = found
    return RegionExit(failure.component, variable, float(value), bound, failure.time)
