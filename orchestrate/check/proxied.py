"""The checks of an FMU made through the master's isolation worker (orchestrate.master.isolation):
``orchestrate check --isolate``, and every FMU whose only binary is Windows' (under Wine).

A check's process then opens a proxy folder in place of the extracted FMU (the isolation proxy
as its binary, the FMU's own resources), so every check runs unchanged while its FMI calls go
to a worker process that loads the real binary: the check's process never loads it. A crash,
exit() or abort() in the FMU ends that worker only, and a call that exceeds the call timeout
is killed; the proxy returns Fatal after a message naming the instance, the FMI call, the
signal or exit status and the worker's last output line, which the check's finding quotes (the
worker's log is a scratch file, gone after the check: the message does not point at it). The
proxy forwards each call as it comes (``Isolation.batched`` False): a check judges every call's
own status and values.

What the proxy does not forward is not checked this way: the Model Exchange checks of an FMU
whose two interfaces have binaries of their own skip (the proxy folder stands for one), the
Binary variables (fmi3GetBinary) are not read, and the binary's exports are those the worker
finds when it loads the binary (``missing_exports``). Each instance has a worker of its own,
so the check of two instances in one process skips too (``NOT_CHECKED_ISOLATED``).
"""

import signal
import subprocess
import tempfile
from dataclasses import dataclass, replace
from pathlib import Path

from ..errors import OrchestrateError
from ..fmi.platforms import missing_binary
from ..master import isolation
from .declare import Finding

#: Why a Model Exchange check skips an FMU checked through the proxy (interfaces_differ).
MODEL_EXCHANGE_NOT_FORWARDED = "not run isolated: the FMU's Model Exchange binary is not its co-simulation one, " \
                               "and the worker loads the latter"
#: The checks that cannot be made through the proxy but for Model Exchange's, and why they skip.
NOT_CHECKED_ISOLATED = {
    "two instances": "not run isolated: each instance has a worker process of its own, so two instances in one "
                     "process cannot be checked",
}
#: The variable types whose getters the proxy does not forward (fmi3GetBinary).
NOT_FORWARDED_TYPES = ("Binary",)


@dataclass(frozen=True)
class CheckedFmu:
    """The FMU as orchestrate.master.isolation reads a component: the name of the instance
    its worker serves, its FMI version, model identifier and model description, whether its
    only binary is Windows'."""
    name: str
    fmi_version: str
    model_identifier: str
    model_description: object
    windows_only: bool = False
    remote: object = None


@dataclass(frozen=True)
class Proxied:
    """An FMU whose checks go through the proxy: its extracted folder, what isolation is
    told of it, how (the call timeout, the proxy's batching) and the scratch folder of the
    workers' logs."""
    real: str
    fmu: CheckedFmu
    isolation: isolation.Isolation
    logs: Path


#: In a check's process: the proxy folder it opens -> the Proxied FMU behind it.
FOLDERS = {}


def how_checked(unzip_dir, md, isolate, time_limit):
    """(the settings a check's process needs to go through the proxy, as JSON-able data, or
    None: the checks load the binary themselves; why the binary cannot be used here, or None)
    for the FMU extracted in ``unzip_dir``: through the proxy where ``isolate`` asks or where
    its only binary is Windows' (run under Wine, as ``orchestrate run`` does, or refused with
    run's one line where Wine cannot be had)."""
    if isolate:
        why = isolation.unavailable_reason()
        if why:
            raise OrchestrateError(f"--isolate: the FMUs cannot be checked isolated here: {why}")
    kind = md.coSimulation or md.modelExchange
    version = "3.0" if md.fmiVersion.startswith("3") else "2.0"
    binaries = Path(unzip_dir) / "binaries"
    members = [path.relative_to(unzip_dir).as_posix() for path in binaries.rglob("*") if path.is_file()] \
        if binaries.is_dir() else []
    missing = missing_binary(members, kind.modelIdentifier, version)
    windows_only = bool(missing) and md.coSimulation is not None and \
        isolation.windows_binary(members, kind.modelIdentifier, version) is not None
    if windows_only:
        why_not = isolation.windows_unavailable()
        if why_not:
            return None, isolation.without_wine(missing, why_not)
    elif not isolate:
        return None, None
    return {"call_timeout": call_timeout(time_limit), "windows_only": windows_only}, None


def interfaces_differ(md):
    """Whether the FMU's co-simulation and Model Exchange interfaces name binaries of their
    own: the proxy folder (proxy_folder) holds the first's, so the Model Exchange checks
    cannot go through it."""
    return md.coSimulation is not None and md.modelExchange is not None and \
        md.coSimulation.modelIdentifier != md.modelExchange.modelIdentifier


def call_timeout(time_limit):
    """The limit of one FMI call of a check through the proxy: the master's default, and at
    most half the check's time limit, so that a call that hangs is the worker's finding,
    naming the call, before the check's own limit ends the check."""
    return min(isolation.DEFAULT_CALL_TIMEOUT, time_limit / 2)


def proxy_folder(unzip_dir, md, settings, scratch):
    """The folder this check's process opens in place of the extracted FMU ``unzip_dir``
    (``settings``: how_checked's), made in ``scratch`` with the workers' logs."""
    kind = md.coSimulation or md.modelExchange
    fmu = CheckedFmu("", "3.0" if md.fmiVersion.startswith("3") else "2.0", kind.modelIdentifier, md,
                     settings["windows_only"])
    Path(scratch).mkdir(parents=True, exist_ok=True)
    folder = isolation.proxy_directory(fmu, unzip_dir, tempfile.mkdtemp(prefix="proxy-", dir=scratch))
    FOLDERS[folder] = Proxied(str(unzip_dir), fmu, isolation.Isolation(
        frozenset(), settings["call_timeout"], batched=False), Path(scratch) / "logs")
    return folder


def behind(unzip_dir):
    """The Proxied FMU behind the folder a check was given, or None (the FMU itself)."""
    return FOLDERS.get(str(unzip_dir))


def prepare_instance(slave, instance_name):
    """Before fmpy's ``slave`` instantiates: if it opened a proxy folder, tell the proxy which
    worker serves the instance ``instance_name`` (its log named after it)."""
    fmu = behind(slave.unzipDirectory)
    if fmu is not None:
        isolation.prepare(slave.dll, replace(fmu.fmu, name=instance_name), fmu.real, fmu.isolation, fmu.logs)


def not_forwarded_types(unzip_dir):
    """The variable types a check given ``unzip_dir`` cannot read: those whose getter the
    proxy does not forward, if it is a proxy folder; none otherwise."""
    return NOT_FORWARDED_TYPES if behind(unzip_dir) is not None else ()


def real_binary(fmu):
    """The binary of the Proxied FMU ``fmu`` that its workers load."""
    return isolation.real_binary(fmu.fmu, fmu.real)


def missing_exports(fmu, names):
    """Which of ``names`` the binary of the Proxied FMU ``fmu`` does not export, as a worker
    finds loading it; a Finding if it cannot load it."""
    binary = real_binary(fmu)
    completed = subprocess.run(isolation.worker_command(fmu.fmu, fmu.real, exports=names),
                               stdin=subprocess.DEVNULL, capture_output=True, text=True, errors="replace")
    said = " ".join(completed.stderr.split())[-300:]
    if completed.returncode == isolation.UNLOADABLE:
        raise Finding(f"{binary.name} cannot be loaded: {said.split(': ', 1)[-1] if said else 'no reason given'}")
    if completed.returncode < 0:
        raise Finding(f"{binary.name} cannot be loaded: the worker process loading it was killed by "
                      f"{signal_name(-completed.returncode)}")
    if completed.returncode != 0:
        raise Finding(f"{binary.name} cannot be loaded: the worker process loading it ended with exit status "
                      f"{completed.returncode}" + (f": {said}" if said else ""))
    return completed.stdout.split()


def signal_name(number):
    try:
        return signal.Signals(number).name
    except ValueError:
        return f"signal {number}"
