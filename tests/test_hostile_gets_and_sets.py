"""FMUs that misbehave in a get or refuse a set (docs/guarantees.md), in process and isolated:
an FMU that calls exit(), aborts, crashes or hangs in fmi2GetReal / fmi3GetFloat64 fails the
run in one line naming the component, the get and the simulated time, results.json "failed"
with the rows before that point; isolated, whether the get was the master's own (a value a
connection needs) or one the proxy asked for it with the doStep before (a value recorded
only, deferred to the FMU's next doStep), the line names the get, not the doStep, and the
spinning get stops at the call timeout, no worker left running. A set the FMU refuses fails
the run naming that set, its variable and the time, isolated (where the set was buffered and
sent with the doStep and the recorded gets) as in process.

The FMUs are tests/fmus/c/Hostile.c (FMI 2.0) and Hostile3.c (FMI 3.0) with their parameter
misbehave_in = 1 (the get of y) or 2 (the set of u), tests/fmus/c/misbehave.h; in Model
Exchange, the Reference FMU Dahlquist rebuilt refusing its continuous states."""

import csv
import json
import signal
import time

import pytest

from orchestrate.cli import main as orchestrate_main
from orchestrate.master import isolation
from test_hostile_fmu_exits import MESSAGES, run
from test_isolation import ENDED, dahlquist3_misbehaving_in_derivatives, processes_mentioning

EXIT, ABORT, NULL_WRITE, SPIN, REFUSE = 1, 2, 3, 4, 6
IN_GET, IN_SET = 1, 2
STEP = 0.001
MISBEHAVE_AT = 2.5
ROWS_BEFORE = 2500  # t = 0 .. 2.499: the point whose get or set misbehaves has no row
#: in process, after a crash the file holds the whole blocks (1000 rows) written before
ROWS_KEPT_IN_PROCESS = {EXIT: ROWS_BEFORE, ABORT: 2000, NULL_WRITE: 2000}
GET = {"2.0": "fmi2GetReal", "3.0": "fmi3GetFloat64"}
SET = {"2.0": "fmi2SetReal", "3.0": "fmi3SetFloat64"}

needs_isolation = pytest.mark.skipif(isolation.unavailable_reason() is not None,
                                     reason=str(isolation.unavailable_reason()))


#: How 'hostile' is wired to a well-behaved 'calm' (the same FMU): "needed", its y read for
#: calm.u (a get the master makes at each point); "recorded", its y read for the row only,
#: its input u set from calm.y first (y depends on u: a get after the set, which an isolated
#: FMU's proxy defers to the doStep).
CONNECTIONS = {"needed": "hostile.y=calm.u", "recorded": "calm.y=hostile.u"}


def hostile_ssp(folder, fmu, mode, misbehave_in, wiring):
    ssp = folder / f"{wiring}{mode}.ssp"
    assert orchestrate_main(["pack", str(ssp), "--component", f"hostile={fmu}", "--component", f"calm={fmu}",
                             "--connect", CONNECTIONS[wiring], "--stop-time", "10", "--step-size", str(STEP),
                             "--parameter", f"run:hostile.mode={mode}",
                             "--parameter", f"run:hostile.misbehave_in={misbehave_in}",
                             "--parameter", f"run:hostile.misbehave_time={MISBEHAVE_AT}"]) == 0
    return ssp


def the_error_line(stderr):
    lines = [line for line in stderr.splitlines() if line.startswith("orchestrate:")]
    assert len(lines) == 1, stderr
    return lines[0]


def results(output):
    """(results.json, the rows of results.csv as dicts of floats)."""
    with open(output / "results.csv", newline="") as table:
        rows = [{name: float(value) for name, value in row.items()} for row in csv.DictReader(table)]
    return json.loads((output / "results.json").read_text()), rows


def rows_up_to_the_point_before(rows, count):
    assert len(rows) == count
    assert [row["time"] for row in rows] == pytest.approx([k * STEP for k in range(count)])


# ------------------------------------------------------------------------------ in process
@pytest.mark.parametrize("version, mode, wiring, returncode", [
    ("2.0", EXIT, "needed", 1),
    ("2.0", NULL_WRITE, "recorded", -signal.SIGSEGV),
    pytest.param("2.0", ABORT, "needed", -signal.SIGABRT, marks=pytest.mark.slow),
    pytest.param("3.0", EXIT, "recorded", 1, marks=pytest.mark.slow),
    pytest.param("3.0", NULL_WRITE, "needed", -signal.SIGSEGV, marks=pytest.mark.slow)])
def test_an_fmu_ending_the_process_in_a_get_fails_the_run_naming_the_get_and_time(
        hostile_fmus, tmp_path, version, mode, wiring, returncode):
    ended = run(hostile_ssp(tmp_path, hostile_fmus[version], mode, IN_GET, wiring), tmp_path / "out")
    assert ended.returncode == returncode, ended.stderr
    line = the_error_line(ended.stderr)
    assert line.startswith(f"orchestrate: error: FMU 'hostile' {MESSAGES[mode]} in {GET[version]} at t = 2.5 s; "
                           f"{ROWS_KEPT_IN_PROCESS[mode]} rows kept in"), line
    sidecar, rows = results(tmp_path / "out")
    assert sidecar["status"] == "failed" and sidecar["time_reached"] == MISBEHAVE_AT
    assert sidecar["rows"] == ROWS_KEPT_IN_PROCESS[mode]
    rows_up_to_the_point_before(rows, ROWS_KEPT_IN_PROCESS[mode])


# ------------------------------------------------------------------------------ isolated
def isolated_cases():
    fast = {("2.0", EXIT, "recorded"), ("2.0", NULL_WRITE, "needed"), ("2.0", SPIN, "needed"),
            ("3.0", SPIN, "recorded"), ("3.0", ABORT, "needed")}
    return [pytest.param(version, mode, wiring, marks=[] if (version, mode, wiring) in fast else [pytest.mark.slow])
            for version in ("2.0", "3.0") for mode in (EXIT, ABORT, NULL_WRITE, SPIN)
            for wiring in ("recorded", "needed")]


@needs_isolation
@pytest.mark.parametrize("version, mode, wiring", isolated_cases())
def test_an_isolated_fmu_ending_its_worker_in_a_get_fails_the_run_naming_the_get_not_the_do_step(
        hostile_fmus, tmp_path, version, mode, wiring):
    """Whether the get that crashed, exited or hung was the master's own at t = 2.5 s, asked
    with the doStep from 2.499 s that reached it (a value the master got after each doStep,
    which the worker reads after it: "needed"), or the recorded get deferred to the doStep
    from 2.5 s, right before it ("recorded"), the line names the get and t = 2.5 s; every row
    before it is kept, the last with the values at 2.499 s."""
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    started = time.monotonic()
    ended = run(hostile_ssp(tmp_path, hostile_fmus[version], mode, IN_GET, wiring), tmp_path / "out",
                "--isolate", "--call-timeout", "1", scratch=scratch)
    elapsed = time.monotonic() - started
    assert ended.returncode == 1, ended.stderr
    get = GET[version]
    line = the_error_line(ended.stderr)
    assert line.startswith(f"orchestrate: error: FMU 'hostile': {get} returned {get[:4]}Fatal at t = 2.5 s: "
                           f"isolated FMU 'hostile' {ENDED[mode]}"), line
    assert f"in {get}; its output is in {tmp_path / 'out' / 'hostile.worker.log'}" in line
    sidecar, rows = results(tmp_path / "out")
    assert sidecar["status"] == "failed" and sidecar["time_reached"] == MISBEHAVE_AT
    assert ENDED[mode] in sidecar["error"] and sidecar["rows"] == ROWS_BEFORE
    rows_up_to_the_point_before(rows, ROWS_BEFORE)
    assert rows[-1]["hostile.y"] == rows[-1]["calm.y"] == pytest.approx(2.499)
    assert processes_mentioning(str(scratch)) == []
    if mode == SPIN:  # stopped at the call timeout, not at the test's limit
        assert elapsed < 60


@needs_isolation
def test_an_isolated_get_that_crashes_in_the_python_loop_is_named_as_in_the_compiled_loop(hostile_fmus, tmp_path):
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    ssp = hostile_ssp(tmp_path, hostile_fmus["2.0"], NULL_WRITE, IN_GET, "needed")
    ended = run(ssp, tmp_path / "out", "--isolate", "--call-timeout", "1", loop="python", scratch=scratch)
    assert ended.returncode == 1, ended.stderr
    assert the_error_line(ended.stderr).startswith(
        f"orchestrate: error: FMU 'hostile': fmi2GetReal returned fmi2Fatal at t = 2.5 s: isolated FMU 'hostile' "
        f"{ENDED[NULL_WRITE]}")
    sidecar, rows = results(tmp_path / "out")
    assert sidecar["rows"] == ROWS_BEFORE
    rows_up_to_the_point_before(rows, ROWS_BEFORE)
    assert processes_mentioning(str(scratch)) == []


# ------------------------------------------------------------------------------ a get refused
@needs_isolation
@pytest.mark.parametrize("wiring", ["needed", "recorded"])
def test_a_get_the_fmu_refuses_is_said_once_isolated_as_in_process(hostile_fmus, tmp_path, wiring, monkeypatch):
    """From t = 2.5 s on, 'hostile' refuses the get of y, logging why. In process the FMU is
    asked once and says it once; isolated, where the proxy asked for y with the doStep before
    (a value the master gets after every doStep) the refusal is the answer to the master's own
    get, not asked again: one line of the FMU's and the same error line, relayed or carried."""
    ssp = hostile_ssp(tmp_path, hostile_fmus["2.0"], REFUSE, IN_GET, wiring)
    said = {}
    for how, options, relay in (("in process", (), "auto"), ("carried", ("--isolate",), "0"),
                                ("relayed", ("--isolate",), "1")):
        monkeypatch.setenv("ORCHESTRATE_ISOLATION_RELAY", relay)
        ended = run(ssp, tmp_path / how.replace(" ", "_"), *options)
        assert ended.returncode == 1
        said[how] = [line for line in ended.stderr.splitlines() if line.startswith(("[hostile]", "orchestrate:"))]
    assert said["carried"] == said["relayed"] == said["in process"] == [
        "[hostile] Error: fmi2GetReal: refused from misbehave_time on",
        "orchestrate: error: FMU 'hostile': fmi2GetReal returned fmi2Error at t = 2.5 s: fmi2GetReal: refused from "
        "misbehave_time on"]


# ------------------------------------------------------------------------------ a set refused
@needs_isolation
@pytest.mark.parametrize("version, loop", [("2.0", "auto"), pytest.param("3.0", "auto", marks=pytest.mark.slow),
                                           pytest.param("2.0", "python", marks=pytest.mark.slow)])
def test_a_set_the_fmu_refuses_fails_the_run_naming_the_set_isolated_as_in_process(hostile_fmus, tmp_path, version,
                                                                                  loop):
    """From t = 2.5 s on, 'hostile' refuses the set of its input u (fmi2SetReal / fmi3SetFloat64
    returns Error). In process the set fails at once; isolated it was buffered and sent with
    the recorded gets and the doStep, whose request it stopped: the run fails all the same,
    naming the set, its variable and the time, with the same rows."""
    ssp = hostile_ssp(tmp_path, hostile_fmus[version], REFUSE, IN_SET, "recorded")
    in_process = run(ssp, tmp_path / "in_process", loop=loop)
    isolated = run(ssp, tmp_path / "isolated", "--isolate", loop=loop)
    expected = (f"orchestrate: error: FMU 'hostile': {SET[version]} of 'u' returned {SET[version][:4]}Error at "
                f"t = 2.5 s: {SET[version]}: refused from misbehave_time on")
    assert in_process.returncode == isolated.returncode == 1
    assert the_error_line(in_process.stderr) == the_error_line(isolated.stderr) == expected
    for output in ("in_process", "isolated"):
        sidecar, rows = results(tmp_path / output)
        assert sidecar["error"] == expected[len("orchestrate: error: "):]
        assert sidecar["rows"] == ROWS_BEFORE and sidecar["time_reached"] == MISBEHAVE_AT
        rows_up_to_the_point_before(rows, ROWS_BEFORE)
    assert results(tmp_path / "in_process")[1] == results(tmp_path / "isolated")[1]


@needs_isolation
def test_model_exchange_states_the_fmu_refuses_fail_the_run_naming_that_set_isolated_as_in_process(tmp_path):
    """fmi3SetContinuousStates refused from t = 0.5 s on (Dahlquist, x' = -x, integrated by the
    master): isolated, the states are buffered and sent with the derivatives CVODE asks for
    next, yet the run ends as in process: one line naming the set, the time of the right-hand
    side, the FMU's own message; the same rows, the same status."""
    fmu = dahlquist3_misbehaving_in_derivatives(REFUSE, tmp_path, function="setContinuousStates")
    ended = {}
    for how, isolate in (("in process", []), ("isolated", ["--isolate"])):
        output = tmp_path / how.replace(" ", "_")
        done = run(fmu, output, "--interface", "ModelExchange", "--stop-time", "2", "--step-size", "0.01", *isolate)
        lines = [line for line in done.stderr.splitlines() if line.startswith("orchestrate:")]
        assert done.returncode == 1 and len(lines) == 1, done.stderr
        sidecar = json.loads((output / "results.json").read_text())
        ended[how] = (lines[0], {key: sidecar[key] for key in ("status", "error", "time_reached", "rows")},
                      (output / "results.csv").read_text())
    line, sidecar, rows = ended["in process"]
    prefix = "orchestrate: error: FMU 'Dahlquist': fmi3SetContinuousStates returned fmi3Error at t = "
    assert line.startswith(prefix), line
    failed_at = float(line[len(prefix):].split(" s:")[0])
    assert failed_at >= 0.5 and line.endswith(f"Dahlquist refuses setContinuousStates at t = {failed_at:g}")
    assert sidecar["status"] == "diverged" and sidecar["time_reached"] == pytest.approx(failed_at)
    assert sidecar["rows"] == len(rows.splitlines()) - 1 > 0
    assert ended["isolated"] == ended["in process"]
