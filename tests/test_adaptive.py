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


@pytest.mark.slow
def test_steps_stay_within_the_bounds_and_grow_under_tolerance(auv_sp, tmp_path):
    columns, data, report = run_adaptive(auv_sp, tmp_path, "--stop-time", 20, "--step-size", 0.001,
                                         "--min-step", 0.0005, "--max-step", 0.04, "--tolerance", 1e-3)
    steps = np.diff(data[:, 0])
    assert steps[:-1].min() >= 0.0005 * (1 - 1e-12)  # the last step may be cut to land on 20 s
    assert steps.max() <= 0.04 * (1 + 1e-12)
    assert steps.max() > 10 * 0.001  # it grew from the first step
    assert report["smallest_step"] == pytest.approx(steps.min(), rel=1e-9)
    assert report["largest_step"] == pytest.approx(steps.max(), rel=1e-9)


def deviations_from_the_reference(columns, data, plant_values=None):
    """The largest |e_v - ref|, |e_h - ref| and distance between the positions (m) over the
    run's rows, against the monolithic continuous-time reference (as benchmarks/convergence.py
    measures them for docs/convergence*.md)."""
    time = data[:, 0]
    reference = reference_closed_loop(plant_values=plant_values, stop_time=float(time[-1]), output_step=0.001)
    at_rows = {name: np.interp(time, reference["time"], reference[name]) for name in ("x", "y", "z", "e_v", "e_h")}
    recorded = {name: data[:, columns.index(f"{'plant' if name in 'xyz' else 'controller'}.{name}")]
                for name in at_rows}
    position = np.sqrt(sum((recorded[name] - at_rows[name]) ** 2 for name in "xyz"))
    return {"e_v": float(np.max(np.abs(recorded["e_v"] - at_rows["e_v"]))),
            "e_h": float(np.max(np.abs(recorded["e_h"] - at_rows["e_h"]))),
            "position": float(position.max())}


#: The largest deviations (m) docs/convergence_disturbed.md gives for tolerance 1e-4 with the
#: paper's disturbances: e_v 1.904e-4, e_h 3.38e-5, position 2.037e-4 over 600 s, the same over
#: the first 60 s (measured 2026-12-23: the error comes from the approach); 10 % margin each.
DISTURBED_BOUNDS_AT_1E_4 = {"e_v": 2.1e-4, "e_h": 3.7e-5, "position": 2.25e-4}
#: docs/numerics.md: at tolerance 1e-5, disturbances off, "within 5.6e-5 m (e_v, e_h and
#: position)": measured e_v 5.179e-5, e_h 1.138e-5, position 5.560e-5 over 600 s, the same over
#: the first 60 s (where the approach is); margins 8 %, 10 %, 8 %.
UNDISTURBED_BOUNDS_AT_1E_5 = {"e_v": 5.6e-5, "e_h": 1.25e-5, "position": 6.0e-5}


@pytest.mark.slow
def test_adaptive_run_meets_its_error_bound_against_the_reference(auv_sp, tmp_path):
    """Default scenario (disturbances on) for 60 s at a local tolerance of 1e-4: within the
    deviations from the monolithic reference that the convergence study reports."""
    columns, data, _ = run_adaptive(auv_sp, tmp_path, "--stop-time", 60, "--tolerance", 1e-4)
    deviations = deviations_from_the_reference(columns, data)
    assert all(deviations[name] < bound for name, bound in DISTURBED_BOUNDS_AT_1E_4.items()), deviations


@pytest.mark.slow
def test_adaptive_run_at_1e_5_meets_the_documented_target_without_disturbances(auv_sp, tmp_path):
    """docs/numerics.md's figure for adaptive stepping: tolerance 1e-5, disturbances off,
    within 5.6e-5 m of the reference (the target was 1e-4 m)."""
    columns, data, _ = run_adaptive(auv_sp, tmp_path, "--stop-time", 60, "--tolerance", 1e-5,
                                    "--parameter-set", "no_disturbance")
    deviations = deviations_from_the_reference(columns, data, plant_values={"disturbance_enabled": False})
    assert all(deviations[name] < bound for name, bound in UNDISTURBED_BOUNDS_AT_1E_5.items()), deviations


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
