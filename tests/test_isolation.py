"""FMUs in worker processes of their own (orchestrate.master.isolation, docs/guarantees.md):
an isolated FMU that calls exit(), aborts, crashes or spins past the call timeout fails the
run in one line naming the component, the FMI call, the simulated time and the exit status
or signal, results.json says "failed" with every row recorded before, the worker's output is
kept beside the results, and no worker is left running; an isolated run gives the same bits as
one in process, in every coupling scheme.

The hostile FMUs are tests/fmus/c/Hostile.c (FMI 2.0) and Hostile3.c (FMI 3.0), as in
test_hostile_fmu_exits.py."""

import csv
import json
import math
import os
import re
import subprocess
import sys
import time
import zipfile
from contextlib import contextmanager
from pathlib import Path

import fmpy
import numpy as np
import pytest

import orchestrate
from orchestrate import paths
from orchestrate.cli import main as orchestrate_main
from orchestrate.errors import OrchestrateError
from orchestrate.master import isolation

EXIT, ABORT, NULL_WRITE, SPIN = 1, 2, 3, 4
STEP = 0.001
MISBEHAVE_AT = 2.5
ROWS_BEFORE = 2501  # t = 0 .. 2.5: the master's process survives, every row recorded is kept
#: how the line names the end of the worker, by mode
ENDED = {EXIT: "ended its worker process with exit status 0 (exit() called)",
         ABORT: "crashed: its worker process was killed by signal 6 (SIGABRT",
         NULL_WRITE: "crashed: its worker process was killed by signal 11 (SIGSEGV",
         SPIN: "did not return within the call timeout of 1 s (the worker was killed)"}

pytestmark = pytest.mark.skipif(isolation.unavailable_reason() is not None,
                                reason=str(isolation.unavailable_reason()))


def hostile_ssp(folder, fmu, mode):
    ssp = folder / f"mode{mode}.ssp"
    assert orchestrate_main(["pack", str(ssp), "--component", f"hostile={fmu}", "--stop-time", "10",
                             "--step-size", str(STEP), "--parameter", f"run:hostile.mode={mode}",
                             "--parameter", f"run:hostile.misbehave_time={MISBEHAVE_AT}"]) == 0
    return ssp


def run_isolated(ssp, output, scratch, *options):
    """``orchestrate run --isolate`` in a subprocess, its scratch folders (and so its workers'
    FMU binaries) in ``scratch``."""
    return subprocess.run([sys.executable, "-m", "orchestrate", "run", str(ssp), "--no-plot", "--output",
                           str(output), "--isolate", *options], capture_output=True, text=True, timeout=120,
                          env=dict(os.environ, TMPDIR=str(scratch)))


def processes_mentioning(text):
    """The processes whose command line holds ``text``."""
    found = []
    for entry in Path("/proc").iterdir():
        try:
            if entry.name.isdigit() and text in (entry / "cmdline").read_bytes().decode(errors="replace"):
                found.append(int(entry.name))
        except OSError:  # ended meanwhile
            pass
    return found


def missing_paths(text):
    """The absolute paths ``text`` names that do not exist (none, for a message to trust)."""
    return [path for path in re.findall(r"(?<![\w.])/[\w./-]+", text) if not Path(path).exists()]


@pytest.mark.parametrize("mode", [EXIT, ABORT, NULL_WRITE, SPIN])
@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_an_isolated_fmu_ending_its_worker_fails_the_run_in_one_line_keeping_every_row(
        hostile_fmus, tmp_path, mode, version):
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    started = time.monotonic()
    ended = run_isolated(hostile_ssp(tmp_path, hostile_fmus[version], mode), tmp_path / "out", scratch,
                         "--call-timeout", "1")
    elapsed = time.monotonic() - started
    assert ended.returncode == 1, ended.stderr
    lines = [line for line in ended.stderr.splitlines() if line.startswith("orchestrate:")]
    assert len(lines) == 1, ended.stderr
    do_step = "fmi3DoStep" if version == "3.0" else "fmi2DoStep"
    assert lines[0].startswith(f"orchestrate: error: FMU 'hostile': {do_step} returned "
                               f"{do_step[:4]}Fatal at t = 2.5 s: isolated FMU 'hostile' {ENDED[mode]}"), lines
    assert f"in {do_step}; its output is in {tmp_path / 'out' / 'hostile.worker.log'}" in lines[0]
    sidecar = json.loads((tmp_path / "out" / "results.json").read_text())
    assert sidecar["status"] == "failed" and sidecar["time_reached"] == MISBEHAVE_AT
    assert ENDED[mode] in sidecar["error"]
    rows = (tmp_path / "out" / "results.csv").read_text().splitlines()[1:]
    assert sidecar["rows"] == len(rows) == ROWS_BEFORE
    assert [float(row.split(",")[0]) for row in rows] == pytest.approx([k * STEP for k in range(ROWS_BEFORE)])
    assert (tmp_path / "out" / "hostile.worker.log").is_file()
    assert processes_mentioning(str(scratch)) == []  # no worker left, none of the master's scratch either
    assert missing_paths(lines[0]) == []
    if mode == SPIN:  # stopped at the call timeout, not at the test's limit
        assert elapsed < 60


def test_an_isolated_run_without_an_output_folder_names_no_worker_log_once_it_is_gone(hostile_fmus, tmp_path):
    """Without an output folder the worker's log is in the run's scratch, removed when the run
    ends: the failure names what the worker did and no file."""
    failed = orchestrate.run(str(hostile_ssp(tmp_path, hostile_fmus["2.0"], NULL_WRITE)), isolate=True)
    assert failed.status == "failed"
    assert failed.error.endswith(f"isolated FMU 'hostile' {ENDED[NULL_WRITE]}, an invalid memory access) in "
                                 "fmi2DoStep"), failed.error
    assert "worker.log" not in failed.error and missing_paths(failed.error) == []


#: how long the proxy spins for a reply before it sleeps on the shared region's futex
SLEEPS_AT_ONCE, SPINS_FOR_GOOD = "0", "30000000"


@pytest.mark.parametrize("spin_us", [SLEEPS_AT_ONCE, SPINS_FOR_GOOD], ids=["sleeping on the futex", "spinning"])
def test_a_worker_killed_while_the_proxy_waits_for_its_reply_fails_the_run_at_once_naming_the_signal(
        hostile_fmus, tmp_path, spin_us):
    """The worker (on the shared region, not the stream alone) spins in doStep from t = 2.5 s;
    killed from outside while the proxy sleeps on the futex or spins, the run ends with the
    signal named, long before the default call timeout of 60 s would have stopped it."""
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    run = subprocess.Popen([sys.executable, "-m", "orchestrate", "run",
                            str(hostile_ssp(tmp_path, hostile_fmus["2.0"], SPIN)), "--no-plot", "--output",
                            str(tmp_path / "out"), "--isolate"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                           text=True, env=dict(os.environ, TMPDIR=str(scratch), ORCHESTRATE_ISOLATION_SPIN_US=spin_us))
    try:
        deadline = time.monotonic() + 60
        while not (tmp_path / "out" / "results.json").is_file():  # the run has started stepping
            assert time.monotonic() < deadline and run.poll() is None
            time.sleep(0.05)
        time.sleep(1.0)  # well into the spin: the 2500 rows before take milliseconds
        workers = processes_mentioning(str(scratch))
        assert len(workers) == 1
        assert "\0--shared\0" in Path(f"/proc/{workers[0]}/cmdline").read_text()
        os.kill(workers[0], 9)
        killed = time.monotonic()
        _, stderr = run.communicate(timeout=120)
    finally:
        run.kill()
    assert time.monotonic() - killed < 30
    assert run.returncode == 1, stderr
    assert "fmi2DoStep returned fmi2Fatal at t = 2.5 s: isolated FMU 'hostile' crashed: its worker process was " \
           "killed by signal 9 (SIGKILL) in fmi2DoStep" in stderr
    assert json.loads((tmp_path / "out" / "results.json").read_text())["rows"] == ROWS_BEFORE
    assert processes_mentioning(str(scratch)) == []


def test_a_call_that_exceeds_the_timeout_while_the_proxy_spins_is_stopped_at_the_timeout(hostile_fmus, tmp_path):
    """A spin budget far beyond the call timeout: the spinning proxy itself stops the call."""
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    started = time.monotonic()
    ended = subprocess.run([sys.executable, "-m", "orchestrate", "run",
                            str(hostile_ssp(tmp_path, hostile_fmus["3.0"], SPIN)), "--no-plot", "--output",
                            str(tmp_path / "out"), "--isolate", "--call-timeout", "1"], capture_output=True,
                           text=True, timeout=120,
                           env=dict(os.environ, TMPDIR=str(scratch), ORCHESTRATE_ISOLATION_SPIN_US=SPINS_FOR_GOOD))
    assert time.monotonic() - started < 25  # the spin budget is 30 s
    assert ended.returncode == 1, ended.stderr
    assert f"isolated FMU 'hostile' {ENDED[SPIN]} in fmi3DoStep" in ended.stderr
    assert processes_mentioning(str(scratch)) == []


@pytest.mark.parametrize("variable,value", [("ORCHESTRATE_ISOLATION_TRANSPORT", "stream"),
                                            ("ORCHESTRATE_ISOLATION_SHARED_BYTES", "16")],
                         ids=["the stream alone", "every message too large for the shared region"])
def test_an_isolated_run_by_the_stream_gives_the_bits_of_the_run_in_process(variable, value, monkeypatch):
    """The socket pair alone (as TCP to a Windows worker or a served FMU), or a shared region
    too small for any message, so that each goes by the stream after its notice."""
    monkeypatch.setenv(variable, value)
    options = dict(stop_time=10, algorithm="default")
    in_process = orchestrate.run("auv_sp_native", **options)
    isolated = orchestrate.run("auv_sp_native", isolate=True, **options)
    assert in_process.status == isolated.status == "ok", isolated.error
    assert in_process.result.data.tobytes() == isolated.result.data.tobytes()


def hostile_and_calm_ssp(folder, hostile_fmus, mode):
    """Two FMI 2.0 hostile FMUs: 'hostile' misbehaving in ``mode`` from MISBEHAVE_AT on, 'calm' not."""
    ssp = folder / "two.ssp"
    assert orchestrate_main(["pack", str(ssp), "--component", f"hostile={hostile_fmus['2.0']}",
                             "--component", f"calm={hostile_fmus['2.0']}", "--stop-time", "10",
                             "--step-size", str(STEP), "--parameter", f"run:hostile.mode={mode}",
                             "--parameter", f"run:hostile.misbehave_time={MISBEHAVE_AT}"]) == 0
    return ssp


@pytest.mark.parametrize("mode", [NULL_WRITE, SPIN])
def test_a_worker_ending_in_the_do_step_its_recorded_gets_went_with_keeps_their_row(hostile_fmus, tmp_path, mode):
    """Two isolated FMUs step at once, and a value read only for the row is asked with its
    FMU's doStep: the row of the point whose doStep crashes or hangs is kept with that value,
    as in process, and the failure names the doStep."""
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    ssp = hostile_and_calm_ssp(tmp_path, hostile_fmus, mode)
    ended = run_isolated(ssp, tmp_path / "out", scratch, "--call-timeout", "1")
    assert ended.returncode == 1
    assert "fmi2DoStep returned fmi2Fatal at t = 2.5 s: isolated FMU 'hostile'" in ended.stderr, ended.stderr
    with open(tmp_path / "out" / "results.csv", newline="") as results:
        rows = list(csv.DictReader(results))
    assert len(rows) == ROWS_BEFORE
    assert float(rows[-1]["hostile.y"]) == float(rows[-1]["calm.y"]) == MISBEHAVE_AT


def test_the_other_isolated_fmus_of_a_failed_run_are_freed_and_their_workers_end(hostile_fmus, tmp_path):
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    ssp = hostile_and_calm_ssp(tmp_path, hostile_fmus, NULL_WRITE)
    ended = run_isolated(ssp, tmp_path / "out", scratch)
    assert ended.returncode == 1 and "isolated FMU 'hostile' crashed" in ended.stderr
    assert sorted(p.name for p in (tmp_path / "out").glob("*.worker.log")) == ["calm.worker.log",
                                                                                "hostile.worker.log"]
    assert processes_mentioning(str(scratch)) == []


def test_isolating_an_unknown_component_is_refused_in_one_line():
    with pytest.raises(OrchestrateError, match=r"--isolate: no component named 'nobody' \(the system has plant, "
                                               r"controller\)"):
        orchestrate.run("auv_sp_native", stop_time=1, isolate=["nobody"])


def test_a_call_timeout_that_is_not_a_positive_number_is_refused():
    with pytest.raises(OrchestrateError, match="--call-timeout: 0 is not a number of seconds above 0"):
        orchestrate.run("auv_sp_native", stop_time=1, isolate=True, call_timeout=0)


def marked_isolated(ssp, target, components):
    """A copy of the archive ``ssp`` at ``target`` whose SSD marks ``components`` isolated."""
    with zipfile.ZipFile(ssp) as original, zipfile.ZipFile(target, "w") as copy:
        for item in original.infolist():
            data = original.read(item)
            if item.filename == "SystemStructure.ssd":
                text = data.decode()
                for name in components:
                    end = text.index("</ssd:Component>", text.index(f'<ssd:Component name="{name}"'))
                    annotation = ('<ssd:Annotations><ssc:Annotation type="org.auv-cosim.isolation">'
                                  '<Isolation process="own"/></ssc:Annotation></ssd:Annotations>')
                    text = text[:end] + annotation + text[end:]
                data = text.encode()
            copy.writestr(item, data)
    return target


def test_the_ssd_annotation_isolates_a_component(tmp_path):
    """The org.auv-cosim.isolation annotation on a component isolates it in any run of the
    system: its worker log appears, and the results are those of the run in process."""
    ssp = Path(orchestrate.run("auv_sp_native", stop_time=1).ssp)
    marked = marked_isolated(ssp, tmp_path / "marked.ssp", ["plant"])
    isolated = orchestrate.run(str(marked), stop_time=2, output=tmp_path / "out")
    assert isolated.status == "ok"
    assert [p.name for p in (tmp_path / "out").glob("*.worker.log")] == ["plant.worker.log"]
    in_process = orchestrate.run(str(ssp), stop_time=2)
    assert np.array_equal(isolated.result.data, in_process.result.data)


def schemes_and_systems():
    return [pytest.param(system, scheme, marks=[pytest.mark.slow] if system == "auv_sp" or scheme != "default" else [])
            for system in ("auv_sp_native", "auv_sp_fmi3", "auv_sp") for scheme in orchestrate.coupling_schemes()]


@pytest.mark.parametrize("system,scheme", schemes_and_systems())
def test_an_isolated_run_gives_the_bits_of_the_run_in_process(system, scheme):
    """Every value of every row equal, bit for bit: the FMUs compute the same in a worker, and
    the batching serves a get only what the FMU would return (isolated with parallel steps
    where the scheme allows them)."""
    options = dict(stop_time=30, algorithm=scheme)
    in_process = orchestrate.run(system, **options)
    isolated = orchestrate.run(system, isolate=True, **options)
    assert in_process.status == isolated.status == "ok"
    assert in_process.result.columns == isolated.result.columns
    assert in_process.result.data.tobytes() == isolated.result.data.tobytes()


@contextmanager
def isolated_plant(system, folder):
    """``system``'s plant instantiated isolated (its worker's log in ``folder``) and initialized:
    (its component, its instance), released after."""
    from orchestrate.api import planned
    from orchestrate.master.instances import UnpackedFmus, initialize, instantiate, release
    with planned(system, stop_time=1) as plan:
        component = plan.components["plant"]
        instance = instantiate(component, UnpackedFmus(folder / "fmus"),
                               isolation.Isolation(frozenset(["plant"]), 10.0, folder))
        try:
            initialize(plan, {"plant": instance})
            yield component, instance
        finally:
            release(instance)


@pytest.mark.parametrize("system", ["auv_sp_native", "auv_sp_fmi3"])
def test_an_isolated_fmus_state_serialized_and_restored_in_its_worker_replays_its_steps(system, tmp_path):
    """Get, serialize, deserialize and set an isolated plant's FMU state: the steps replayed
    from the restored state give the bits they gave the first time."""
    with isolated_plant(system, tmp_path) as (component, instance):
        fmu = instance.fmu
        references = [component.variables[name].valueReference for name in ("x", "y", "z", "u")]
        get = fmu.getFloat64 if component.fmi_version == "3.0" else fmu.getReal

        def steps():
            for k in range(20):
                fmu.doStep(k * 0.01, 0.01)
            return get(references)
        get_at_start = get(references)
        fmi3 = component.fmi_version == "3.0"
        serialize, deserialize = (fmu.serializeFMUState, fmu.deserializeFMUState) if fmi3 else \
            (fmu.serializeFMUstate, fmu.deSerializeFMUstate)
        taken = fmu.getFMUState() if fmi3 else fmu.getFMUstate()
        blob = serialize(taken)
        first = steps()
        assert first != get_at_start  # the plant moved
        (fmu.setFMUState if fmi3 else fmu.setFMUstate)(deserialize(blob))
        assert get(references) == get_at_start
        assert steps() == first
    assert (tmp_path / "plant.worker.log").is_file()


@pytest.mark.parametrize("system", ["auv_sp_native", "auv_sp_fmi3"])
def test_set_debug_logging_reaches_an_isolated_fmu_and_its_worker_goes_on(system, tmp_path):
    """fmi2SetDebugLogging / fmi3SetDebugLogging through the proxy: the FMU's own status (OK),
    and the instance steps after it as before (a malformed request would lose the worker)."""
    with isolated_plant(system, tmp_path) as (component, instance):
        instance.fmu.setDebugLogging(False, [])
        instance.fmu.setDebugLogging(True, ["logStatusError"])
        instance.fmu.doStep(0.0, 0.01)
        get = instance.fmu.getFloat64 if component.fmi_version == "3.0" else instance.fmu.getReal
        assert all(math.isfinite(value) for value in get([component.variables["x"].valueReference]))


@pytest.mark.parametrize("scheme", ["jacobi", "default"])
def test_the_python_loop_steps_isolated_fmus_at_once_with_the_bits_of_the_run_in_process(scheme, monkeypatch):
    from orchestrate.master import loop
    stepped_at_once = []
    parallel_steps = loop.parallel_steps

    def watched(stepping_order):
        context = parallel_steps(stepping_order)
        step_all = context.__enter__()
        stepped_at_once.append(step_all is not None)
        try:
            yield step_all
        finally:
            context.__exit__(None, None, None)
    monkeypatch.setattr(loop, "parallel_steps", contextmanager(watched))
    options = dict(stop_time=20, algorithm=scheme, loop="python")
    in_process = orchestrate.run("auv_sp_native", **options)
    isolated = orchestrate.run("auv_sp_native", isolate=True, **options)
    assert stepped_at_once == [False, True]
    assert in_process.result.data.tobytes() == isolated.result.data.tobytes()


def test_isolate_names_the_components_that_run_in_workers(tmp_path):
    assert orchestrate_main(["run", "auv_sp_native", "--no-plot", "--stop-time", "2", "--output",
                             str(tmp_path / "out"), "--isolate", "plant"]) == 0
    assert [p.name for p in (tmp_path / "out").glob("*.worker.log")] == ["plant.worker.log"]
    assert json.loads((tmp_path / "out" / "results.json").read_text())["status"] == "ok"


def test_a_call_timeout_without_an_isolated_component_is_refused(tmp_path, capsys):
    assert orchestrate_main(["run", "auv_sp_native", "--no-plot", "--stop-time", "2", "--output",
                             str(tmp_path / "out"), "--call-timeout", "5"]) != 0
    assert "--call-timeout limits the calls of isolated components, and none is: add --isolate" in \
        capsys.readouterr().err


@pytest.mark.parametrize("scheme", ["iterate-loops", "jacobi", "gauss-seidel"])
def test_an_algebraic_loop_of_isolated_fmus_gives_the_bits_of_the_loop_in_process(scheme, toy_fmus, tmp_path):
    """Two feedthrough gains in a loop and an accumulator (tests/scheme_reference.py): iterated
    at every point, the loop's sets and gets alternate with no doStep between them, so every get
    after a set must ask the worker."""
    import scheme_reference
    system = scheme_reference.loop_system(tmp_path, toy_fmus)
    in_process = orchestrate.run(str(system), algorithm=scheme)
    isolated = orchestrate.run(str(system), algorithm=scheme, isolate=True)
    assert in_process.status == isolated.status == "ok", isolated.error
    assert in_process.result.data.tobytes() == isolated.result.data.tobytes()


@pytest.mark.slow
@pytest.mark.parametrize("system", ["auv_sp_native", "auv_sp_native_me"])  # co-simulated, integrated
def test_a_sweep_of_a_system_whose_components_are_isolated_gives_the_rows_of_the_sweep_in_process(tmp_path, system):
    from orchestrate import sweep
    from test_sweep import SMALL_STUDY, rows, without_wall_time
    study = tmp_path / "small.toml"
    study.write_text(SMALL_STUDY, encoding="utf-8")
    ssp = Path(orchestrate.run(system, stop_time=0.1).ssp)
    marked = marked_isolated(ssp, tmp_path / "marked.ssp", ["plant", "controller"])
    in_process = rows(sweep.run_sweep(ssp, study, workers=1, output=tmp_path / "in_process"))
    isolated = rows(sweep.run_sweep(marked, study, workers=1, output=tmp_path / "isolated"))
    assert [row["status"] for row in isolated] == [row["status"] for row in in_process]
    assert without_wall_time(isolated) == without_wall_time(in_process)


def test_a_system_given_after_a_bare_isolate_is_refused_saying_where_it_goes(tmp_path, capsys):
    ssp = orchestrate.run("auv_sp_native", stop_time=0.1).ssp
    assert orchestrate_main(["run", "--isolate", str(ssp), "--no-plot", "--stop-time", "1", "--output",
                             str(tmp_path / "out")]) != 0
    assert capsys.readouterr().err.rstrip().endswith(
        "--isolate takes the names that follow it: put the system before it")


# ------------------------------------------------------------------------------ Model Exchange
def bits_in_process_and_isolated(system, isolate=True, **options):
    """The runs of ``system`` in process and with ``isolate``: both ok, the same bits."""
    in_process = orchestrate.run(system, **options)
    isolated = orchestrate.run(system, isolate=isolate, **options)
    assert in_process.status == isolated.status, isolated.error
    assert in_process.result.columns == isolated.result.columns
    assert in_process.result.data.tobytes() == isolated.result.data.tobytes()
    return isolated


@pytest.mark.parametrize("system", [
    "auv_sp_native_me",
    pytest.param("auv_sp_fmi3_me", marks=pytest.mark.slow),  # FMI 3.0 Model Exchange fast: the Reference FMUs
    pytest.param("auv_sp_native_me_plant", marks=pytest.mark.slow),  # the plant integrated, the controller stepped
    pytest.param("auv_sp_fmi3_me_plant", marks=pytest.mark.slow)])
def test_an_isolated_model_exchange_run_gives_the_bits_of_the_run_in_process(system):
    """The ODE of the Model Exchange components integrated with their right-hand sides, event
    iterations and integrator steps made in workers: CVODE sees the numbers it sees in process."""
    assert bits_in_process_and_isolated(system, stop_time=10).status == "ok"


def test_only_the_model_exchange_plant_isolated_beside_a_controller_in_process_gives_the_same_bits(tmp_path):
    ssp = Path(orchestrate.run("auv_sp_native_me_plant", stop_time=0.1).ssp)
    marked = marked_isolated(ssp, tmp_path / "marked.ssp", ["plant"])  # the SSD annotation
    isolated = orchestrate.run(str(marked), stop_time=5, output=tmp_path / "out")
    assert [p.name for p in (tmp_path / "out").glob("*.worker.log")] == ["plant.worker.log"]
    assert isolated.result.data.tobytes() == orchestrate.run(str(ssp), stop_time=5).result.data.tobytes()


@pytest.mark.parametrize("version", ["fmi2", "fmi3"])
@pytest.mark.parametrize("model", ["BouncingBall", "Stair"])
def test_a_reference_fmu_with_events_isolated_in_model_exchange_gives_the_bits_of_the_run_in_process(
        version, model):
    """BouncingBall's state events (its bounces, found by CVODE's root finding on the event
    indicators the worker gives) and Stair's time events: the same events, the same bits."""
    fmu = paths.reference_fmus_dir() / version / f"{model}.fmu"
    if not fmu.is_file():
        pytest.skip(f"no Reference FMUs corpus at {paths.reference_fmus_dir()}")
    isolated = bits_in_process_and_isolated(str(fmu), interface="ModelExchange")
    assert isolated.status in ("ok", "terminated")
    assert len(isolated.statistics["event_times"]) >= 5


#: the C fixtures (tests/c_fixtures.py) whose fmi2GetDerivatives misbehaves from t = 0.5 s on
MISBEHAVING_DERIVATIVES = {EXIT: "LagME2_exit_in_derivatives", ABORT: "LagME2_abort_in_derivatives",
                           NULL_WRITE: "LagME2_crash_in_derivatives", SPIN: "LagME2_spin_in_derivatives"}


def failed_in_derivatives(fmu, folder, component, call, mode, exact, *options, said=None):
    """Run ``fmu`` isolated (its derivatives misbehaving in ``mode`` from t = 0.5 s on) and
    check what a user is told: one line naming the component, the call, the time of the
    right-hand side CVODE asked for and what the worker did (and ``said``, the FMU's last
    output line); results.json "failed" at that time; the rows integrated before kept, their
    state ``component``.x as ``exact(t)`` gives it, the last within CVODE's last step (at most
    0.1 s) of the failure; the worker's log kept, no process left."""
    scratch = folder / "scratch"
    scratch.mkdir()
    output = folder / "out"
    ended = run_isolated(fmu, output, scratch, *options)
    assert ended.returncode == 1, ended.stderr
    lines = [line for line in ended.stderr.splitlines() if line.startswith("orchestrate:")]
    assert len(lines) == 1, ended.stderr
    prefix = f"orchestrate: error: FMU '{component}': {call} returned {call[:4]}Fatal at t = "
    assert lines[0].startswith(prefix), lines
    failed_at = float(lines[0][len(prefix):].split(" s:")[0])
    assert f": isolated FMU '{component}' {ENDED[mode]}" in lines[0]
    assert f"in {call}; its output is in {output / f'{component}.worker.log'}" in lines[0]
    if said is not None:
        assert lines[0].endswith(f"{component}.worker.log, ending: {said}"), lines
    sidecar = json.loads((output / "results.json").read_text())
    assert sidecar["status"] == "failed" and ENDED[mode] in sidecar["error"]
    assert sidecar["time_reached"] == pytest.approx(failed_at, rel=1e-5) and failed_at >= 0.5
    header, *lines = (output / "results.csv").read_text().splitlines()
    rows = np.array([[float(cell) for cell in line.split(",")] for line in lines])
    assert sidecar["rows"] == len(rows) > 0
    times, x = rows[:, 0], rows[:, header.split(",").index(f"{component}.x")]
    assert list(times) == pytest.approx([k * 0.01 for k in range(len(rows))])
    assert failed_at - 0.11 < times[-1] < failed_at
    assert np.allclose(x, exact(times), atol=1e-5)
    assert (output / f"{component}.worker.log").is_file()
    assert processes_mentioning(str(scratch)) == []


@pytest.mark.parametrize("mode", [EXIT, ABORT, NULL_WRITE, SPIN])
def test_an_isolated_model_exchange_fmu_ending_its_worker_in_its_derivatives_fails_the_run_in_one_line(
        tmp_path, mode):
    """A Model Exchange FMU that exits, aborts, crashes or spins in fmi2GetDerivatives from
    t = 0.5 s on (the lag x' = (1 - x) / 0.3, x(0) = 0.5)."""
    from c_fixtures import build_c_fixture
    failed_in_derivatives(build_c_fixture(MISBEHAVING_DERIVATIVES[mode], tmp_path), tmp_path, "LagME2",
                          "fmi2GetDerivatives", mode, lambda t: 1 - 0.5 * np.exp(-t / 0.3), "--call-timeout", "1")


#: The functions of the Reference FMU Dahlquist's model.c that dahlquist3_misbehaving_in_derivatives
#: can make misbehave: getDerivatives (fmi3GetContinuousStateDerivatives) and
#: setContinuousStates (fmi3SetContinuousStates).
DAHLQUIST_FUNCTIONS = {
    "getDerivatives": "Status getDerivatives(ModelInstance *comp, double dx[], size_t nx) {\n",
    "setContinuousStates": "Status setContinuousStates(ModelInstance *comp, const double x[], size_t nx) {\n",
}


def dahlquist3_misbehaving_in_derivatives(mode, folder, from_time=0.5, says=None, function="getDerivatives"):
    """The Reference FMU Dahlquist (FMI 3.0, x' = -k x, x(0) = 1, k = 1) rebuilt from its sources
    with ``function`` of its model.c (DAHLQUIST_FUNCTIONS; default its derivatives) doing what
    ``mode`` of tests/fmus/c/misbehave.h does from ``from_time`` on, after printing the line
    ``says`` to stderr, if given; REFUSE: the function logs an error and returns Error."""
    from orchestrate.fmi import platforms
    fmu = paths.reference_fmus_dir() / "fmi3" / "Dahlquist.fmu"
    if not fmu.is_file():
        pytest.skip(f"no Reference FMUs corpus at {paths.reference_fmus_dir()}")
    unpacked = folder / "Dahlquist3"
    with zipfile.ZipFile(fmu) as archive:
        archive.extractall(unpacked)
    model = unpacked / "sources" / "model.c"
    start = DAHLQUIST_FUNCTIONS[function]
    text = model.read_text()
    assert start in text, f"the Reference FMU's {function} is not where it was"
    print_first = "" if says is None else f"fputs({json.dumps(says + chr(10))}, stderr); "
    refuse = f'logError(comp, "Dahlquist refuses {function} at t = %g", comp->time); return Error;'
    model.write_text('#include <stdio.h>\n#include "misbehave.h"\n' + text.replace(
        start, start + f"    if (comp->time >= {from_time!r}) {{ {print_first}if (misbehave({mode})) {{ {refuse} }} }}\n"))
    binary = unpacked / "binaries" / "x86_64-linux" / "Dahlquist.so"
    sources = unpacked / "sources"
    platforms.reused_shared_library(platforms.PLATFORMS["x86_64-linux"], sorted(sources.glob("*.c")), binary,
                                    flags=("-DDISABLE_PREFIX", "-DFMI_VERSION=3", "-w"),  # its code, its warnings
                                    include_dirs=[sources, Path(__file__).resolve().parent / "fmus" / "c",
                                                  Path(fmpy.__file__).parent / "c-code"])
    built = folder / "Dahlquist.fmu"
    with zipfile.ZipFile(built, "w") as archive:
        for path in sorted(unpacked.rglob("*")):
            if path.is_file():
                archive.write(path, path.relative_to(unpacked).as_posix())
    return built


@pytest.mark.parametrize("mode", [EXIT, NULL_WRITE])
def test_an_isolated_fmi3_model_exchange_fmu_ending_its_worker_in_its_derivatives_fails_the_run_in_one_line(
        tmp_path, mode):
    """The same of an FMI 3.0 FMU: Dahlquist (x' = -x, x(0) = 1) misbehaving in
    fmi3GetContinuousStateDerivatives."""
    said = "Dahlquist gives up"
    failed_in_derivatives(dahlquist3_misbehaving_in_derivatives(mode, tmp_path, says=said), tmp_path, "Dahlquist",
                          "fmi3GetContinuousStateDerivatives", mode, lambda t: np.exp(-t),
                          "--interface", "ModelExchange", "--stop-time", "2", "--step-size", "0.01", said=said)
