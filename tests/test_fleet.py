"""The fleet system (auv_cosim.fleet): N vehicles in one SSP, each the default vehicle on a
helix of its own, the same FMUs shared; it runs in every scheme, each vehicle's columns are
those of the one-vehicle system moved by the same offset."""

import zipfile
from pathlib import Path

import numpy as np
import pytest

import orchestrate
from orchestrate import api
from auv_cosim.fleet import default_vehicle, fleet_system, main, moved_vehicle, vehicle_name, vehicle_offset
from auv_cosim.ssp.auv_systems import CONNECTIONS
from orchestrate.errors import OrchestrateError
from orchestrate.master.schemes import SCHEMES
from orchestrate.ssp.writer import SystemDescription, write_ssp

STOP_TIME = 3.0
FIXED_STEP = [scheme.name for scheme in SCHEMES if scheme.own_loop is None]


@pytest.fixture(scope="module")
def fleet_fmus(native_fmus):
    return {"plant": native_fmus["AuvPlant_native"], "controller": native_fmus["SpController_native"]}


@pytest.fixture(scope="module")
def fleet_of_three(fleet_fmus, tmp_path_factory):
    return write_ssp(fleet_system(3, fleet_fmus), tmp_path_factory.mktemp("fleet") / "fleet.ssp")


def one_vehicle(fmus, index, folder):
    """The default system of one vehicle (components "plant", "controller"), moved as the
    fleet's vehicle ``index`` is."""
    values = moved_vehicle(default_vehicle(fmus), vehicle_offset(index))
    system = SystemDescription(name=f"vehicle_{index}", components=dict(fmus), connections=CONNECTIONS,
                               parameter_sets={"paper": values}, stop_time=STOP_TIME, step_size=0.01)
    return write_ssp(system, Path(folder) / f"vehicle_{index}.ssp")


def test_a_fleet_archive_holds_each_fmu_once_and_every_vehicle_wired_to_itself(fleet_of_three):
    with zipfile.ZipFile(fleet_of_three) as archive:
        fmus = [name for name in archive.namelist() if name.endswith(".fmu")]
    assert sorted(fmus) == ["resources/AuvPlant_native.fmu", "resources/SpController_native.fmu"]
    with api.planned(fleet_of_three, stop_time=0.1) as plan:
        assert list(plan.components) == [vehicle_name(role, i) for i in range(3) for role in ("plant", "controller")]
        for link in plan.links:
            assert link.source_component[-3:] == link.target_component[-3:]
        assert len(plan.links) == 3 * len(CONNECTIONS)


def test_vehicles_start_apart_on_helices_of_their_own(fleet_of_three):
    result = orchestrate.run(fleet_of_three, stop_time=0.1).result
    starts = {(result[f"plant_{i:03d}.x"][0], result[f"plant_{i:03d}.y"][0]) for i in range(3)}
    assert len(starts) == 3
    assert result["plant_001.x"][0] - result["plant_000.x"][0] == pytest.approx(vehicle_offset(1)[0])


@pytest.mark.parametrize("algorithm", FIXED_STEP)
def test_each_vehicle_of_a_fleet_runs_as_the_one_vehicle_system_moved_by_its_offset(
        algorithm, fleet_fmus, fleet_of_three, tmp_path):
    fleet = orchestrate.run(fleet_of_three, stop_time=STOP_TIME, algorithm=algorithm).result
    for index in range(3):
        alone = orchestrate.run(one_vehicle(fleet_fmus, index, tmp_path), algorithm=algorithm).result
        for column in alone.columns[1:]:
            role, _, variable = column.partition(".")
            assert np.array_equal(fleet[f"{vehicle_name(role, index)}.{variable}"], alone[column]), \
                (algorithm, index, column)


def test_a_fleet_runs_adaptive_with_every_vehicle_near_its_one_vehicle_run(fleet_fmus, fleet_of_three, tmp_path):
    """Adaptive chooses one step for the whole system, so a vehicle's points are the fleet's,
    not its own run's: compared at the stop time, within the error the tolerance allows."""
    fleet = orchestrate.run(fleet_of_three, stop_time=STOP_TIME, algorithm="adaptive", tolerance=1e-6).result
    for index in range(3):
        alone = orchestrate.run(one_vehicle(fleet_fmus, index, tmp_path), algorithm="adaptive", tolerance=1e-6).result
        assert fleet["time"][-1] == alone["time"][-1] == STOP_TIME
        for variable in ("x", "y", "z", "psi"):
            assert fleet[f"plant_{index:03d}.{variable}"][-1] == pytest.approx(alone[f"plant.{variable}"][-1],
                                                                               rel=1e-4, abs=1e-4)


def test_a_fleet_records_only_the_variables_chosen(fleet_of_three):
    result = orchestrate.run(fleet_of_three, stop_time=0.1, variables=["plant_002.x", "plant_000.z"]).result
    assert sorted(result.columns) == ["plant_000.z", "plant_002.x", "time"]


def test_a_pattern_records_the_variable_of_every_vehicle_once(fleet_of_three):
    """``*`` and ``?`` match any component.variable (a fleet of 256 is not named by hand); a
    name given before is not recorded twice; a pattern matching nothing is refused."""
    result = orchestrate.run(fleet_of_three, stop_time=0.1,
                             variables=["controller_001.e_h", "controller_*.e_h", "plant_00?.x"]).result
    assert result.columns == ["time", "plant_000.x", "controller_000.e_h", "plant_001.x", "controller_001.e_h",
                              "plant_002.x", "controller_002.e_h"]
    with pytest.raises(orchestrate.OrchestrateError, match=r"cannot record 'boat_\*\.x': the pattern matches no"):
        orchestrate.run(fleet_of_three, stop_time=0.1, variables=["boat_*.x"])


def test_a_fleet_has_one_to_256_vehicles(fleet_fmus):
    assert len(fleet_system(256, fleet_fmus).components) == 512
    for count in (0, 257):
        with pytest.raises(OrchestrateError, match="1 .. 256 vehicles"):
            fleet_system(count, fleet_fmus)


@pytest.mark.slow  # starts the generator's process for each size
def test_the_fleet_command_refuses_a_size_out_of_range_in_one_line(capsys):
    assert main(["0"]) == 2
    assert capsys.readouterr().err.strip().count("\n") == 0


def test_a_fleet_is_found_by_name_written_once_and_listed_as_a_family(fleet_fmus, tmp_path, monkeypatch):
    import shutil

    from orchestrate import apps, paths
    from orchestrate.cli.list import listing
    monkeypatch.setenv(paths.BUILD_DIR_VARIABLE, str(tmp_path))
    (tmp_path / "fmu").mkdir()
    for fmu in fleet_fmus.values():
        shutil.copy2(fmu, tmp_path / "fmu" / Path(fmu).name)
    found = apps.find_system("auv_fleet_2_native")
    assert found == tmp_path / "ssp" / "auv_fleet_2_native.ssp"
    written = found.stat().st_mtime_ns
    assert apps.find_system("auv_fleet_2_native.ssp") == found and found.stat().st_mtime_ns == written
    with api.planned(found, stop_time=0.1) as plan:
        assert list(plan.components) == ["plant_000", "controller_000", "plant_001", "controller_001"]
    with pytest.raises(OrchestrateError, match="1 .. 256 vehicles, not 257"):
        apps.find_system("auv_fleet_257_native")
    assert any(line.split()[:3] == ["auv_fleet_N_native", "made", "when"] for line in listing())
