"""The server's end of a served FMU: ``orchestrate serve`` extracts the FMU and starts the
isolation worker in its listen mode (listen.h) on its binary; the master's end is remote.py."""

import subprocess
from pathlib import Path
from urllib.parse import quote

from ...errors import OrchestrateError
from ...extraction import extract_archive
from ...scratch import scratch_folder
from ...fmi.platforms import missing_binary
from ..plan import read_fmu
from . import build_worker, real_binary, unavailable_reason
from .remote import is_loopback, parsed_address, read_token


def serve(fmu_path, listen="127.0.0.1:0", allow_remote=False, token_file=None, once=False, out=None):
    """Serve the FMU at ``fmu_path`` on ``listen`` ("HOST:PORT"; port 0: any free one, the
    address printed) until interrupted: the isolation worker in its listen mode, one master
    at a time, a fresh FMU instance for each. An address other than the loopback needs
    ``allow_remote`` and a ``token_file``; a token file on the loopback is required of
    clients too; ``once``: end when the first master served has gone. Returns the worker's
    exit status."""
    host, _ = parsed_address(listen, "--listen")
    if not is_loopback(host) and not allow_remote:
        raise OrchestrateError(f"--listen {listen}: not the loopback address; serving beyond this machine "
                               f"needs --allow-remote and --token-file (a shared secret the masters present)")
    if not is_loopback(host) and not token_file:
        raise OrchestrateError(f"--listen {listen} --allow-remote: a --token-file is required (a shared secret "
                               f"the masters present with --remote-token-file)")
    if token_file:
        read_token(token_file, "--token-file")
    model_description, _, _, members = read_fmu(fmu_path, f"{fmu_path}")
    if model_description.coSimulation is None:
        raise OrchestrateError(f"{fmu_path}: the FMU does not support co-simulation, which orchestrate serve serves")
    missing = missing_binary(members, model_description.coSimulation.modelIdentifier, model_description.fmiVersion)
    if missing:
        raise OrchestrateError(f"{fmu_path}: {missing}; orchestrate serve serves an FMU with a binary for this "
                               f"machine")
    why = unavailable_reason()
    if why:
        raise OrchestrateError(f"{fmu_path} cannot be served: {why}")
    with scratch_folder("serve") as scratch:
        folder = extract_archive(fmu_path, Path(scratch) / "fmu", kind="FMU", label=str(fmu_path))
        resources = (Path(folder) / "resources").resolve()
        resources.mkdir(exist_ok=True)
        class Served:  # what real_binary reads of a component
            fmi_version = model_description.fmiVersion
            model_identifier = model_description.coSimulation.modelIdentifier
        command = [str(build_worker()), "--listen", listen, "--description", str(Path(folder) / "modelDescription.xml"),
                   "--resources-uri", "file://" + quote(str(resources)) + "/",
                   "--resources-path", str(resources) + "/"]
        if token_file:
            command += ["--token-file", str(Path(token_file).resolve())]
        if once:
            command.append("--once")
        command.append(str(real_binary(Served, folder)))
        worker = subprocess.Popen(command, stdout=out, stderr=subprocess.STDOUT if out else None)
        try:
            return worker.wait()
        except BaseException:
            worker.terminate()
            worker.wait()
            raise
