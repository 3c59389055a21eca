"""The relay (orchestrate/master/isolation/relay.h, docs/guarantees.md): where every FMU of a
fixed-step point is isolated, the workers run blocks of points themselves and pass each other
the moved values while the master sleeps. It is one more way to make the very calls the
master makes: its runs give the bits of the run in process and of the master-carried exchange
(ORCHESTRATE_ISOLATION_RELAY=0), and its failures (an FMU's status, a crash, exit() or hang in
any call, a value a connection overflows, an interrupt) give the same line, status and rows.
By default it relays only where each worker can have a core; the tests set
ORCHESTRATE_ISOLATION_RELAY=1, which relays however many FMUs share the cores."""

import os

import numpy as np
import pytest

import orchestrate
from conftest import parameter_bindings_xml, write_ssd
from orchestrate.cli import main as orchestrate_main
from orchestrate.master import isolation
from test_hostile_gets_and_sets import hostile_ssp
from test_hostile_interrupts import assert_clean, native_ssp  # noqa: F401  (a fixture)
from test_threads import failing_groups
from signalled_runs import interrupt_trial

pytestmark = pytest.mark.skipif(isolation.unavailable_reason() is not None,
                                reason=str(isolation.unavailable_reason()))

EXIT, NULL_WRITE, SPIN, REFUSE = 1, 3, 4, 6
IN_DO_STEP, IN_GET, IN_SET = 0, 1, 2


def carried_and_relayed(monkeypatch, system, **options):
    """The run in process, isolated with the master carrying the values, and relayed."""
    in_process = orchestrate.run(system, **options)
    monkeypatch.setenv("ORCHESTRATE_ISOLATION_RELAY", "0")
    carried = orchestrate.run(system, isolate=True, **options)
    monkeypatch.setenv("ORCHESTRATE_ISOLATION_RELAY", "1")  # relayed however many FMUs share the cores
    relayed = orchestrate.run(system, isolate=True, **options)
    assert "relayed" not in carried.statistics and relayed.statistics.get("relayed") is True
    return in_process, carried, relayed


def same_outcome(*runs):
    first = runs[0]
    for run in runs[1:]:
        assert (run.status, run.error, run.time_reached) == (first.status, first.error, first.time_reached)
        assert run.result.columns == first.result.columns
        assert np.array_equal(run.result.data, first.result.data, equal_nan=True)


@pytest.mark.parametrize("system, scheme", [("auv_sp_native", "default"), ("auv_sp_native", "jacobi"),
                                            ("auv_sp_fmi3", "default")])
def test_relayed_workers_give_the_bits_of_the_run_in_process_and_of_the_carried_exchange(system, scheme,
                                                                                        monkeypatch):
    runs = carried_and_relayed(monkeypatch, system, algorithm=scheme, stop_time=30.0)
    assert runs[0].status == "ok" and len(runs[0].result.time) == 3001
    same_outcome(*runs)


def test_a_relayed_run_of_many_blocks_and_a_sparse_output_keeps_the_rows_of_the_run_in_process(monkeypatch):
    # 60000 points: 60 blocks; an output interval of 7 steps: rows at k = 0, 7, ... and the last
    runs = carried_and_relayed(monkeypatch, "auv_sp_native", stop_time=600.0, output_interval=0.07)
    assert len(runs[0].result.time) == 60000 // 7 + 2
    same_outcome(*runs)


@pytest.mark.parametrize("fail_times, overflow", [((3.0, 1.5, 4.0), True), ((3.0, 4.0), True),
                                                  ((2.5, 2.5), False)],
                         ids=["a status first", "an overflowing move first", "two at one point"])
def test_relayed_workers_that_fail_apart_report_the_failure_the_sequential_loop_meets_first(
        fail_times, overflow, toy_fmus, tmp_path, monkeypatch):
    """Groups no connection joins run apart in the relay; 'src'.y = t reaches 'dst' times
    1e308, inf at t = 2 s. The first failure in the order of the sequential loop is the one
    reported, with the rows up to it, as in process."""
    system = failing_groups(tmp_path / "groups", toy_fmus, fail_times, overflow)
    runs = carried_and_relayed(monkeypatch, system)
    assert runs[0].status in ("failed", "diverged")
    same_outcome(*runs)


@pytest.mark.parametrize("mode, misbehave_in, wiring", [
    (NULL_WRITE, IN_DO_STEP, "needed"), (EXIT, IN_GET, "needed"), (NULL_WRITE, IN_GET, "recorded"),
    (REFUSE, IN_SET, "recorded"), (SPIN, IN_DO_STEP, "recorded")])
def test_a_relayed_worker_lost_or_refusing_in_any_call_fails_the_run_as_the_carried_exchange_does(
        mode, misbehave_in, wiring, hostile_fmus, tmp_path, monkeypatch):
    """A hostile FMU connected to a calm one misbehaves from t = 2.5 s in its doStep, its get
    of y or its set of u: the relayed run names the same call at the same time, with the same
    rows, as the master-carried one (whose messages test_hostile_gets_and_sets pins)."""
    ssp = hostile_ssp(tmp_path, hostile_fmus["2.0"], mode, misbehave_in, wiring)
    monkeypatch.setenv("ORCHESTRATE_ISOLATION_RELAY", "0")
    carried = orchestrate.run(ssp, isolate=True, call_timeout=1.0)
    monkeypatch.setenv("ORCHESTRATE_ISOLATION_RELAY", "1")
    relayed = orchestrate.run(ssp, isolate=True, call_timeout=1.0)
    assert relayed.statistics.get("relayed") is True and "relayed" not in carried.statistics
    assert carried.status != "ok" and "t = 2.5 s" in carried.error
    same_outcome(carried, relayed)


def test_a_connection_that_overflows_between_relayed_workers_quotes_the_value_the_worker_had(
        toy_fmus, tmp_path, monkeypatch):
    """The overflowing value lives in the source's worker: the message quotes it, as in process."""
    system = failing_groups(tmp_path / "overflow", toy_fmus, (9.0,), overflow=True)
    in_process, _, relayed = carried_and_relayed(monkeypatch, system)
    assert "'y' = 2.0 overflows to inf" in relayed.error, relayed.error
    same_outcome(in_process, relayed)


def test_relayed_workers_interrupted_end_cleanly_with_every_row_up_to_the_point_reached(native_ssp, tmp_path):
    trial = interrupt_trial(native_ssp, "SIGINT", tmp_path, stop_time=100000, options=["--isolate"],
                            environment={"ORCHESTRATE_ISOLATION_RELAY": "1"})
    assert_clean(trial)
    assert trial.sidecar["status"] == "interrupted"


def test_a_relayed_feedthrough_chain_moves_each_value_through_its_transformation(toy_fmus, tmp_path, monkeypatch):
    """Three Gain3 FMUs (y = k u) in a chain, each link scaled: the moves of one stage from
    one worker into the next, with their factor and offset, as in process."""
    components = {name: ("Gain3", [("u", "input"), ("y", "output")]) for name in ("a", "b", "c")}
    bindings = parameter_bindings_xml(inline=[("gains", {"a.k": 2.0, "b.k": -0.5, "c.k": 3.0})])
    system = write_ssd(tmp_path / "chain", toy_fmus, components,
                       [("a.y", "b.u", 1.5, 0.25), ("b.y", "c.u", -2.0, 1.0), ("c.y", "a.u", 0.1, 1.0)],
                       experiment=(0.0, 5.0, 0.01), system_bindings=bindings)
    runs = carried_and_relayed(monkeypatch, system, algorithm="jacobi")
    assert runs[0].status == "ok"
    same_outcome(*runs)


def test_what_a_relayed_fmu_logged_before_its_worker_crashed_is_shown_before_the_failure(
        hostile_fmus, tmp_path, monkeypatch, capfd):
    """'hostile' warns at t = 2.1 s and crashes at 2.5 s, both in one block of the relay (2000 .. 2999): its
    warning still reaches the master (the worker leaves what was logged in the shared region
    before each call), ahead of the failure, as where the master carries the values."""
    ssp = tmp_path / "warns.ssp"
    assert orchestrate_main(["pack", str(ssp), "--component", f"hostile={hostile_fmus['2.0']}",
                             "--component", f"calm={hostile_fmus['2.0']}", "--connect", "hostile.y=calm.u",
                             "--stop-time", "10", "--step-size", "0.001",
                             "--parameter", f"run:hostile.mode={NULL_WRITE}",
                             "--parameter", "run:hostile.misbehave_time=2.5",
                             "--parameter", "run:hostile.warn_time=2.1"]) == 0
    capfd.readouterr()
    shown = {}
    for relay in ("0", "1"):
        monkeypatch.setenv("ORCHESTRATE_ISOLATION_RELAY", relay)
        run = orchestrate.run(ssp, isolate=True)
        assert run.status == "failed" and "crashed" in run.error
        shown[relay] = [line for line in capfd.readouterr().err.splitlines() if line.startswith("[hostile]")]
    assert shown["1"] == shown["0"] == ["[hostile] Warning: fmi2DoStep: warned once at warn_time"]


def test_by_default_isolated_fmus_relay_only_where_each_worker_can_have_a_core(monkeypatch):
    from orchestrate.master.kernel import relay_wanted
    cores = len(os.sched_getaffinity(0))
    monkeypatch.delenv("ORCHESTRATE_ISOLATION_RELAY", raising=False)
    assert relay_wanted(cores) and not relay_wanted(cores + 1)
    monkeypatch.setenv("ORCHESTRATE_ISOLATION_RELAY", "1")
    assert relay_wanted(cores + 1)
    monkeypatch.setenv("ORCHESTRATE_ISOLATION_RELAY", "0")
    assert not relay_wanted(1)
