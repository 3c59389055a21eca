"""A component served by another process (``orchestrate serve``, the isolation worker listening
on TCP: orchestrate.master.isolation.remote) and run by a master elsewhere (``--remote``, the
SSD's remote annotation): the plant served over the loopback and the controller here give the
bits of the run in process; a server killed or gone silent mid-run fails the run in one line
naming the component, the address and the time, its rows kept; a token, when the server has
one, is required and a wrong one refused, the server serving the next master; the server binds
the loopback unless told otherwise and serves one master at a time."""

import json
import os
import re
import signal
import subprocess
import sys
import time
import zipfile
from contextlib import contextmanager
from pathlib import Path

import pytest

import orchestrate
from orchestrate import apps
from orchestrate.errors import OrchestrateError
from orchestrate.master import isolation
from orchestrate.master.isolation import remote
from orchestrate.master.isolation.server import serve

pytestmark = pytest.mark.skipif(isolation.unavailable_reason() is not None,
                                reason=str(isolation.unavailable_reason()))


def system_and_plant(name, folder):
    """The shipped AUV system ``name`` and its plant's FMU, as the archive holds it, in ``folder``."""
    ssp = Path(apps.find_system(name))  # built if missing, not run (no FMU loaded here)
    with zipfile.ZipFile(ssp) as archive:
        member = next(name for name in archive.namelist() if name.startswith("resources/AuvPlant"))
        plant = folder / Path(member).name
        plant.write_bytes(archive.read(member))
    return ssp, plant


@pytest.fixture(scope="module")
def system(tmp_path_factory):
    """The native FMI 2.0 AUV system and its plant's FMU."""
    return system_and_plant("auv_sp_native", tmp_path_factory.mktemp("served"))


@contextmanager
def served(fmu, *options):
    """``orchestrate serve`` in a process group of its own: (its address, the process); the
    group killed at the end, whatever happened."""
    server = subprocess.Popen([sys.executable, "-m", "orchestrate", "serve", str(fmu), *options],
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        address = None
        for line in server.stdout:
            if " serving on " in line:
                address = line.split(" serving on ")[1].split()[0]
                break
        assert address, "the server said not where it listens"
        yield address, server
    finally:
        try:
            os.killpg(server.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        server.wait(timeout=10)
        server.stdout.close()


def run_remote(ssp, output, *options):
    return subprocess.run([sys.executable, "-m", "orchestrate", "run", str(ssp), "--no-plot", "--output",
                           str(output), *options], capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("scheme", ["default", "jacobi"])
def test_a_served_plant_and_a_local_controller_give_the_bits_of_the_run_in_process(system, scheme):
    ssp, plant = system
    in_process = orchestrate.run(str(ssp), stop_time=3, algorithm=scheme)
    with served(plant) as (address, _):
        at_a_distance = orchestrate.run(str(ssp), stop_time=3, algorithm=scheme, remote={"plant": address})
    assert at_a_distance.status == in_process.status == "ok", at_a_distance.error
    assert at_a_distance.result.data.tobytes() == in_process.result.data.tobytes()


def test_the_hil_rehearsal_paced_at_100_hz_against_the_served_plant_gives_the_bits_of_the_run_in_process(system):
    """docs/real-time.md's command pair: the controller paced at the wall clock, the plant
    served; its timing statistics recorded. (Pacing is the feature: a second of wall time.)"""
    ssp, plant = system
    in_process = orchestrate.run(str(ssp), stop_time=1)
    with served(plant) as (address, _):
        began = time.monotonic()
        paced = orchestrate.run(str(ssp), stop_time=1, remote={"plant": address}, real_time_factor=1.0)
        took = time.monotonic() - began
    assert paced.status == "ok", paced.error
    assert paced.result.data.tobytes() == in_process.result.data.tobytes()
    timing = paced.statistics["real_time"]
    assert timing["points_paced"] >= 100 and set(timing["lateness_s"]) >= {"p50", "p99", "p99_9", "max"}
    assert 1.0 <= took < 10.0  # the stop time at the wall clock, and a generous margin


@pytest.mark.parametrize("name", ["auv_sp_fmi3", "auv_sp"])
def test_a_served_fmi3_plant_and_a_served_python_plant_give_the_bits_of_the_run_in_process(name, tmp_path):
    """FMI 3.0's calls, and a pythonfmu FMU, whose Python model is in its resources: the
    server gives the FMU its own resources folder, not the master's. The controller runs
    isolated (test_isolation: the bits of the run in process), so that no pythonfmu FMU is
    loaded into this process: one leaves its resources on sys.path, and a later build of a
    Python FMU in the session would import its copy of pythonfmu."""
    ssp, plant = system_and_plant(name, tmp_path)
    isolated = orchestrate.run(str(ssp), stop_time=2, isolate=True)
    with served(plant) as (address, _):
        at_a_distance = orchestrate.run(str(ssp), stop_time=2, remote={"plant": address}, isolate=["controller"])
    assert at_a_distance.status == "ok", at_a_distance.error
    assert at_a_distance.result.data.tobytes() == isolated.result.data.tobytes()


@pytest.mark.parametrize("signal_number, code", [(signal.SIGINT, 0), (signal.SIGTERM, 143)])
def test_ctrl_c_stops_a_server_as_meant_and_sigterm_as_an_interruption(system, signal_number, code):
    """Ctrl-C is how a server is meant to stop (exit 0, "stopped"); SIGTERM ends it as it
    ends any command (143)."""
    _, plant = system
    with served(plant) as (_, server):
        server.send_signal(signal_number)
        assert server.wait(timeout=20) == code
        said = server.stdout.read()
    assert ("orchestrate serve: stopped" in said) == (signal_number == signal.SIGINT), said


def test_the_server_binds_the_loopback_unless_told_otherwise(system):
    _, plant = system
    with served(plant) as (address, _):
        assert address.startswith("127.0.0.1:")
    with pytest.raises(OrchestrateError, match="not the loopback address; serving beyond this machine "
                                               "needs --allow-remote and --token-file"):
        serve(plant, "0.0.0.0:0")
    with pytest.raises(OrchestrateError, match="--allow-remote: a --token-file is required"):
        serve(plant, "0.0.0.0:0", allow_remote=True)


def test_a_killed_server_fails_the_run_in_one_line_naming_the_component_address_and_time(system, tmp_path):
    ssp, plant = system
    with served(plant) as (address, server):
        run = subprocess.Popen([sys.executable, "-m", "orchestrate", "run", str(ssp), "--no-plot", "--output",
                                str(tmp_path / "out"), "--stop-time", "100000", "--remote", f"plant={address}"],
                               stderr=subprocess.PIPE, text=True)
        try:
            for line in server.stdout:  # the run is under way
                if "serving master" in line:
                    break
            time.sleep(0.5)
            os.killpg(server.pid, signal.SIGKILL)
            _, error = run.communicate(timeout=60)
        finally:
            if run.poll() is None:
                run.kill()
                run.wait()
    last = error.strip().splitlines()[-1]
    assert run.returncode == 1
    # the call under way: the doStep, or the get of the outputs after it
    assert re.fullmatch(rf"orchestrate: error: FMU 'plant': (fmi2\w+) returned fmi2Fatal at t = [0-9.]+ s: "
                        rf"remote FMU 'plant' at {re.escape(address)}: the connection closed in \1 "
                        rf"\(the server or its FMU ended, or the network failed\)", last), last
    sidecar = json.loads((tmp_path / "out" / "results.json").read_text())
    assert sidecar["status"] == "failed"
    rows = (tmp_path / "out" / "results.csv").read_text().count("\n") - 1
    assert rows == sidecar["rows"] > 1


def test_a_silent_server_fails_the_run_after_the_call_timeout(system, tmp_path):
    ssp, plant = system
    with served(plant) as (address, server):
        run = subprocess.Popen([sys.executable, "-m", "orchestrate", "run", str(ssp), "--no-plot", "--output",
                                str(tmp_path / "out"), "--stop-time", "100000", "--remote", f"plant={address}",
                                "--call-timeout", "1"], stderr=subprocess.PIPE, text=True)
        try:
            for line in server.stdout:
                if "serving master" in line:
                    break
            time.sleep(0.5)
            os.killpg(server.pid, signal.SIGSTOP)  # alive, its connection open, answering nothing
            _, error = run.communicate(timeout=60)
        finally:
            if run.poll() is None:
                run.kill()
                run.wait()
            os.killpg(server.pid, signal.SIGCONT)
    assert run.returncode == 1
    assert re.fullmatch(rf"orchestrate: error: FMU 'plant': (fmi2\w+) returned fmi2Fatal at t = [0-9.]+ s: "
                        rf"remote FMU 'plant' at {re.escape(address)}: no answer within the call timeout "
                        rf"of 1 s in \1", error.strip().splitlines()[-1])
    assert json.loads((tmp_path / "out" / "results.json").read_text())["status"] == "failed"


def test_a_client_without_the_token_or_with_a_wrong_one_is_refused_and_the_server_serves_the_next(system,
                                                                                                  tmp_path):
    ssp, plant = system
    secret, wrong = tmp_path / "secret", tmp_path / "wrong"
    secret.write_text("correct horse battery staple\n")
    wrong.write_text("correct horse battery stapler\n")
    with served(plant, "--token-file", str(secret)) as (address, _):
        without = run_remote(ssp, tmp_path / "a", "--stop-time", "1", "--remote", f"plant={address}")
        assert without.returncode == 1
        assert without.stderr.strip().splitlines()[-1] == (
            f"orchestrate: error: remote component 'plant' at {address}: refused by the server: this server "
            f"requires a token (--remote-token-file)")
        mistaken = run_remote(ssp, tmp_path / "b", "--stop-time", "1", "--remote", f"plant={address}",
                              "--remote-token-file", str(wrong))
        assert mistaken.stderr.strip().splitlines()[-1].endswith("refused by the server: wrong token")
        assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()
        right = orchestrate.run(str(ssp), stop_time=1, remote={"plant": address}, remote_token_file=secret)
    assert right.status == "ok", right.error


def test_a_second_master_is_refused_while_one_is_served_and_served_once_the_first_vanishes(system):
    ssp, plant = system
    with served(plant) as (address, server):
        first, _ = remote.hello("plant", remote.Remote(address), remote.SERVE)  # a master that says no more
        try:
            with pytest.raises(OrchestrateError, match=f"remote component 'plant' at {address}: refused by the "
                                                       f"server: busy: this server serves another master"):
                orchestrate.run(str(ssp), stop_time=1, remote={"plant": address})
        finally:
            first.close()  # gone without freeing its instance
        for line in server.stdout:
            if "is gone; listening again" in line:
                break
        after = orchestrate.run(str(ssp), stop_time=1, remote={"plant": address})
    assert after.status == "ok", after.error


def test_the_ssd_remote_annotation_names_the_address_in_place_of_the_archive(system, tmp_path):
    """An SSP whose plant is an annotation with an address and no archive: planned from the
    modelDescription.xml the server sends, run with the bits of the run in process."""
    ssp, plant = system
    with served(plant) as (address, _):
        annotated = tmp_path / "annotated.ssp"
        with zipfile.ZipFile(ssp) as original, zipfile.ZipFile(annotated, "w") as copy:
            for item in original.infolist():
                if item.filename.startswith("resources/AuvPlant"):
                    continue  # the plant is served, not carried
                data = original.read(item)
                if item.filename == "SystemStructure.ssd":
                    text = data.decode()
                    end = text.index("</ssd:Component>", text.index('<ssd:Component name="plant"'))
                    text = (text[:end] + '<ssd:Annotations><ssc:Annotation type="org.auv-cosim.remote">'
                            f'<Remote address="{address}"/></ssc:Annotation></ssd:Annotations>' + text[end:])
                    data = text.encode()
                copy.writestr(item, data)
        at_a_distance = orchestrate.run(str(annotated), stop_time=2)
    in_process = orchestrate.run(str(ssp), stop_time=2)
    assert at_a_distance.status == "ok", at_a_distance.error
    assert at_a_distance.result.data.tobytes() == in_process.result.data.tobytes()


def test_a_server_of_another_fmu_than_the_archive_is_refused_when_planning(system, tmp_path):
    ssp, _ = system
    with zipfile.ZipFile(ssp) as archive:
        member = next(name for name in archive.namelist() if name.startswith("resources/SpController"))
        other = tmp_path / Path(member).name
        other.write_bytes(archive.read(member))
    with served(other) as (address, _):
        with pytest.raises(OrchestrateError, match=f"remote component 'plant' at {address}: the server serves "
                                                   f"another FMU than the SSP's"):
            orchestrate.run(str(ssp), stop_time=1, remote={"plant": address})


def test_an_unknown_remote_component_and_a_malformed_address_are_refused_in_one_line(system):
    ssp, _ = system
    with pytest.raises(OrchestrateError, match="--remote: no component named 'plnt'"):
        orchestrate.run(str(ssp), stop_time=1, remote={"plnt": "127.0.0.1:1"})
    with pytest.raises(OrchestrateError, match="is not HOST:PORT"):
        orchestrate.run(str(ssp), stop_time=1, remote={"plant": "localhost"})


def test_allow_remote_with_a_token_listens_beyond_the_loopback(system, tmp_path):
    ssp, plant = system
    secret = tmp_path / "secret"
    secret.write_text("  a secret with spaces around it \n")
    with served(plant, "--listen", "0.0.0.0:0", "--allow-remote", "--token-file", str(secret)) as (address, _):
        assert address.startswith("0.0.0.0:")
        port = address.rpartition(":")[2]
        reached = orchestrate.run(str(ssp), stop_time=1, remote={"plant": f"127.0.0.1:{port}"},
                                  remote_token_file=secret)
    assert reached.status == "ok", reached.error
