"""The AuvPlant and SpController FMUs (docs/fmus.md): modelDescription, closed-loop behaviour against
an independent reference, the ESO, FMU state, grid independence and bad input."""

import math
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu
from lxml import etree

from auv_core.parameters import MODEL, SP_GAINS, defaults
from auv_cosim import registry
from fmpy_loop import MEASURED, Instance, closed_loop
from reference_closed_loop import reference_errors

FMI2_SCHEMA = Path(__import__("fmpy").__file__).parent / "schema" / "fmi2" / "fmi2ModelDescription.xsd"
FMU_NAMES = tuple(registry.MODELS)
DISCARD = 2


def model_description(fmu_path):
    with zipfile.ZipFile(fmu_path) as archive:
        return etree.fromstring(archive.read("modelDescription.xml"))


@pytest.fixture
def fmu(project_fmus, request):
    return project_fmus[request.param]


def pair(project_fmus, controller="SpController", plant_values=None, controller_values=None):
    plant = Instance(project_fmus["AuvPlant"], "plant", plant_values)
    control = Instance(project_fmus[controller], "controller", controller_values)
    plant.initialize()
    control.initialize()
    return plant, control


# ------------------------------------------------------------------ modelDescription
@pytest.mark.parametrize("fmu", FMU_NAMES, indirect=True)
def test_model_description_passes_fmpy_validation_and_the_fmi2_schema(fmu):
    assert validate_fmu(str(fmu)) == []
    schema = etree.XMLSchema(etree.parse(str(FMI2_SCHEMA)))
    document = model_description(fmu)
    assert schema.validate(document), schema.error_log


@pytest.mark.parametrize("fmu", FMU_NAMES, indirect=True)
def test_every_variable_has_a_defined_unit_and_a_description(fmu):
    document = model_description(fmu)
    defined = {unit.get("name") for unit in document.iter("Unit")}
    for variable in document.iter("ScalarVariable"):
        assert variable.get("description"), variable.get("name")
        real = variable.find("Real")
        if real is not None:
            assert real.get("unit") in defined, variable.get("name")


def test_plant_state_outputs_declare_no_input_dependency_and_applied_torques_their_command(project_fmus):
    document = model_description(project_fmus["AuvPlant"])
    outputs = document.find("ModelStructure/Outputs")
    names = [v.get("name") for v in document.iter("ScalarVariable")]
    declared = {names[int(u.get("index")) - 1]: {names[int(i) - 1] for i in u.get("dependencies").split()}
                for u in outputs}
    assert sorted(declared) == sorted([*MEASURED, "d_q", "d_r", "tau_q_applied", "tau_r_applied"])
    # the saturated command of the moment feeds through; the state does not
    assert declared.pop("tau_q_applied") == {"tau_q"} and declared.pop("tau_r_applied") == {"tau_r"}
    assert all(inputs == set() for inputs in declared.values())


def test_controller_outputs_declare_the_inputs_they_feed_through(project_fmus):
    document = model_description(project_fmus["SpController"])
    names = [v.get("name") for v in document.iter("ScalarVariable")]
    declared = {names[int(u.get("index")) - 1]: {names[int(i) - 1] for i in u.get("dependencies").split()}
                for u in document.find("ModelStructure/Outputs")}
    assert declared["tau_q"] == set(MEASURED) - {"r"}
    assert declared["tau_r"] == set(MEASURED) - {"z", "q"}
    assert declared["e_h"] == {"x", "y"}
    assert declared["tau_q2"] == {"q"}
    initial_unknowns = {names[int(u.get("index")) - 1] for u in document.find("ModelStructure/InitialUnknowns")}
    assert initial_unknowns == set(declared) | {"k8", "k10"}
    causality = {v.get("name"): v.get("causality") for v in document.iter("ScalarVariable")}
    assert causality["k8"] == causality["k10"] == "calculatedParameter"


def test_declared_controller_dependencies_match_observed_feedthrough(project_fmus):
    """Perturb each input in turn: exactly the declared outputs change."""
    plant, control = pair(project_fmus)
    closed_loop(plant, control, 1.0)  # past t0, where the arc length s is pinned to zero
    state = plant.get(*MEASURED)
    state = [value + 0.01 for value in state]  # away from symmetric points (v = w = q = r = 0)
    document = model_description(project_fmus["SpController"])
    names = [v.get("name") for v in document.iter("ScalarVariable")]
    declared = {names[int(u.get("index")) - 1]: {names[int(i) - 1] for i in u.get("dependencies").split()}
                for u in document.find("ModelStructure/Outputs")}
    for name, value in zip(MEASURED, state):
        control.set(name, value)
    baseline = dict(zip(declared, control.get(*declared)))
    for name, value in zip(MEASURED, state):
        control.set(name, value + 1e-3)
        changed = {out for out, now in zip(declared, control.get(*declared)) if now != baseline[out]}
        control.set(name, value)
        assert changed == {out for out, inputs in declared.items() if name in inputs}, name


def test_guid_is_a_hash_of_the_sources(tmp_path):
    from dataclasses import replace

    from auv_cosim import registry
    from auv_cosim.build import build_model_fmu

    plant = registry.MODELS["AuvPlant"]
    first = build_model_fmu(plant, tmp_path / "a")
    second = build_model_fmu(plant, tmp_path / "b")
    changed_script = tmp_path / "AuvPlant.py"
    shutil.copy(plant.script, changed_script)
    changed_script.write_text(changed_script.read_text() + "\n# a change of the sources\n")
    changed = build_model_fmu(replace(plant, script=changed_script), tmp_path / "c")
    guids = [model_description(path).get("guid") for path in (first, second, changed)]
    assert guids[0] == guids[1]
    assert guids[2] != guids[0]


# ------------------------------------------------------------------ closed loop
@pytest.mark.slow
def test_sp_controller_follows_the_helix_with_every_disturbance_on(project_fmus):
    plant, control = pair(project_fmus)
    run = closed_loop(plant, control, 600.0, record=("e_v", "e_h"))
    time = np.array(run["time"])
    late = time > 300.0
    assert np.max(np.abs(np.array(run["e_v"])[late])) < 0.05
    assert np.max(np.abs(np.array(run["e_h"])[late])) < 0.05


@pytest.mark.slow
def test_disturbance_free_closed_loop_agrees_with_the_monolithic_reference(project_fmus):
    plant, control = pair(project_fmus, plant_values={"disturbance_enabled": False})
    run = closed_loop(plant, control, 600.0, record=("e_v", "e_h"))
    time = np.array(run["time"])
    reference_e_v, reference_e_h = reference_errors(time)
    # the delay-free loop at h = 0.01 s: measured 3.291 mm and 0.9316 mm (docs/numerics.md);
    # 6 % and 7 % margin
    assert np.max(np.abs(np.array(run["e_v"]) - reference_e_v)) < 3.5e-3
    assert np.max(np.abs(np.array(run["e_h"]) - reference_e_h)) < 1.0e-3


def rms(values):
    return float(np.sqrt(np.mean(np.square(values))))


def eso_run(project_fmus, **plant_values):
    plant, control = pair(project_fmus, plant_values=plant_values)
    run = closed_loop(plant, control, 300.0, record=("d_q", "d_r", "tau_q2", "tau_r2"))
    return {name: np.array(values) for name, values in run.items()}


@pytest.mark.slow
def test_eso_estimate_tracks_the_deterministic_disturbances_within_ten_percent(project_fmus):
    run = eso_run(project_fmus, noise_enabled=False)
    after = run["time"] > 20.0
    for channel in ("q", "r"):
        disturbance, estimate = run[f"d_{channel}"][after], -run[f"tau_{channel}2"][after]
        assert rms(estimate - disturbance) <= 0.1 * rms(disturbance)


@pytest.mark.slow
def test_eso_estimate_is_the_first_order_lag_of_the_full_disturbance(project_fmus):
    """With noise on, -tau_q2 cannot follow noise that jumps every 0.1 s (its time constant is
    lambda_q m55 = 0.24 s); the paper's [16]-[17] make it tau_q2' = -(tau_q2 + d_q) / (lambda_q m55):
    -tau_q2 is d_q through that first-order lag, which is what is checked here."""
    run = eso_run(project_fmus)
    p = defaults(MODEL, SP_GAINS)
    after = run["time"] > 20.0
    step = run["time"][1] - run["time"][0]
    for channel, lam, inertia in (("q", p.lambda_q, p.m55), ("r", p.lambda_r, p.m66)):
        disturbance = run[f"d_{channel}"]
        lagged = np.zeros_like(disturbance)
        decay = math.exp(-step / (lam * inertia))
        for k in range(1, len(disturbance)):
            lagged[k] = decay * lagged[k - 1] + (1.0 - decay) * disturbance[k - 1]
        estimate = -run[f"tau_{channel}2"]
        assert rms(estimate[after] - lagged[after]) <= 0.1 * rms(disturbance[after])
        # and the noise is what keeps the raw tracking error above ten percent
        assert rms(estimate[after] - disturbance[after]) > 0.1 * rms(disturbance[after])


# ------------------------------------------------------------------ FMU state
@pytest.mark.slow
def test_saved_state_reproduces_a_run_bit_for_bit(project_fmus):
    plant, control = pair(project_fmus)
    recorded = ("x", "y", "z", "theta", "psi", "v", "w", "q", "r", "d_q", "tau_q", "tau_r", "e_v", "e_h")
    closed_loop(plant, control, 100.0)
    saved = [instance.slave.getFMUstate() for instance in (plant, control)]
    serialized = [instance.slave.serializeFMUstate(state) for instance, state in zip((plant, control), saved)]
    first = closed_loop(plant, control, 200.0, start_time=100.0, record=recorded)
    for instance, state in zip((plant, control), saved):
        instance.slave.setFMUstate(state)
    second = closed_loop(plant, control, 200.0, start_time=100.0, record=recorded)
    assert first == second
    for instance, data in zip((plant, control), serialized):
        instance.slave.setFMUstate(instance.slave.deSerializeFMUstate(data))
    third = closed_loop(plant, control, 200.0, start_time=100.0, record=recorded)
    assert third == first


# ------------------------------------------------------------------ integration
def open_loop_plant(project_fmus, grid, stop_time=20.0):
    """The plant driven by torques that are piecewise constant on a 0.01 s grid."""
    plant = Instance(project_fmus["AuvPlant"], "plant")
    plant.initialize()
    inputs = [plant.references["tau_q"], plant.references["tau_r"]]
    outputs = [plant.references[name] for name in MEASURED]
    states = {}
    steps = round(stop_time / grid)
    per_input_slot = round(0.01 / grid)
    for k in range(steps):
        slot = k // per_input_slot
        plant.slave.setReal(inputs, [5.0 * math.sin(0.05 * slot), 4.0 * math.cos(0.03 * slot)])
        plant.slave.doStep(k * grid, grid)
        if (k + 1) % per_input_slot == 0:
            states[(k + 1) // per_input_slot] = plant.slave.getReal(outputs)
    return states


@pytest.mark.slow
def test_plant_run_does_not_depend_on_the_communication_grid(project_fmus):
    coarse = open_loop_plant(project_fmus, 0.01)
    fine = open_loop_plant(project_fmus, 0.001)
    worst = max(abs(a - b) for k in coarse for a, b in zip(coarse[k], fine[k]))
    assert worst < 1e-6


def test_communication_step_may_vary_from_step_to_step(project_fmus):
    plant = Instance(project_fmus["AuvPlant"], "plant")
    plant.initialize()
    time = 0.0
    for step in (0.013, 0.05, 0.0371, 0.1, 0.0029):
        plant.slave.doStep(time, step)
        time += step
    reference = Instance(project_fmus["AuvPlant"], "reference")
    reference.initialize()
    reference.slave.doStep(0.0, time)
    assert plant.get("x", "z", "q") == pytest.approx(reference.get("x", "z", "q"), abs=1e-6)


# ------------------------------------------------------------------ bad input
def discarded(call):
    with pytest.raises(FMICallException) as raised:
        call()
    return raised.value.status == DISCARD


def logged(instance, *fragments):
    return any(all(f in message for f in fragments) for _, message in instance.messages)


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_plant_input_is_refused_and_the_step_discarded(project_fmus, value):
    plant = Instance(project_fmus["AuvPlant"], "plant")
    plant.initialize()
    plant.slave.doStep(0.0, 0.5)
    plant.set("tau_q", value)
    assert logged(plant, "tau_q", repr(value), "t = 0.5 s")
    assert discarded(lambda: plant.slave.doStep(0.5, 0.01))
    assert plant.get("tau_q") == [0.0]  # the refused value was not taken


def test_non_finite_controller_input_is_refused_and_the_step_discarded(project_fmus):
    control = Instance(project_fmus["SpController"], "controller")
    control.initialize()
    control.set("y", 20.0)
    control.set("q", math.nan)
    assert logged(control, "'q'", "nan", "t = 0 s")
    assert discarded(lambda: control.slave.doStep(0.0, 0.01))


def test_controller_refuses_pitch_outside_its_region_of_validity(project_fmus):
    control = Instance(project_fmus["SpController"], "controller")
    control.initialize()
    control.set("y", 20.0)
    control.set("theta", 1.2)  # cos = 0.36 < 0.5
    assert math.isnan(control.get("tau_q")[0])
    assert logged(control, "theta = 1.2", "min_cos_theta")
    assert discarded(lambda: control.slave.doStep(0.0, 0.01))


NOT_ENGAGED = ("controller: inputs at t = {t} s give no path point (vehicle on the helix axis at "
               "x = 0 m, y = 0 m, speed 0 m/s): the controller is not engaged yet, torques are 0 "
               "and its references latch at the first step with a measurable state")


def start_from_zero_inputs(project_fmus):
    """A controller whose inputs are 0 at its first step (as fmpy's simulate_ssp starts it),
    then stepped once at the plant's initial state, x0 = (0, 20, 0): (controller, plant)."""
    plant = Instance(project_fmus["AuvPlant"], "plant")
    plant.initialize()
    control = Instance(project_fmus["SpController"], "controller")
    control.initialize()
    for name in MEASURED:
        control.set(name, 0.0)
    return control, plant


def test_zero_inputs_before_the_first_step_leave_the_controller_not_engaged(project_fmus):
    control, plant = start_from_zero_inputs(project_fmus)
    outputs = [v.name for v in control.description.modelVariables if v.causality == "output"]
    assert control.get(*outputs) == [0.0] * len(outputs)
    # the calculated parameters come from parameters alone, engaged or not (eq. [44])
    p = defaults(MODEL)
    assert control.get("k8", "k10") == [p.m11 * p.m55 * p.surge_speed / p.m33,
                                        -p.m11 * p.m66 * p.surge_speed / p.m22]
    control.slave.doStep(0.0, 0.01)  # OK, not a discard
    assert control.messages == [(1, NOT_ENGAGED.format(t=0))]
    # engaged at the first step with a measurable state: the references latch there, so it
    # gives what a controller started at that state gives (nothing was latched or integrated)
    fresh = Instance(project_fmus["SpController"], "fresh")
    fresh.initialize(start_time=0.01)
    for instance in (control, fresh):
        for name, value in zip(MEASURED, plant.get(*MEASURED)):
            instance.set(name, value)
    assert control.get("tau_q", "tau_r", "e_v", "tau_q2") == fresh.get("tau_q", "tau_r", "e_v", "tau_q2")
    control.slave.doStep(0.01, 0.01)
    fresh.slave.doStep(0.01, 0.01)
    for instance in (control, fresh):
        instance.set("q", 0.05)  # the initial rates of the reference law are the latched ones
    assert control.get("tau_q", "tau_r", "e_v", "tau_q2") == fresh.get("tau_q", "tau_r", "e_v", "tau_q2")
    assert control.get("tau_q")[0] != 0.0
    assert len(control.messages) == 1


def test_the_same_zero_inputs_after_the_start_are_refused_as_before(project_fmus):
    control, plant = start_from_zero_inputs(project_fmus)
    for name, value in zip(MEASURED, plant.get(*MEASURED)):
        control.set(name, value)
    control.slave.doStep(0.0, 0.01)  # engaged here
    for name in MEASURED:
        control.set(name, 0.0)
    assert math.isnan(control.get("tau_q")[0])
    assert logged(control, "outputs at t = 0.01 s: the vehicle at x = 0 m, y = 0 m is on the helix axis")
    assert discarded(lambda: control.slave.doStep(0.01, 0.01))


@pytest.mark.parametrize("fmu_name, parameter, value, expected", [
    ("AuvPlant", "m55", -80.0, "must be > 0"),
    ("AuvPlant", "integration_step", 0.0, "must be > 0"),
    ("AuvPlant", "noise_slot", math.nan, "is not finite"),
    ("SpController", "lambda_q", 0.0, "must be > 0"),
    ("SpController", "path_radius", -30.0, "must be > 0"),
    ("SpController", "k7", -1.0, "must be > 0"),
])
def test_invalid_parameter_is_refused_with_its_name_and_value(project_fmus, fmu_name, parameter, value, expected):
    instance = Instance(project_fmus[fmu_name], "instance", {parameter: value})
    instance.initialize()
    assert logged(instance, parameter, repr(value), expected)
    assert discarded(lambda: instance.slave.doStep(0.0, 0.01))


@pytest.mark.parametrize("fmu_name, output", [("AuvPlant", "x"), ("SpController", "tau_q"),
                                              ("SpController", "k8")])
def test_setting_an_output_is_refused_and_the_value_is_not_taken(project_fmus, fmu_name, output):
    instance = Instance(project_fmus[fmu_name], "instance")
    instance.initialize()
    before = instance.get(output)
    instance.set(output, 123.0)
    assert logged(instance, "fmi2SetReal: ", f"'{output}' cannot be set")
    assert instance.get(output) == before
    assert discarded(lambda: instance.slave.doStep(0.0, 0.01))


def test_plant_refuses_an_initial_pitch_at_the_kinematic_singularity(project_fmus):
    plant = Instance(project_fmus["AuvPlant"], "plant", {"theta0": 1.5, "plant_min_cos_theta": 0.2})
    plant.initialize()
    assert logged(plant, "theta = 1.5", "plant_min_cos_theta")
    assert discarded(lambda: plant.slave.doStep(0.0, 0.01))


@pytest.mark.parametrize("step", [0.0, -0.01, math.nan])
def test_non_positive_or_nan_step_is_discarded(project_fmus, step):
    plant = Instance(project_fmus["AuvPlant"], "plant")
    plant.initialize()
    assert discarded(lambda: plant.slave.doStep(0.0, step))
    assert logged(plant, "step size", repr(step))
    plant.slave.doStep(0.0, 0.01)  # still usable


def test_step_from_the_wrong_time_is_discarded(project_fmus):
    plant = Instance(project_fmus["AuvPlant"], "plant")
    plant.initialize()
    plant.slave.doStep(0.0, 0.01)
    assert discarded(lambda: plant.slave.doStep(0.5, 0.01))
    assert logged(plant, "t = 0.5", "t = 0.01")


def test_step_before_initialization_is_discarded(project_fmus):
    plant = Instance(project_fmus["AuvPlant"], "plant")
    plant.slave.setupExperiment(startTime=0.0)
    assert discarded(lambda: plant.slave.doStep(0.0, 0.01))
    assert logged(plant, "initialization must be exited first")


# ------------------------------------------------------------------ self-contained
@pytest.mark.parametrize("fmu", FMU_NAMES, indirect=True)
def test_fmu_runs_on_the_code_it_carries(fmu, tmp_path):
    """In a fresh interpreter, the model core and glue are imported from the FMU's resources,
    not from this repository (which the editable install would otherwise provide), and of
    orchestrate only the glue: ``orchestrate`` there is the namespace package the FMU carries
    (no ``__init__`` of orchestrate runs), so nothing of the master is needed."""
    import subprocess
    import sys

    script = (
        "import sys\n"
        "from fmpy import simulate_fmu\n"
        f"simulate_fmu({str(fmu)!r}, stop_time=1.0, step_size=0.01, output_interval=0.01)\n"
        "print('orchestrate', sys.modules['orchestrate'].__file__, *sorted(\n"
        "    name for name in sys.modules if name.startswith('orchestrate.')))\n"
        "for name in ('auv_core', 'orchestrate.python_fmu', 'orchestrate.python_fmu.slave', 'pythonfmu',\n"
        "             'orchestrate.python_fmu.exit_guard'):\n"
        "    print(name, sys.modules[name].__file__)\n"
    )
    result = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, capture_output=True,
                            text=True, timeout=120, env={"PATH": "/usr/bin:/bin"})
    assert result.returncode == 0, result.stderr
    namespace, *carried = result.stdout.splitlines()
    name, location, *imported = namespace.split(" ")
    assert location == "None", namespace
    assert all(module.startswith("orchestrate.python_fmu") for module in imported), namespace
    for line in carried:
        name, location = line.split(" ", 1)
        assert "/resources/" in location and not location.startswith(str(Path(__file__).parents[1])), line
