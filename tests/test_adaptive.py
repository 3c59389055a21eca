"""The adaptive communication step (--algorithm adaptive): step doubling with rollback
through FMU state, error control within the step bounds."""

import json

import numpy as np
import pytest

from fmpy_loop import MEASURED, Instance
from auv_cosim.systems import write_auv_ssp
from orchestrate.cli import main
from auv_cosim.reference import reference_closed_loop
from orchestrate.results import read_results


@pytest.fixture(scope="module")
def auv_sp(project_fmus, tmp_path_factory):
    return write_auv_ssp("auv_sp", project_fmus, tmp_path_factory.mktemp("adaptive") / "auv_sp.ssp")


def run_adaptive(ssp, output, *options):
    code = main(["run", str(ssp), "--algorithm", "adaptive", "--no-plot", "--output", str(output),
                 *map(str, options)])
    assert code == 0
    columns, data = read_results(output / "results.csv")
    sidecar = json.loads((output / "results.json").read_text())
    return columns, data, sidecar["adaptive"]


def replay_half_steps(project_fmus, times):
    """Each accepted step [a, b] as the two half steps the master kept, by hand with fmpy."""
    plant = Instance(project_fmus["AuvPlant"], "plant")
    control = Instance(project_fmus["SpController"], "controller")
    plant.initialize()
    control.initialize()
    measured = ([plant.references[n] for n in MEASURED], [control.references[n] for n in MEASURED])
    torques = ([control.references[n] for n in ("tau_q", "tau_r")],
               [plant.references[n] for n in ("tau_q", "tau_r")])

    def move():
        control.slave.setReal(measured[1], plant.slave.getReal(measured[0]))
        plant.slave.setReal(torques[1], control.slave.getReal(torques[0]))

    states = [plant.slave.getReal(measured[0])]
    for a, b in zip(times, times[1:]):
        half = 0.5 * (b - a)
        for start in (a, a + half):
            move()
            plant.slave.doStep(start, half)
            control.slave.doStep(start, half)
        states.append(plant.slave.getReal(measured[0]))
    return np.array(states)


def test_rejected_steps_are_rolled_back_and_the_kept_solution_is_the_half_steps(
        auv_sp, project_fmus, tmp_path):
    # a first step of 0.5 s is far over tolerance: the first trials are rejected and rolled back
    columns, data, report = run_adaptive(auv_sp, tmp_path, "--stop-time", 4, "--step-size", 0.5,
                                         "--max-step", 0.5, "--tolerance", 1e-4)
    assert report["steps_rejected"] > 0
    assert report["steps_accepted"] == len(data) - 1
    assert data[-1, 0] == pytest.approx(4.0, abs=1e-12)
    replayed = replay_half_steps(project_fmus, data[:, 0])
    recorded = data[:, [columns.index(f"plant.{n}") for n in MEASURED]]
    # a state not restored exactly (plant or controller) would leave a gap of the size of a
    # rejected step's change, many orders of magnitude above this
    assert np.max(np.abs(replayed - recorded)) < 1e-9


def test_steps_stay_within_the_bounds_and_grow_under_tolerance(auv_sp, tmp_path):
    columns, data, report = run_adaptive(auv_sp, tmp_path, "--stop-time", 20, "--step-size", 0.001,
                                         "--min-step", 0.0005, "--max-step", 0.04, "--tolerance", 1e-3)
    steps = np.diff(data[:, 0])
    assert steps[:-1].min() >= 0.0005 * (1 - 1e-12)  # the last step may be cut to land on 20 s
    assert steps.max() <= 0.04 * (1 + 1e-12)
    assert steps.max() > 10 * 0.001  # it grew from the first step
    assert report["smallest_step"] == pytest.approx(steps.min(), rel=1e-9)
    assert report["largest_step"] == pytest.approx(steps.max(), rel=1e-9)


def test_adaptive_run_meets_its_error_bound_against_the_reference(auv_sp, tmp_path):
    """Default scenario (disturbances on) for 60 s: with a local tolerance of 1e-4 the
    position stays within 1e-3 m of the monolithic continuous-time reference."""
    columns, data, _ = run_adaptive(auv_sp, tmp_path, "--stop-time", 60, "--tolerance", 1e-4)
    reference = reference_closed_loop(stop_time=60.0, output_step=0.001)
    time = data[:, 0]
    for name in ("x", "y", "z"):
        deviation = data[:, columns.index(f"plant.{name}")] - np.interp(time, reference["time"], reference[name])
        assert np.max(np.abs(deviation)) < 1e-3, name


def test_adaptive_options_are_checked_before_the_run(auv_sp, tmp_path, capsys):
    assert main(["run", str(auv_sp), "--tolerance", "1e-4", "--output", str(tmp_path / "a")]) != 0
    assert "--tolerance does not go with --algorithm default: it is an option of adaptive" in capsys.readouterr().err
    assert main(["run", str(auv_sp), "--algorithm", "adaptive", "--tolerance", "-1",
                 "--output", str(tmp_path / "b")]) != 0
    assert "tolerance -1.0 must be" in capsys.readouterr().err
    assert main(["run", str(auv_sp), "--algorithm", "adaptive", "--step-size", "0.1",
                 "--max-step", "0.01", "--output", str(tmp_path / "c")]) != 0
    assert "between the minimum step" in capsys.readouterr().err
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()
