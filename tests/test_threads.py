"""Threads of the compiled loop (orchestrate.master.loop.thread_count, kernel/step_loop.c's
pool): the FMUs of a point step in parallel where nothing moves between their steps, with
results bit-identical to one thread; FMUs that must not share a process's threads step in
the caller's alone."""

import re
import zipfile

import numpy as np
import pytest

import orchestrate
from auv_cosim.fleet import fleet_system
from orchestrate.errors import OrchestrateError
from orchestrate.master import kernel
from orchestrate.master.kernel import thread_slices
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


@pytest.mark.parametrize("algorithm", ["default", "jacobi"])
def test_a_fleet_stepped_by_two_threads_gives_the_bits_of_one(fleet_of_three, algorithm):
    one = orchestrate.run(fleet_of_three, stop_time=STOP_TIME, algorithm=algorithm, loop="compiled", threads=1)
    two = orchestrate.run(fleet_of_three, stop_time=STOP_TIME, algorithm=algorithm, loop="compiled", threads=2)
    assert (one.statistics["threads"], two.statistics["threads"]) == (1, 2)
    assert one.result.columns == two.result.columns
    assert np.array_equal(one.result.data, two.result.data)


def test_the_default_system_stepped_by_two_threads_gives_the_bits_of_one(native_ssps):
    one = orchestrate.run(native_ssps["auv_sp_native"], stop_time=STOP_TIME, loop="compiled", threads=1)
    two = orchestrate.run(native_ssps["auv_sp_native"], stop_time=STOP_TIME, loop="compiled", threads=2)
    assert two.statistics["threads"] == 2
    assert np.array_equal(one.result.data, two.result.data)


def test_gauss_seidel_steps_in_one_thread_whatever_is_asked(fleet_of_three):
    """Each FMU's inputs come from the steps just before it: its steps are not independent."""
    run = orchestrate.run(fleet_of_three, stop_time=0.1, algorithm="gauss-seidel", loop="compiled", threads=2)
    assert run.statistics["threads"] == 1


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
