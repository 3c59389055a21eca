"""Threads of the compiled loop (orchestrate.master.loop.thread_count, kernel/step_loop.c):
groups of FMUs no connection joins (a fleet's vehicles) run whole blocks of points in
threads of their own, in every scheme; one group's FMUs step a point in parallel where
nothing moves between their steps; either way the results are bit-identical to one thread,
a failure is the one the sequential loop meets first, and FMUs that must not share a
process's threads run in the caller's alone."""

import re
import zipfile

import numpy as np
import pytest

import orchestrate
from auv_cosim.fleet import fleet_system
from conftest import FAILING, parameter_bindings_xml, write_ssd
from orchestrate.errors import OrchestrateError
from orchestrate.master import FmuFailed, kernel, simulate
from orchestrate.master.kernel import fmu_groups, thread_groups, thread_slices
from orchestrate.master.plan import make_plan
from orchestrate.results import file_writer
from orchestrate.ssp.reader import open_system
from orchestrate.ssp.writer import write_ssp

pytestmark = pytest.mark.skipif(not kernel.available(), reason="no C compiler for the compiled loop")
STOP_TIME = 2.0


@pytest.fixture(scope="module")
def fleet_of_three(native_fmus, tmp_path_factory):
    fmus = {"plant": native_fmus["AuvPlant_native"], "controller": native_fmus["SpController_native"]}
    return write_ssp(fleet_system(3, fmus), tmp_path_factory.mktemp("fleet") / "fleet.ssp")


def once_per_process(fmu, folder):
    """A copy of ``fmu`` whose modelDescription declares canBeInstantiatedOnlyOncePerProcess."""
    copy = folder / fmu.name
    with zipfile.ZipFile(fmu) as source, zipfile.ZipFile(copy, "w", zipfile.ZIP_DEFLATED) as target:
        for entry in source.infolist():
            data = source.read(entry)
            if entry.filename == "modelDescription.xml":
                data, count = re.subn(rb'canBeInstantiatedOnlyOncePerProcess="false"',
                                      b'canBeInstantiatedOnlyOncePerProcess="true"', data)
                # one attribute per interface the FMU carries (CoSimulation, ModelExchange)
                assert count == len(re.findall(rb"<(?:CoSimulation|ModelExchange)\b", data))
            target.writestr(entry, data)
    return copy


@pytest.mark.parametrize("algorithm", ["default", "jacobi", "gauss-seidel"])
def test_a_fleet_run_by_two_threads_gives_the_bits_of_one(fleet_of_three, algorithm):
    one = orchestrate.run(fleet_of_three, stop_time=STOP_TIME, algorithm=algorithm, loop="compiled", threads=1)
    two = orchestrate.run(fleet_of_three, stop_time=STOP_TIME, algorithm=algorithm, loop="compiled", threads=2)
    assert (one.statistics["threads"], two.statistics["threads"]) == (1, 2)
    assert two.statistics["parallel"] == "groups"
    assert one.result.columns == two.result.columns
    assert np.array_equal(one.result.data, two.result.data)


def test_a_paced_fleet_is_not_run_by_groups_and_paces_every_point(fleet_of_three):
    """Groups run blocks of points on their own, which no deadline would hold: a paced run
    keeps its points in the caller's thread, each one waiting for its deadline."""
    paced = orchestrate.run(fleet_of_three, stop_time=0.5, loop="compiled", threads=2, real_time_factor=5.0)
    one = orchestrate.run(fleet_of_three, stop_time=0.5, loop="compiled", threads=1)
    assert paced.statistics.get("parallel") != "groups"
    assert paced.statistics["real_time"]["points_paced"] == len(one.result.data)
    assert np.array_equal(one.result.data, paced.result.data)


def test_the_default_system_stepped_by_two_threads_gives_the_bits_of_one(native_ssps):
    """One plant and its controller: one group, whose two FMUs step each point in parallel."""
    one = orchestrate.run(native_ssps["auv_sp_native"], stop_time=STOP_TIME, loop="compiled", threads=1)
    two = orchestrate.run(native_ssps["auv_sp_native"], stop_time=STOP_TIME, loop="compiled", threads=2)
    assert (two.statistics["threads"], two.statistics["parallel"]) == (2, "points")
    assert np.array_equal(one.result.data, two.result.data)


def test_gauss_seidel_of_one_group_steps_in_one_thread_whatever_is_asked(native_ssps):
    """Each FMU's inputs come from the steps just before it: its steps are not independent."""
    run = orchestrate.run(native_ssps["auv_sp_native"], stop_time=0.1, algorithm="gauss-seidel", loop="compiled",
                          threads=2)
    assert run.statistics["threads"] == 1


def test_the_groups_are_the_fmus_no_connection_joins_shared_in_runs_of_about_as_many():
    class Instance:
        pass
    fmus = [Instance() for _ in range(6)]

    class Stage:
        moves = [(None, 0, None, 0, 1.0, 0.0, type("P", (), {"instance": fmus[a]}),
                  type("P", (), {"instance": fmus[b]}), None) for a, b in ((0, 3), (3, 0), (4, 2))]
    groups = fmu_groups([Stage()], [(fmu, None) for fmu in fmus])
    assert groups == [[0, 3], [1], [2, 4], [5]]
    assert thread_groups(groups, set(), 2) == [[0, 1, 3], [2, 4, 5]]
    assert thread_groups(groups, {5}, 2) == [[0, 3, 5], [1, 2, 4]]
    assert thread_groups([[0, 1]], set(), 2) == [[0, 1]]


def failing_groups(folder, fmus, fail_times, overflow=False):
    """Failing FMUs 'a', 'b', ... (each a group of its own) failing from ``fail_times``; with
    ``overflow`` a last group where 'src'.y = t reaches 'dst' times 1e308: inf at t = 2 s."""
    names = list("abcdefgh"[:len(fail_times)]) + (["src", "dst"] if overflow else [])
    components = {name: ("Failing", FAILING + [("u", "input", "s")]) for name in names}
    bindings = parameter_bindings_xml(inline=[("times", {f"{name}.fail_time": time for name, time
                                                         in zip(names, fail_times)})])
    connections = [("src.y", "dst.u", 1e308, 0.0)] if overflow else []
    return write_ssd(folder, fmus, components, connections, experiment=(0.0, 10.0, 0.5),
                     system_bindings=bindings)


def run_with(folder, results, threads, algorithm="jacobi"):
    """(results file bytes, (the FmuFailed message, its time) or None, the threads used)."""
    statistics, message = {}, None
    with open_system(folder) as system:
        plan = make_plan(system, algorithm=algorithm)
        writer = file_writer(results)
        try:
            simulate(plan, writer, statistics=statistics, loop="compiled", threads=threads)
        except FmuFailed as error:
            message = (str(error), error.time)
        finally:
            writer.close()
    return results.read_bytes(), message, (statistics["threads"], statistics.get("parallel"))


@pytest.mark.parametrize("fail_times, overflow, failed, at", [
    ((2.0, 100.0, 100.0, 2.0), False, "a", 2.0),     # the same point in both threads: the first in order
    ((3.0, 100.0, 100.0, 1.5), False, "d", 1.5),     # the second thread's, earlier
    ((2.0, 100.0), True, "src", 2.0),                # moved at the point, before the first thread's step
])
def test_a_failure_in_groups_run_by_threads_is_the_one_the_sequential_loop_meets_first(
        toy_fmus, tmp_path, fail_times, overflow, failed, at):
    folder = failing_groups(tmp_path / "groups", toy_fmus, fail_times, overflow)
    one = run_with(folder, tmp_path / "one.csv", 1)
    two = run_with(folder, tmp_path / "two.csv", 2)
    assert two[2] == (2, "groups") and one[2] == (1, None)
    assert two[:2] == one[:2]
    message, time = one[1]
    assert message.startswith(f"FMU '{failed}': ") and time == at


def test_an_fmu_that_declares_one_instance_per_process_steps_in_the_callers_thread(native_fmus, tmp_path):
    fmus = {"plant": once_per_process(native_fmus["AuvPlant_native"], tmp_path),
            "controller": once_per_process(native_fmus["SpController_native"], tmp_path)}
    ssp = write_ssp(fleet_system(3, fmus), tmp_path / "once.ssp")
    assert orchestrate.run(ssp, stop_time=0.1, loop="compiled", threads=2).statistics["threads"] == 1


def test_fmus_that_declare_one_instance_per_process_go_together_to_the_callers_slice():
    assert thread_slices(6, {1, 4}, 2) == [[1, 4, 0], [2, 3, 5]]
    assert thread_slices(5, set(), 2) == [[0, 1, 2], [3, 4]]
    assert thread_slices(2, {0, 1}, 2) == [[0, 1]]


def test_a_pythonfmu_fleet_steps_in_one_thread(project_fmus, tmp_path):
    """pythonfmu's doStep runs Python, which one lock serializes: it never steps in a thread."""
    fmus = {"plant": project_fmus["AuvPlant"], "controller": project_fmus["SpController"]}
    ssp = write_ssp(fleet_system(2, fmus, fmi="python"), tmp_path / "python_fleet.ssp")
    assert orchestrate.run(ssp, stop_time=0.05, loop="compiled", threads=2).statistics["threads"] == 1


def test_threads_must_be_a_whole_number_from_one(fleet_of_three):
    with pytest.raises(OrchestrateError, match="not a number of threads"):
        orchestrate.run(fleet_of_three, stop_time=0.1, loop="compiled", threads=0)


def test_the_command_line_runs_a_fleet_with_the_threads_asked_and_refuses_zero_threads(
        fleet_of_three, capsys, tmp_path):
    from conftest import run_cli
    from orchestrate.results import load_result
    code, _, err = run_cli(capsys, "run", fleet_of_three, "--stop-time", "0.5", "--threads", "2", "--no-plot",
                           "--variables", "plant_000.x,plant_002.x", "--output", tmp_path / "two")
    assert code == 0, err
    code, _, err = run_cli(capsys, "run", fleet_of_three, "--stop-time", "0.5", "--threads", "1", "--no-plot",
                           "--variables", "plant_000.x,plant_002.x", "--output", tmp_path / "one")
    assert code == 0, err
    assert np.array_equal(load_result(tmp_path / "two" / "results.csv").data,
                          load_result(tmp_path / "one" / "results.csv").data)
    with pytest.raises(SystemExit) as refused:
        run_cli(capsys, "run", fleet_of_three, "--threads", "0")
    assert refused.value.code == 2
    assert "argument --threads: '0' is not a number of threads (1 or more)" in capsys.readouterr().err
