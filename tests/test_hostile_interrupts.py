"""Interrupts (docs/guarantees.md): SIGINT and SIGTERM end a run of the Python (pythonfmu) or
native FMUs as "interrupted", exit code 130 / 143, every row up to the point reached kept,
that point in results.json, the temporary folder gone, no FMU blamed, no crash at exit.

What an unguarded master does: Ctrl-C during a run of the Python FMUs is reported in 12 of
15 tries as "FMU 'plant': fmi2DoStep returned fmi2Fatal ... KeyboardInterrupt", and 4 of 15 end
in a segmentation fault. Repeated trials here, few and short (benchmarks/interrupt_trials.py
runs many)."""

import json
import os
import signal
import subprocess
import sys
import threading
import time

import matplotlib.image as matplotlib_image
import numpy as np
import pytest

from signalled_runs import interrupt_trial
from conftest import GAIN, write_ssd
from orchestrate import api
from orchestrate.errors import OrchestrateError
from orchestrate.results import read_results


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
@pytest.mark.slow
def test_python_fmus_interrupted_in_repeated_trials_end_cleanly(python_ssp, tmp_path, signal_name, trials):
    for trial in range(trials):
        assert_clean(interrupt_trial(python_ssp, signal_name, tmp_path / f"{trial}", stop_time=600))


@pytest.mark.slow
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


@pytest.mark.slow
def test_a_signal_while_the_figures_are_drawn_ends_in_one_line_and_a_sidecar_of_what_was_drawn(python_ssp,
                                                                                              tmp_path):
    """Ctrl-C (to the whole process group, as a terminal sends it) once
    the run has reached its stop time and the figures are being drawn."""
    for attempt in range(3):  # the figures take seconds; the signal could come after them
        output = tmp_path / f"out{attempt}"
        process = subprocess.Popen([sys.executable, "-m", "orchestrate.cli", "run", str(python_ssp),
                                    "--stop-time", "20", "--output", str(output)], stdout=subprocess.PIPE,
                                   stderr=subprocess.PIPE, text=True, start_new_session=True)
        sidecar = output / "results.json"
        while process.poll() is None and not (sidecar.is_file() and '"status": "ok"' in sidecar.read_text()):
            time.sleep(0.01)  # "ok" is written when the rows are all there, before the figures
        os.killpg(process.pid, signal.SIGINT)
        out, err = process.communicate(timeout=300)
        if process.returncode != 0:
            break
    assert process.returncode == 130, err
    assert err.strip().splitlines()[-1] == "orchestrate: error: interrupted by SIGINT while drawing the figures"
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert "status      interrupted" in out  # the summary is printed
    described = json.loads(sidecar.read_text())
    assert described["status"] == "interrupted" and described["time_reached"] == 20.0
    drawn = sorted(p.name for p in output.glob("*.png"))
    assert sorted(described["figures"]) == drawn and len(drawn) < 4
    for name in drawn:  # each figure drawn is whole
        assert matplotlib_image.imread(output / name).ndim == 3
    columns, data = read_results(output / "results.csv")
    assert described["rows"] == len(data) and data[-1, 0] == 20.0


def test_a_signal_while_the_results_are_closed_ends_the_run_interrupted_with_every_row(tmp_path, toy_fmus,
                                                                                      monkeypatch):
    from orchestrate.results import writers
    folder = write_ssd(tmp_path / "short", toy_fmus, {"a": ("Gain", GAIN)}, [], experiment=(0.0, 2.0, 0.5))
    finish = writers.CsvWriter.finish

    def signalled_while_closing(writer):
        os.kill(os.getpid(), signal.SIGTERM)  # the run is over: its last rows are being written
        finish(writer)
    monkeypatch.setattr(writers.CsvWriter, "finish", signalled_while_closing)
    run = api.run(folder, output=tmp_path / "out")
    assert run.status == "interrupted" and run.signal_number == signal.SIGTERM
    assert run.error == "interrupted by SIGTERM at t = 2 s while writing the results"
    described = json.loads((tmp_path / "out" / "results.json").read_text())
    assert described["status"] == "interrupted" and described["time_reached"] == 2.0
    columns, data = read_results(tmp_path / "out" / "results.csv")
    assert described["rows"] == len(data) == 5 and list(data[:, 0]) == [0.0, 0.5, 1.0, 1.5, 2.0]


class SignalsItselfWhenDropped:
    """An object whose __del__ receives a signal: the handler's exception is raised inside
    __del__, where Python prints it and goes on ("Exception ignored in")."""

    def __init__(self, signal_number):
        self.signal_number = signal_number

    def __del__(self):
        os.kill(os.getpid(), self.signal_number)
        time.sleep(0.01)  # the handler runs here, in the main thread, inside __del__


@pytest.mark.parametrize("signal_number", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_swallowed_in_a_destructor_still_ends_the_command_interrupted(signal_number, monkeypatch):
    """A dask Future's __del__ once took a sweep's SIGTERM: the sweep went on and exited 0.
    The command's block raises the signal again when it ends."""
    from orchestrate import interrupts
    swallowed = []
    monkeypatch.setattr(sys, "unraisablehook", lambda unraisable: swallowed.append(unraisable.exc_type))
    handlers = {number: signal.getsignal(number) for number in interrupts.SIGNALS}
    with pytest.raises(interrupts.Interrupted) as interrupted:
        with interrupts.raise_on_signals():
            SignalsItselfWhenDropped(signal_number)  # dropped at once
    assert swallowed == [{signal.SIGTERM: interrupts.Interrupted, signal.SIGINT: KeyboardInterrupt}[signal_number]]
    assert interrupted.value.signal_number == signal_number
    assert {number: signal.getsignal(number) for number in interrupts.SIGNALS} == handlers
    with interrupts.raise_on_signals():  # a block without a signal ends as it ends
        pass
