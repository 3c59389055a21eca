"""Terminate requests in ``orchestrate run``: an FMU that asks to end the simulation (FMI 2.0:
fmi2DoStep returns fmi2Discard and fmi2Terminated is true; FMI 3.0: fmi3DoStep sets
terminateSimulation) ends the run cleanly at the communication point its step started from,
every row up to it kept, with status "terminated" naming the FMU and the time, and every FMU
terminated as at a normal end; in the Python loop, the compiled kernel and the adaptive loop.

The truth is the FMUs' own: the Reference FMU Stair asks to terminate at t = 9 s by design
(its counter, 1 + floor(t), reaching 10); the test FMU Texts (tests/fmus/c) discards the step
that would reach its terminate_at, saying so with fmi2Terminated, and, with ``explain``, also
logging a refusal, as a pythonfmu 0.7 FMU does after any discard: that is a refusal.
"""

import json

import numpy as np
import pytest

from orchestrate import api, paths
from orchestrate.cli import main as orchestrate
from orchestrate.cli.sweep import unfinished_line
from orchestrate.fmi import log
from orchestrate.fmi.driver import DISCARD, FmuDriver
from orchestrate.fmi.termination import fmi2_terminated, is_terminate_request
from orchestrate.master import kernel
from orchestrate.results.files import read_typed_results
from orchestrate.sweep.runner import run_one

CORPUS = paths.reference_fmus_dir()
STEP, STOP = 0.1, 10.0
#: Stair's counter reaches 10 at t = 9 s, where it asks to terminate (its documentation):
#: the step from 8.9 s asks, so the run ends there, at point 89.
LAST_POINT = 89
LOOPS = ["python", "compiled"] if kernel.available() else ["python"]


def stair_fmu(version):
    path = CORPUS / f"fmi{version}" / "Stair.fmu"
    if not path.is_file():
        pytest.skip(f"no Reference FMUs corpus at {CORPUS} (set {paths.REFERENCE_FMUS_VARIABLE})")
    return path


def pack(tmp_path, name, components, parameters=(), stop_time=STOP):
    ssp = tmp_path / f"{name}.ssp"
    arguments = ["pack", str(ssp), "--stop-time", str(stop_time), "--step-size", str(STEP)]
    for element, fmu in components.items():
        arguments += ["--component", f"{element}={fmu}"]
    for parameter in parameters:
        arguments += ["--parameter", f"base:{parameter}"]
    assert orchestrate(arguments) == 0
    return ssp


@pytest.mark.parametrize("version", [2, 3])
def test_stair_run_to_10_s_ends_terminated_at_the_point_before_9_s_in_both_loops(tmp_path, version, monkeypatch,
                                                                                 capsys):
    ssp = pack(tmp_path, f"stair{version}", {"m": stair_fmu(version)})
    files = []
    for loop in LOOPS:
        monkeypatch.setenv("ORCHESTRATE_LOOP", loop)
        output = tmp_path / loop
        assert orchestrate(["run", str(ssp), "--output", str(output), "--no-plot"]) == 0  # a clean end
        summary = capsys.readouterr().out
        assert ("status      terminated: FMU 'm' asked to terminate in the step from t = 8.9 s (it reached "
                "t = 9 s); the run ended at t = 8.9 s") in summary
        sidecar = json.loads((output / "results.json").read_text())
        assert sidecar["status"] == "terminated" and sidecar["error"] is None
        assert sidecar["terminated"] == {"component": "m", "step_from": LAST_POINT * STEP, "step_size": STEP,
                                         "reached": 9.0, "ended": LAST_POINT * STEP}
        assert sidecar["time_reached"] == LAST_POINT * STEP and sidecar["rows"] == LAST_POINT + 1
        files.append(output / "results.csv")
    assert files[0].read_bytes() == files[-1].read_bytes()
    columns, data, _, _ = read_typed_results(files[0])
    k = np.arange(LAST_POINT + 1)
    assert np.array_equal(data[:, columns.index("time")], k * STEP)
    assert np.array_equal(data[:, columns.index("m.counter")], 1 + k // 10)


@pytest.mark.parametrize("version", [2, 3])
def test_the_adaptive_loop_ends_at_its_last_accepted_point_before_the_request(tmp_path, version):
    """The standard has the master terminate an FMU that asks, not roll it back and retry a
    shorter step: the adaptive run ends at the point its trial step started from."""
    ssp = pack(tmp_path, f"stair{version}", {"m": stair_fmu(version)})
    run = api.run(ssp, algorithm="adaptive", output=tmp_path / "out")
    assert run.status == "terminated" and run.ended_cleanly and not run.ok and run.error is None
    time, counter = run.result.time, run.result["m.counter"]
    assert run.terminated.component == "m" and run.terminated.reached == 9.0
    assert run.time_reached == run.terminated.ended == time[-1] <= run.terminated.time < 9.0
    assert np.array_equal(counter, 1 + np.floor(time + 1e-9)) and counter.dtype == np.int64
    sidecar = json.loads(run.sidecar.read_text())
    assert sidecar["status"] == "terminated" and sidecar["adaptive"]["steps_accepted"] == len(time) - 1


def test_a_request_terminates_every_fmu_and_a_discard_it_explains_is_a_refusal(tmp_path, texts_fmu, monkeypatch):
    """Two Texts FMUs; 'asker' discards the step that reaches t = 0.5 s with fmi2Terminated
    true. Without a logged explanation that is a terminate request: the run ends at 0.4 s and
    both FMUs get fmi2Terminate (each logs it). With one, the same discard is a refusal."""
    for explain, status in (("false", "terminated"), ("true", "diverged")):
        ssp = pack(tmp_path, f"explain_{explain}", {"asker": texts_fmu, "other": texts_fmu},
                   ["asker.terminate_at=0.5", f"asker.explain={explain}", "asker.log_terminate=true",
                    "other.log_terminate=true"], stop_time=1.0)
        for loop in LOOPS:
            monkeypatch.setenv("ORCHESTRATE_LOOP", loop)
            run = api.run(ssp)
            assert run.status == status and run.time_reached == pytest.approx(0.4, abs=1e-12), run.error
            assert len(run.result.time) == 5
            terminated = {name: any("fmi2Terminate at t" in text for _, text in log.LOGS[name])
                          for name in ("asker", "other")}
            if status == "terminated":
                assert run.terminated.component == "asker" and terminated == {"asker": True, "other": True}
            else:
                assert run.terminated is None and "refused on purpose at terminate_at" in run.error


def test_a_pythonfmu_discard_says_terminated_yet_is_a_refusal(toy_fmus):
    """pythonfmu 0.7 answers fmi2Terminated true after any discarded step: our Gain (a
    pythonfmu FMU) refusing a negative step says so, and logs why, so the rule the master and
    the checks share reads it as the refusal it is."""
    driver = FmuDriver(toy_fmus["Gain"], name="gain_discard").initialize(0.0, 1.0)
    try:
        mark = len(driver.messages)
        assert driver.do_step(0.0, -1.0) == DISCARD
        assert fmi2_terminated(driver.slave.dll, driver.slave.component)  # the pitfall is real
        assert not is_terminate_request(DISCARD, True, driver.messages, mark)
        assert is_terminate_request(DISCARD, True, [], 0)  # the same answer without a refusal: a request
    finally:
        driver.free()


def test_a_sweep_row_of_a_terminated_run_names_the_fmu_and_the_time(tmp_path):
    ssp = pack(tmp_path, "stair", {"m": stair_fmu(2)})
    experiment = {"parameter_set": None, "stop_time": STOP, "step_size": STEP, "output_interval": None,
                  "application": None, "metric_options": {}, "metrics": []}
    row = run_one(str(ssp), experiment, {})
    assert (row["status"], row["terminated_by"], row["time_reached"], row["error"]) == \
        ("terminated", "m", LAST_POINT * STEP, None)
    assert unfinished_line({**row, "run_index": 3}) == \
        "terminated  run 3: FMU 'm' asked to terminate; the run ended at t = 8.9 s"
