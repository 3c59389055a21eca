"""Interrupts (docs/guarantees.md): SIGINT and SIGTERM end a run of the Python (pythonfmu) or
native FMUs as "interrupted", exit code 130 / 143, every row up to the point reached kept,
that point in results.json, the temporary folder gone, no FMU blamed, no crash at exit.

What an unguarded master does: Ctrl-C during a run of the Python FMUs is reported in 12 of
15 tries as "FMU 'plant': fmi2DoStep returned fmi2Fatal ... KeyboardInterrupt", and 4 of 15 end
in a segmentation fault. Repeated trials here, few and short (benchmarks/interrupt_trials.py
runs many)."""

import os
import signal
import threading

import numpy as np
import pytest

from signalled_runs import interrupt_trial
from conftest import GAIN, write_ssd
from orchestrate import api
from orchestrate.errors import OrchestrateError


@pytest.fixture(scope="module")
def python_ssp(project_fmus, tmp_path_factory):
    from auv_cosim.systems import write_auv_ssp
    return write_auv_ssp("auv_sp", project_fmus, tmp_path_factory.mktemp("python_ssp") / "auv_sp.ssp")


@pytest.fixture(scope="module")
def native_ssp(tmp_path_factory):
    from auv_cosim.native_build import build_native_fmu
    from auv_cosim.systems import write_auv_ssp
    folder = tmp_path_factory.mktemp("native_ssp")
    try:
        fmus = {name: build_native_fmu(name, 2, folder) for name in ("AuvPlant", "SpController")}
    except OrchestrateError as error:
        pytest.skip(f"no native FMUs here: {error}")
    return write_auv_ssp("auv_sp", fmus, folder / "auv_sp_native.ssp")


def assert_clean(trial):
    assert trial.problems() == [], (trial.problems(), trial.stderr[-2000:])


@pytest.mark.parametrize("signal_name, trials", [("SIGINT", 3), ("SIGTERM", 2)])
def test_python_fmus_interrupted_in_repeated_trials_end_cleanly(python_ssp, tmp_path, signal_name, trials):
    for trial in range(trials):
        assert_clean(interrupt_trial(python_ssp, signal_name, tmp_path / f"{trial}", stop_time=600))


def test_python_fmus_interrupted_in_the_python_loop_end_cleanly(python_ssp, tmp_path):
    assert_clean(interrupt_trial(python_ssp, "SIGINT", tmp_path, stop_time=600,
                                 environment={"ORCHESTRATE_LOOP": "python"}))


@pytest.mark.parametrize("signal_name", ["SIGINT", "SIGTERM"])
def test_native_fmus_interrupted_in_repeated_trials_end_cleanly(native_ssp, tmp_path, signal_name):
    for trial in range(2):
        # 600 s of simulated time take the native FMUs a fifth of a second: run longer
        assert_clean(interrupt_trial(native_ssp, signal_name, tmp_path / f"{trial}", stop_time=100000))


def test_an_interrupted_adaptive_run_ends_cleanly(native_ssp, tmp_path):
    assert_clean(interrupt_trial(native_ssp, "SIGTERM", tmp_path, stop_time=100000,
                                 options=["--algorithm", "adaptive", "--max-step", "0.01"]))


def test_the_api_returns_an_interrupted_run_and_restores_the_handlers(tmp_path, toy_fmus):
    folder = write_ssd(tmp_path / "long", toy_fmus, {"a": ("Gain", GAIN)}, [], experiment=(0.0, 1e6, 0.5))
    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    rows_seen = []

    def progress(k, steps):
        if k == 500:  # well into the run: the signal comes from this very process
            rows_seen.append(k)
            threading.Thread(target=os.kill, args=(os.getpid(), signal.SIGINT)).start()
    run = api.run(folder, output=tmp_path / "out", progress=progress)
    assert run.status == "interrupted" and run.signal_number == signal.SIGINT
    assert run.error == f"interrupted by SIGINT at t = {run.time_reached:g} s"
    assert run.time_reached == run.result.time[-1] and len(run.result.time) > 500
    assert np.array_equal(run.result.time, 0.5 * np.arange(len(run.result.time)))
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before


def test_native_fmus_with_a_long_output_interval_stop_at_once(native_ssp, tmp_path):
    # a row every 10^5 steps: 1000 rows a block would be the whole run of 10^8 steps
    trial = interrupt_trial(native_ssp, "SIGTERM", tmp_path, stop_time=1e6,
                            options=["--output-interval", "1000"], running_for=1.0)
    assert trial.returncode == 143 and trial.sidecar["status"] == "interrupted", trial.stderr
    # a second or so in: the native FMUs make some 10^5 steps a second (10^3 s simulated)
    assert trial.sidecar["time_reached"] < 1e5 and trial.leftovers == []
