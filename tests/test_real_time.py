"""Paced runs (orchestrate.master.pacing, docs/real-time.md): every communication point waits
for its wall-clock deadline start + t / F, in the compiled loop and in the Python loop alike;
the lateness, the overruns and what the run does on one are recorded.

These tests are about timing, so they state margins: a paced run can never end before its
last deadline (a lower bound that holds on any machine), and it ends within MARGIN_S after
it on a machine not starved for seconds. The Hostile test FMU (tests/fmus/c/Hostile.c) makes
the overruns: in mode SLOW its steps from misbehave_time on take 0.1 s of wall time, two periods.
"""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import orchestrate
from orchestrate import api
from conftest import c_fmu_builder, run_cli
from orchestrate.errors import OrchestrateError
from orchestrate.master import kernel

#: How long after its last deadline a paced run may end: the FMU's instantiation, the results
#: and a late last point on a busy machine (2 cores shared by many processes)
MARGIN_S = 0.5
LOOPS = ["python", pytest.param("compiled", marks=pytest.mark.skipif(
    not kernel.available(), reason="no C compiler for the compiled loop"))]
#: The overrun case: 20 Hz, 10 steps, the last 5 (from t = 0.25 s) taking DELAY, two periods
PERIOD, STOP, SLOW_FROM, DELAY = 0.05, 0.5, 0.25, 0.1
#: Hostile's modes (tests/fmus/c/misbehave.h)
BEHAVE, SLOW = 0, 5


@pytest.fixture(scope="module")
def slow_fmu(tmp_path_factory):
    """Hostile (FMI 2.0): y = t; its steps from misbehave_time on take DELAY in mode SLOW."""
    return c_fmu_builder()("Hostile", tmp_path_factory.mktemp("slow_fmu"))


def paced(fmu, loop, factor=1.0, on_overrun="keep", slow=False, **options):
    return orchestrate.run(fmu, loop=loop, real_time_factor=factor, on_overrun=on_overrun,
                           start_values={"mode": SLOW if slow else BEHAVE, "misbehave_time": SLOW_FROM},
                           **options)


def assert_statistics_consistent(record, points):
    late = record["lateness_s"]
    assert record["points_paced"] == points
    assert 0.0 <= late["p50"] <= late["p99"] <= late["p99_9"] <= late["max"]


@pytest.mark.slow
@pytest.mark.parametrize("loop", LOOPS)
def test_a_paced_run_of_five_seconds_takes_five_seconds_of_wall_time(slow_fmu, loop):
    started = time.monotonic()
    run = paced(slow_fmu, loop, stop_time=5.0, step_size=0.01)
    wall = time.monotonic() - started
    assert run.status == "ok"
    assert 5.0 <= wall <= 5.0 + MARGIN_S
    record = run.statistics["real_time"]
    assert_statistics_consistent(record, 501)
    assert (record["factor"], record["on_overrun"], record["skipped_periods"]) == (1.0, "keep", 0)
    # the last point is never reached before its deadline: the achieved factor is at most 1
    assert 5.0 / (5.0 + MARGIN_S) <= record["achieved_factor"] <= 1.0 + 1e-6


@pytest.mark.parametrize("loop", LOOPS)
def test_a_factor_of_ten_takes_a_tenth_of_the_simulated_time(slow_fmu, loop):
    started = time.monotonic()
    run = paced(slow_fmu, loop, factor=10.0, stop_time=5.0, step_size=0.01)
    wall = time.monotonic() - started
    assert run.status == "ok"
    assert 0.5 <= wall <= 0.5 + MARGIN_S
    record = run.statistics["real_time"]
    assert_statistics_consistent(record, 501)
    assert 5.0 / (0.5 + MARGIN_S) <= record["achieved_factor"] <= 10.0 * (1 + 1e-6)


@pytest.mark.parametrize("loop", LOOPS)
def test_pacing_changes_no_result(slow_fmu, loop):
    unpaced = orchestrate.run(slow_fmu, loop=loop, stop_time=1.0, step_size=0.01)
    run = paced(slow_fmu, loop, factor=20.0, stop_time=1.0, step_size=0.01)
    assert np.array_equal(run.result.data, unpaced.result.data)
    assert "real_time" not in unpaced.statistics


@pytest.mark.parametrize("loop", LOOPS)
def test_steps_slower_than_the_period_are_counted_as_overruns(slow_fmu, loop):
    """Keep: each of the 5 slow steps ends after the next deadline, each one more period
    late than the one before (the schedule is kept: the last point is 5 periods late)."""
    started = time.monotonic()
    run = paced(slow_fmu, loop, slow=True, stop_time=STOP, step_size=PERIOD)
    wall = time.monotonic() - started
    record = run.statistics["real_time"]
    assert run.status == "ok"
    assert record["overruns"] == 5
    assert 5 * PERIOD <= record["lateness_s"]["max"] <= 5 * PERIOD + MARGIN_S / 2
    slowest = SLOW_FROM + 5 * DELAY  # the fast half on time, then five steps of DELAY back to back
    assert slowest <= wall <= slowest + MARGIN_S
    assert_statistics_consistent(record, 11)


@pytest.mark.parametrize("loop", LOOPS)
def test_skip_gives_up_the_missed_deadlines_and_keeps_the_phase(slow_fmu, loop):
    """Skip: a slow step ends one period and a little after the next deadline, so the point
    after it waits for the deadline two periods later: 5 overruns, 10 periods skipped, and
    every point, late ones included, then wakes at a deadline of the grid."""
    run = paced(slow_fmu, loop, on_overrun="skip", slow=True, stop_time=STOP, step_size=PERIOD)
    record = run.statistics["real_time"]
    assert run.status == "ok"
    assert (record["overruns"], record["skipped_periods"]) == (5, 10)
    assert record["lateness_s"]["max"] < PERIOD / 2
    # 0.5 s simulated over the fast half (0.25 s) and five slow steps of three periods each
    assert record["achieved_factor"] == pytest.approx(STOP / (SLOW_FROM + 5 * 3 * PERIOD), rel=0.05)
    assert_statistics_consistent(record, 11)


@pytest.mark.parametrize("loop", LOOPS)
def test_fail_ends_the_run_at_the_first_step_that_overran(slow_fmu, loop):
    run = paced(slow_fmu, loop, on_overrun="fail", slow=True, stop_time=STOP, step_size=PERIOD)
    assert run.status == "failed"
    assert run.error.startswith("real time: the step from t = 0.25 s to 0.3 s (step 6) ended ")
    assert run.error.endswith(" ms after its deadline (--on-overrun fail)")
    assert run.time_reached == SLOW_FROM
    assert list(run.result["time"]) == pytest.approx([k * PERIOD for k in range(6)])
    assert run.statistics["real_time"]["overruns"] == 1


def test_a_failed_paced_run_says_so_in_one_line_and_in_results_json(slow_fmu, tmp_path, capsys):
    code, out, err = run_cli(capsys, "run", slow_fmu, "--no-plot", "--output", tmp_path / "out", "--real-time",
                             "--on-overrun", "fail", "--stop-time", STOP, "--step-size", PERIOD,
                             "--set", f"mode={SLOW}", "--set", f"misbehave_time={SLOW_FROM}")
    assert code == 1
    errors = [line for line in err.splitlines() if line.startswith("orchestrate:")]
    assert len(errors) == 1 and "the step from t = 0.25 s to 0.3 s (step 6) ended" in errors[0]
    sidecar = json.loads((tmp_path / "out" / "results.json").read_text())
    assert (sidecar["status"], sidecar["rows"], sidecar["time_reached"]) == ("failed", 6, SLOW_FROM)
    assert sidecar["real_time"]["on_overrun"] == "fail"
    assert sidecar["real_time"]["overruns"] == 1
    assert "real time   factor 1 asked" in out


def test_the_progress_line_of_a_paced_run_shows_the_running_factor_twice_a_second(slow_fmu, capsys):
    from orchestrate.cli.run import PACED_REDRAW_S, progress_bar
    with api.planned(slow_fmu, stop_time=1.0, step_size=0.01) as plan:
        show = progress_bar(plan, paced=True)
        started = time.monotonic()
        for k in range(101):  # about 100 points a second of wall time, the pace of a factor of 1
            if k == 100:
                wall = time.monotonic() - started
            show(k, 100)
            time.sleep(0.01)
    lines = capsys.readouterr().err.split("\r")[1:]
    assert 2 <= len(lines) <= wall / PACED_REDRAW_S + 2  # the first, one each 0.5 s, the last
    assert "t = 1 s  real-time factor " in lines[-1]
    assert float(lines[-1].rsplit(" ", 1)[1]) == pytest.approx(1.0 / wall, rel=0.01)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the timer slack and time slice are Linux's")
def test_a_paced_run_sleeps_precisely_and_leaves_the_thread_as_it_found_it(slow_fmu):
    """Inside, the timer slack is 1 ns (Linux's default 50 us made the median lateness 70 us)
    and, where the machine's calls are known, the slice asked for is PACED_SLICE_NS; after the
    run both are what they were."""
    import ctypes
    import platform
    from orchestrate.master import pacing

    libc = ctypes.CDLL(None)

    calls = pacing.SCHED_ATTR_CALLS.get(platform.machine())

    def scheduling():
        attributes = pacing.SchedAttr()
        if calls is not None:
            libc.syscall(calls[1], 0, ctypes.byref(attributes), ctypes.sizeof(attributes), 0)
        return libc.prctl(pacing.PR_GET_TIMERSLACK, 0, 0, 0, 0), attributes.runtime

    def slice_can_be_set():  # setting the thread's own attributes again (a container may forbid the call)
        attributes = pacing.SchedAttr()
        return calls is not None and os.sched_getscheduler(0) == os.SCHED_OTHER \
            and libc.syscall(calls[1], 0, ctypes.byref(attributes), ctypes.sizeof(attributes), 0) == 0 \
            and pacing.set_attributes(libc, attributes)

    before = scheduling()
    with pacing.precise_sleeps(pacing.Pacing()):
        inside = scheduling()
    assert inside[0] == 1
    if before[1] and slice_can_be_set():  # a kernel that has slices (6.12 on) reports the thread's
        assert inside[1] == pacing.PACED_SLICE_NS
    paced(slow_fmu, "auto", factor=100.0, stop_time=0.1, step_size=0.01)
    assert scheduling() == before


def test_an_unpaced_run_records_no_real_time(slow_fmu, tmp_path):
    orchestrate.run(slow_fmu, stop_time=0.1, output=tmp_path / "out")
    assert json.loads((tmp_path / "out" / "results.json").read_text())["real_time"] is None


@pytest.mark.parametrize("factor", [0.0, -1.0, float("nan"), float("inf"), True])
def test_a_real_time_factor_must_be_a_finite_positive_number(slow_fmu, factor):
    with pytest.raises(OrchestrateError, match="real-time factor .*: give a finite number > 0"):
        orchestrate.run(slow_fmu, real_time_factor=factor)


def test_a_paced_run_longer_than_thirty_years_is_refused(slow_fmu):
    with pytest.raises(OrchestrateError, match=r"real-time factor 1e-09: the run would take 1e\+10 s of wall time"):
        orchestrate.run(slow_fmu, real_time_factor=1e-9, stop_time=10.0)


def test_on_overrun_names_its_choices(slow_fmu):
    with pytest.raises(OrchestrateError, match="on overrun 'wait': choose from keep, skip, fail"):
        orchestrate.run(slow_fmu, real_time_factor=1.0, on_overrun="wait")


def test_on_overrun_without_a_paced_run_is_refused(slow_fmu, capsys):
    code, _, err = run_cli(capsys, "run", slow_fmu, "--no-plot", "--on-overrun", "skip")
    assert code == 1
    assert "--on-overrun is for a paced run: give --real-time or --real-time-factor F" in err


def test_the_adaptive_scheme_is_not_paced(toy_fmus):
    """It rolls the FMUs back to repeat a step, which the wall clock (or a plant beyond it) cannot."""
    with pytest.raises(OrchestrateError, match="a paced run .* takes a fixed-step scheme: the adaptive scheme"):
        orchestrate.run(toy_fmus["Gain"], real_time_factor=1.0, algorithm="adaptive", stop_time=0.1)


@pytest.mark.slow
@pytest.mark.parametrize("loop", LOOPS)
@pytest.mark.parametrize("stop", [signal.SIGINT, signal.SIGTERM], ids=lambda s: signal.Signals(s).name)
def test_a_signal_stops_a_paced_run_at_once_with_its_rows_and_statistics(slow_fmu, tmp_path, loop, stop):
    """A paced run of 60 s at 1 Hz sleeps almost all the time: the signal cuts the sleep short,
    the run ends "interrupted" at the next point, its rows and its statistics kept."""
    output = tmp_path / "out"
    process = subprocess.Popen([sys.executable, "-m", "orchestrate", "run", str(slow_fmu), "--no-plot",
                                "--output", str(output), "--real-time", "--stop-time", "60", "--step-size", "1"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               env={**os.environ, "ORCHESTRATE_LOOP": loop})
    try:
        deadline = time.monotonic() + 60
        while not (output / "results.json").is_file() and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(1.5)  # points 0 and 1 paced, well into the sleep before point 2
        sent = time.monotonic()
        process.send_signal(stop)
        _, stderr = process.communicate(timeout=30)
        stopped_after = time.monotonic() - sent
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert process.returncode == 128 + stop
    assert stopped_after < 1.0 + MARGIN_S  # not at the next deadline, up to a second later
    sidecar = json.loads((output / "results.json").read_text())
    assert sidecar["status"] == "interrupted"
    assert sidecar["time_reached"] == sidecar["rows"] - 1 >= 1
    assert sidecar["real_time"]["points_paced"] == sidecar["rows"] - 1  # the last point ran unpaced
