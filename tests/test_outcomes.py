"""How a run ended (orchestrate.outcomes): a run an FMU stopped because a value left
its model's region of validity is ``left_region``, with the variable, its value, the bound and
the time; one that went where the models or numerics cannot is ``diverged``; one that never
started is ``failed``. The generic layer knows no model: the application says which FMU
messages are region exits (Application.region_exit). Checked on a toy C FMU with a toy
application, then on the AUV systems with the Python FMUs and their C twins, which must tell
the same story (the same variable, value and time)."""

import json
import math
from dataclasses import replace

import pytest

from conftest import FAILING, parameter_bindings_xml, write_ssd
from auv_cosim.native_build import build_native_fmu
from auv_cosim.systems import auv_system
from orchestrate import api, apps
from orchestrate.apps import Application
from orchestrate.cli import main
from orchestrate.cli.sweep import unfinished_line
from orchestrate.errors import OrchestrateError
from orchestrate.outcomes import RegionExit
from orchestrate.ssp.writer import write_ssp


class FailsOnPurpose(Application):
    """A toy application: the 'Failing' FMU's refusal is its model's bound t < fail_time."""
    name = "toy"

    def describes(self, models):
        return set(models.values()) == {"Failing"}

    def region_exit(self, model, message):
        if model == "Failing" and "failing on purpose at fail_time" in message:
            return "y", 3.0, "t < fail_time"
        return None


@pytest.fixture
def failing_system(tmp_path, toy_fmus):
    """The C FMU 'Failing': fmi2DoStep returns fmi2Error from t = 3 s (its fail_time)."""
    return write_ssd(tmp_path / "failing", toy_fmus, {"failing": ("Failing", FAILING)}, [],
                     experiment=(0.0, 10.0, 0.5))


@pytest.fixture
def toy_application():
    application = FailsOnPurpose()
    apps.register(application)
    yield application
    apps.unregister(application)


def test_a_refusal_after_the_start_is_diverged_when_no_application_knows_the_message(failing_system):
    run = api.run(failing_system)
    assert (run.status, run.region, run.time_reached) == ("diverged", None, 3.0)
    assert "failing on purpose" in run.error


def test_the_application_turns_its_models_refusal_into_a_region_exit(failing_system, toy_application, tmp_path):
    run = api.run(failing_system, output=tmp_path / "out")
    assert run.status == "left_region" and not run.ok
    assert run.region == RegionExit("failing", "y", 3.0, "t < fail_time", 3.0)
    sidecar = json.loads(run.sidecar.read_text())
    assert sidecar["status"] == "left_region"
    assert sidecar["left_region"] == {"component": "failing", "variable": "y", "value": 3.0,
                                      "bound": "t < fail_time", "time": 3.0}


def test_a_refusal_at_the_start_time_is_a_failed_run_whatever_the_application_says(
        tmp_path, toy_fmus, toy_application):
    bindings = parameter_bindings_xml(inline=[("now", {"failing.fail_time": 0.0})])
    folder = write_ssd(tmp_path / "at_start", toy_fmus, {"failing": ("Failing", FAILING)}, [],
                       experiment=(0.0, 10.0, 0.5), system_bindings=bindings)
    run = api.run(folder)
    assert (run.status, run.region, run.time_reached) == ("failed", None, 0.0)


# ------------------------------------------------------------------ the AUV: the law's bound
#: Sets of the SP system beside the paper's: k1 = 0.6 rad/m (8 x the paper's) pitches the
#: vehicle out of |cos theta| > 0.5 in half a second; with the bound relaxed to 0.01 the
#: plant then meets the kinematic singularity |cos theta| < 0.05; k7 = 1e6 makes the sampled
#: pitch loop blow up within two steps (theta thousands of radians: no pitch at all).
EXTRA_SETS = {"steep": {"controller": {"k1": 0.6}},
              "steep_unbounded": {"controller": {"k1": 0.6, "min_cos_theta": 0.01}},
              "stiff": {"controller": {"k7": 1e6}}}


def sp_system_with_extra_sets(fmus, target):
    system = auv_system("auv_sp", fmus)
    sets = dict(system.parameter_sets)
    for name, changes in EXTRA_SETS.items():
        sets[name] = {element: {**values, **changes.get(element, {})} for element, values in sets["paper"].items()}
    return write_ssp(replace(system, parameter_sets=sets), target)


@pytest.fixture(scope="module")
def sp_ssps(tmp_path_factory, request):
    """{"python": SP system of the Python FMUs, "native": of their C twins} with EXTRA_SETS."""
    folder = tmp_path_factory.mktemp("outcome_ssps")
    project_fmus = request.getfixturevalue("project_fmus")
    ssps = {"python": sp_system_with_extra_sets(project_fmus, folder / "python.ssp")}
    try:
        native = {name: build_native_fmu(name, 2, folder) for name in ("AuvPlant", "SpController")}
    except OrchestrateError as error:
        pytest.skip(f"no native FMUs here: {error}")
    ssps["native"] = sp_system_with_extra_sets(native, folder / "native.ssp")
    return ssps


def test_pitching_out_of_the_laws_region_is_left_region_with_the_bound_variable_and_time(sp_ssps):
    runs = {kind: api.run(ssp, parameter_set="steep", stop_time=2.0) for kind, ssp in sp_ssps.items()}
    for run in runs.values():
        assert run.status == "left_region", run.error
        region = run.region
        assert (region.component, region.variable, region.bound) == \
            ("controller", "theta", "|cos theta| > min_cos_theta = 0.5")
        # the refused pitch lies just past the bound: 0.5 > |cos theta| and |theta| < pi/2
        assert abs(math.cos(region.value)) < 0.5 and abs(region.value) < math.pi / 2
        # and the vehicle was inside the region at every recorded point before
        theta = run.result["plant.theta"]
        assert region.time == run.time_reached > run.result.time[-1]
        assert all(abs(math.cos(value)) > 0.5 for value in theta)
    # the Python FMUs give NaN with their message, the C twins fmi2Error: the same finding
    assert runs["python"].region == runs["native"].region
    assert runs["python"].region.time == pytest.approx(0.53, abs=1e-12)


@pytest.mark.parametrize("parameter_set, stopped_by", [
    ("steep_unbounded", "plant_min_cos_theta = 0.05 (the kinematics [1] are singular)"),
    ("stiff", "input theta = "),
])
def test_a_state_that_blows_up_or_reaches_the_kinematic_singularity_diverged(sp_ssps, parameter_set, stopped_by):
    for ssp in sp_ssps.values():
        run = api.run(ssp, parameter_set=parameter_set, stop_time=2.0)
        assert (run.status, run.region) == ("diverged", None), run.error
        assert stopped_by in run.error


def test_the_command_line_summary_and_sidecar_name_the_bound_the_variable_and_the_time(sp_ssps, tmp_path, capsys):
    output = tmp_path / "run"
    code = main(["run", str(sp_ssps["native"]), "--parameter-set", "steep", "--stop-time", "2",
                 "--no-plot", "--output", str(output)])
    out, err = capsys.readouterr()
    assert code == 1 and "law's region" in err.strip().splitlines()[-1]
    sidecar = json.loads((output / "results.json").read_text())
    region = sidecar["left_region"]
    assert sidecar["status"] == "left_region" and region["variable"] == "theta" and region["time"] == 0.53
    assert (f"status      left_region: controller.theta = {region['value']:.6g} is outside "
            "|cos theta| > min_cos_theta = 0.5 at t = 0.53 s") in out


def test_the_sweep_summary_says_where_a_run_left_the_region_and_why_another_stopped():
    left = {"status": "left_region", "run_index": 4, "error": "FMU 'controller': ... long ...",
            "time_reached": 2.25, "left_region_variable": "controller.theta", "left_region_value": -1.0635,
            "left_region_bound": "|cos theta| > min_cos_theta = 0.5"}
    assert unfinished_line(left) == ("left_region run 4: controller.theta = -1.0635 is outside "
                                     "|cos theta| > min_cos_theta = 0.5 at t = 2.25 s")
    failed = {"status": "failed", "run_index": 7, "error": "k1 must be > 0", "time_reached": None,
              "left_region_variable": None, "left_region_value": None, "left_region_bound": None}
    assert unfinished_line(failed) == "failed      run 7: k1 must be > 0"
