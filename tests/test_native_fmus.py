"""The native (C99) FMUs, FMI 2.0 and FMI 3.0, against their Python twins.

- cross-check: for the paper, no_disturbance, perturbed_model and saturated parameter sets
  and for Gaussian noise held for one communication step, every output of plant and
  controller at every communication point of a 600 s closed loop agrees with the Python
  FMUs' (the 600 s Python reference runs once per parameter set);
- the modelDescription: fmpy validation, the FMI 2.0 / 3.0 XSDs, the Python twin's variables,
  units, dependencies and InitialUnknowns, a fixed instantiation token;
- the shared libraries link no Python (the other platforms' binaries and the sources-only
  build: tests/test_cross_platform.py);
- FMU state: get/set and serialize/deserialize reproduce a run bit for bit;
- bad input gives the Python twin's log messages (the status is Error at once, see
  fmu_src/c/fmi/fmi_common.h); illegal call sequences give Error naming the call and the state.
"""

import csv
import ctypes
import math
import os
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy.validation import validate_fmu
from lxml import etree

from auv_core.parameters import NOISE_GAUSSIAN
from fmpy_loop import MEASURED
from auv_cosim import native_build, registry
from auv_cosim.native_build import NativeBuildError, hand_written_c_files, native_models
from orchestrate.fmi.driver import FmuDriver
from auv_cosim.ssp.auv_systems import PARAMETER_CHANGES, TABLE_DEFAULTS

REPOSITORY = Path(__file__).resolve().parent.parent
SCHEMAS = Path(__import__("fmpy").__file__).parent / "schema"
OK, DISCARD, ERROR = 0, 2, 3
FMI_VERSIONS = (2, 3)
SUFFIX = {2: "_native", 3: "_fmi3"}
STOP_TIME, STEP = 600.0, 0.01
#: Measured 2026-12-15 over the 600 s cross-checks: 0 (paper), 4.2e-17 (no_disturbance),
#: 1.2e-16 (perturbed_model), 2.1e-17 (backstepping), from C's and Python's hypot differing
#: by one ulp now and then; 1e-13 leaves a margin of about 1000 for that to grow elsewhere.
RELATIVE_TOLERANCE = 1e-13
#: The saturation-aware backstepping controller under the saturated set, measured 2026-12-23:
#: 5.8e-13 (tau_r, tau_r_applied), from a first difference of one ulp in tau_r at step 1498 (the
#: guidance's psi_e one ulp off the step after, the hypot of above) that grows over 600 s of a
#: loop held at its limits; relative to the limited torque's largest magnitude, 13 N m, where the
#: law's own tau_r_law, of larger magnitude, differs by 7.4e-14. 2e-12 keeps a margin of 3.
TOLERANCE_OF = {("BacksteppingAntiWindupController", "saturated"): 2e-12}

#: The project's parameter sets of the plant (ssp/auv_systems.py: the SSP packages use the same),
#: as the plant's start values; the controller keeps the table's defaults, its nominal model (the
#: one set of controller gains, matched_convergence, is the backstepping law's, not a plant's). In
#: perturbed_model the plant's m11..m66, Y_v..N_rr are 1.2 x the table's values; saturated
#: switches on the actuators' torque and rate limits.
PLANT_PARAMETER_SETS = {
    set_name: {variable: change(TABLE_DEFAULTS[variable]) if callable(change) else change
               for variable, change in changes.get("plant", {}).items()}
    for set_name, changes in PARAMETER_CHANGES.items() if set(changes) <= {"plant"}}
assert set(PLANT_PARAMETER_SETS) == {"paper", "no_disturbance", "perturbed_model", "saturated"}
assert [name for name, changes in PARAMETER_CHANGES.items() if "controller" in changes] == ["matched_convergence"]
#: The other distribution of the noise, drawn anew at every communication step.
PLANT_PARAMETER_SETS["gaussian_noise"] = {"noise_distribution": NOISE_GAUSSIAN, "noise_slot": STEP}


# ------------------------------------------------------------------ one driver for FMI 2.0 and 3.0
Driver = FmuDriver


class RealPort:
    """Prebuilt ctypes arrays for one bulk get or set of Reals: the closed loop below makes
    360 000 FMI calls per 600 s run, so it does not rebuild them at every call."""

    def __init__(self, driver, names, values=None):
        self.driver, self.count = driver, len(names)
        self.references = (ctypes.c_uint32 * self.count)(*(driver.references[n] for n in names))
        self.values = values if values is not None else (ctypes.c_double * self.count)()
        slave = driver.slave
        self._get = slave.fmi2GetReal if driver.version == 2 else slave.fmi3GetFloat64
        self._set = slave.fmi2SetReal if driver.version == 2 else slave.fmi3SetFloat64

    def read(self):
        arguments = (self.driver.slave.component, self.references, self.count, self.values)
        self._get(*arguments) if self.driver.version == 2 else self._get(*arguments, self.count)
        return self.values

    def write(self):
        arguments = (self.driver.slave.component, self.references, self.count, self.values)
        self._set(*arguments) if self.driver.version == 2 else self._set(*arguments, self.count)


def closed_loop(plant, controller, stop_time, step=STEP, start_time=0.0):
    """Delay-free sampled loop (as tests/fmpy_loop.closed_loop): at each communication point
    plant outputs -> controller inputs -> controller outputs -> plant torques, then both step.
    Returns {output name: array over the points} for every output of both FMUs."""
    plant_outputs = RealPort(plant, plant.outputs)
    controller_outputs = RealPort(controller, controller.outputs)
    position = {name: i for i, name in enumerate(plant.outputs)}
    measured = RealPort(controller, MEASURED)
    torques = RealPort(plant, ("tau_q", "tau_r"))
    torque_position = [controller.outputs.index(n) for n in ("tau_q", "tau_r")]
    steps = round((stop_time - start_time) / step)
    recorded = np.empty((steps + 1, plant_outputs.count + controller_outputs.count))
    plant_step, controller_step = plant.slave.doStep, controller.slave.doStep
    for k in range(steps + 1):
        time = start_time + k * step
        state = plant_outputs.read()
        for i, name in enumerate(MEASURED):
            measured.values[i] = state[position[name]]
        measured.write()
        control = controller_outputs.read()
        torques.values[0], torques.values[1] = control[torque_position[0]], control[torque_position[1]]
        torques.write()
        recorded[k, :plant_outputs.count] = state
        recorded[k, plant_outputs.count:] = controller_outputs.read()
        if k < steps:
            plant_step(time, step)
            controller_step(time, step)
    names = [f"plant.{n}" for n in plant.outputs] + [f"controller.{n}" for n in controller.outputs]
    return dict(zip(names, recorded.T))


def pair(plant_fmu, controller_fmu, plant_values=None):
    return (Driver(plant_fmu, "plant", plant_values).initialize(),
            Driver(controller_fmu, "controller").initialize())


def relative_differences(run, reference):
    """Per output: max over the points of |run - reference|, relative to the output's largest
    magnitude over the run (an output crossing zero has no pointwise relative error)."""
    return {name: float(np.max(np.abs(run[name] - reference[name])) / max(np.max(np.abs(reference[name])), 1e-300))
            for name in reference}


# ------------------------------------------------------------------ fixtures
@pytest.fixture(scope="session")
def python_reference():
    """The 600 s Python closed loop of each (controller, parameter set), run once per session."""
    runs = {}

    def reference(project_fmus, controller, parameter_set):
        key = (controller, parameter_set)
        if key not in runs:
            plant, control = pair(project_fmus["AuvPlant"], project_fmus[controller],
                                  PLANT_PARAMETER_SETS[parameter_set])
            runs[key] = closed_loop(plant, control, STOP_TIME)
        return runs[key]
    return reference


def native(native_fmus, name, fmi_version):
    return native_fmus[name + SUFFIX[fmi_version]]


CROSS_CHECK_FIGURES = {}


# ------------------------------------------------------------------ cross-check
@pytest.mark.parametrize("fmi_version", FMI_VERSIONS, ids=lambda v: f"native-fmi{v}")
@pytest.mark.parametrize("controller, parameter_set", [
    ("SpController", "paper"), ("SpController", "no_disturbance"), ("SpController", "perturbed_model"),
    ("SpController", "saturated"), ("SpController", "gaussian_noise"),
    ("BacksteppingController", "paper"), ("BacksteppingController", "saturated"),
    ("SpAntiWindupController", "paper"), ("SpAntiWindupController", "saturated"),
    ("BacksteppingAntiWindupController", "paper"), ("BacksteppingAntiWindupController", "saturated")])
def test_native_fmus_give_the_python_outputs_at_every_communication_point(
        project_fmus, native_fmus, python_reference, controller, parameter_set, fmi_version):
    reference = python_reference(project_fmus, controller, parameter_set)
    plant, control = pair(native(native_fmus, "AuvPlant", fmi_version), native(native_fmus, controller, fmi_version),
                          PLANT_PARAMETER_SETS[parameter_set])
    run = closed_loop(plant, control, STOP_TIME)
    assert set(run) == set(reference)
    differences = relative_differences(run, reference)
    identical = all(np.array_equal(run[name], reference[name]) for name in reference)
    CROSS_CHECK_FIGURES[(controller, parameter_set, fmi_version)] = (max(differences.values()), identical)
    print(f"\n{controller} {parameter_set} FMI {fmi_version}: max relative difference "
          f"{max(differences.values()):.3g}, bit-identical: {identical}")
    worst = max(differences, key=differences.get)
    assert differences[worst] <= TOLERANCE_OF.get((controller, parameter_set), RELATIVE_TOLERANCE), \
        (worst, differences[worst])
    assert not any(status for driver in (plant, control) for status in driver.statuses)


@pytest.mark.parametrize("fmi_version", FMI_VERSIONS)
@pytest.mark.parametrize("parameter_set", ["paper", "saturated", "gaussian_noise"])
def test_a_varying_communication_step_gives_the_python_plant_outputs(project_fmus, host_native_fmus,
                                                                     fmi_version, parameter_set):
    """Steps that cut noise slots and torque ramps anywhere (canHandleVariableCommunicationStepSize)."""
    runs = []
    for fmu in (project_fmus["AuvPlant"], native(host_native_fmus, "AuvPlant", fmi_version)):
        plant = Driver(fmu, "plant", PLANT_PARAMETER_SETS[parameter_set]).initialize()
        time, outputs = 0.0, []
        for step in (0.013, 0.05, 0.0371, 0.1, 0.0029, 1.234, 0.25, 0.6, 0.01, 2.0):
            plant.set("tau_q", 30.0 * math.sin(time))  # beyond the saturated set's 13 N m, at times
            plant.set("tau_r", -2.0 - 10.0 * time)
            plant.do_step(time, step)
            time += step
            outputs.append(plant.get(*plant.outputs))
        assert not any(plant.statuses)
        runs.append(np.array(outputs))
    assert np.max(np.abs(runs[1] - runs[0]) / np.maximum(np.max(np.abs(runs[0]), axis=0), 1e-300)) <= RELATIVE_TOLERANCE


# ------------------------------------------------------------------ modelDescription
def model_description_xml(fmu_path, member="modelDescription.xml"):
    with zipfile.ZipFile(fmu_path) as archive:
        return etree.fromstring(archive.read(member))


NAMES = tuple(native_models())


@pytest.mark.parametrize("fmi_version", FMI_VERSIONS)
@pytest.mark.parametrize("name", NAMES)
def test_native_model_description_is_valid(native_fmus, name, fmi_version):
    fmu = native(native_fmus, name, fmi_version)
    assert validate_fmu(str(fmu)) == []
    schema = etree.XMLSchema(etree.parse(str(SCHEMAS / f"fmi{fmi_version}" / f"fmi{fmi_version}ModelDescription.xsd")))
    assert schema.validate(model_description_xml(fmu)), schema.error_log
    if fmi_version == 3:
        schema = etree.XMLSchema(etree.parse(str(SCHEMAS / "fmi3" / "fmi3BuildDescription.xsd")))
        assert schema.validate(model_description_xml(fmu, "sources/buildDescription.xml")), schema.error_log


def canonical(element):
    """An element as (tag, attributes, children), whitespace ignored."""
    return element.tag, dict(element.attrib), [canonical(child) for child in element]


def scalar_variables(document):
    """{name: (attributes, type tag, type attributes)} of an FMI 2.0 modelDescription."""
    return {v.get("name"): ({k: v.get(k) for k in v.keys()}, v[0].tag, dict(v[0].attrib))
            for v in document.iter("ScalarVariable")}


def fmi2_structure(document):
    names = [v.get("name") for v in document.iter("ScalarVariable")]

    def by_name(indices):
        return tuple(names[int(i) - 1] for i in (indices or "").split())
    outputs = {names[int(u.get("index")) - 1]: (by_name(u.get("dependencies")), u.get("dependenciesKind"))
               for u in document.find("ModelStructure/Outputs")}
    initial = {names[int(u.get("index")) - 1] for u in document.find("ModelStructure/InitialUnknowns")}
    return outputs, initial


def fmi3_structure(document):
    names = {v.get("valueReference"): v.get("name") for v in document.find("ModelVariables")}

    def by_name(references):
        return tuple(names[r] for r in (references or "").split())
    outputs = {names[u.get("valueReference")]: (by_name(u.get("dependencies")), u.get("dependenciesKind"))
               for u in document.find("ModelStructure").iter("Output")}
    initial = {names[u.get("valueReference")] for u in document.find("ModelStructure").iter("InitialUnknown")}
    return outputs, initial


@pytest.mark.parametrize("fmi_version", FMI_VERSIONS)
@pytest.mark.parametrize("name", NAMES)
def test_native_model_description_matches_the_python_twin(project_fmus, native_fmus, name, fmi_version):
    """The Python twin's variables, structure and units, and Model Exchange's after them: the
    variables native_build adds (local states, event indicators, derivatives), the states
    among the outputs' dependencies, the states and derivatives among the initial unknowns."""
    from auv_cosim.native_build import model_exchange_variables
    added = [v.name for v in model_exchange_variables(name, registry.MODELS[name].python_class())]
    states = {state.name for state in registry.MODELS[name].native.continuous_states}

    def without_model_exchange(structure):
        outputs, initial = structure
        return ({output: (tuple(n for n in names if n not in states or n in twin_dependencies.get(output, ())),
                          kinds) for output, (names, kinds) in outputs.items()},
                initial - set(added))
    twin = model_description_xml(project_fmus[name])
    twin_dependencies = {output: names for output, (names, _) in fmi2_structure(twin)[0].items()}
    document = model_description_xml(native(native_fmus, name, fmi_version))
    co_simulation = document.find("CoSimulation")
    state_flag = "FMUstate" if fmi_version == 2 else "FMUState"
    assert co_simulation.get("modelIdentifier") == name + SUFFIX[fmi_version]
    assert co_simulation.get("needsExecutionTool") == "false"
    assert co_simulation.get(f"canGetAndSet{state_flag}") == co_simulation.get(f"canSerialize{state_flag}") == "true"
    assert co_simulation.get("canHandleVariableCommunicationStepSize") == "true"
    for tag in ("DefaultExperiment", "LogCategories"):
        assert canonical(document.find(tag)) == canonical(twin.find(tag))
    twin_units = {u.get("name"): canonical(u) for u in twin.iter("Unit")}
    units = {u.get("name"): canonical(u) for u in document.iter("Unit")}
    assert {k: v for k, v in units.items() if k in twin_units} == twin_units
    expected = scalar_variables(twin)
    if fmi_version == 2:
        assert document.get("guid") != twin.get("guid")
        assert {k: v for k, v in scalar_variables(document).items() if k in expected} == expected
        assert [v.get("name") for v in document.iter("ScalarVariable")] == [*expected, *added]
        outputs, initial = without_model_exchange(fmi2_structure(document))
        assert {o: names for o, (names, _) in outputs.items()} == twin_dependencies
        assert initial == fmi2_structure(twin)[1]
        listed = {f.get("name") for f in co_simulation.iter("File")}
        with zipfile.ZipFile(native(native_fmus, name, fmi_version)) as archive:
            assert listed <= {Path(n).name for n in archive.namelist() if n.startswith("sources/")}
    else:
        fmi3_type = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}
        variables = {v.get("name"): v for v in document.find("ModelVariables")}
        time = variables.pop("time")
        assert (time.get("causality"), time.tag) == ("independent", "Float64")
        assert list(variables) == [*expected, *added]
        for variable_name, (attributes, tag, type_attributes) in expected.items():
            element = variables[variable_name]
            assert element.tag == fmi3_type[tag]
            assert dict(element.attrib) == {**attributes, **type_attributes}, variable_name
        outputs, initial = without_model_exchange(fmi3_structure(document))
        assert {o: names for o, (names, _) in outputs.items()} == twin_dependencies
        assert initial == fmi2_structure(twin)[1]


def test_instantiation_token_is_fixed(native_fmus, tmp_path):
    from auv_cosim.native_build import build_native_fmu
    again = build_native_fmu("SpController", 3, tmp_path)
    assert (model_description_xml(again).get("instantiationToken")
            == model_description_xml(native_fmus["SpController_fmi3"]).get("instantiationToken"))


def test_a_wrong_token_is_refused_at_instantiation(native_fmus):
    for fmi_version in FMI_VERSIONS:
        with pytest.raises(RuntimeError, match=r"Instantiate\w* of instance 'instance' returned no "
                                               r"instance: .*does not match"):
            Driver(native(native_fmus, "AuvPlant", fmi_version), token="{00000000-0000-0000-0000-000000000000}")


# ------------------------------------------------------------------ the shared libraries and sources
def shared_library(fmu_path, folder):
    """This machine's binary of the FMU, extracted into ``folder``."""
    from fmpy import platform, platform_tuple
    with zipfile.ZipFile(fmu_path) as archive:
        (binary,) = [n for n in archive.namelist() if n.split("/")[:2] in (["binaries", platform],
                                                                           ["binaries", platform_tuple])]
        return Path(archive.extract(binary, folder))


def test_shared_libraries_link_no_python(native_fmus, tmp_path):
    for fmu_name, fmu_path in native_fmus.items():
        library = shared_library(fmu_path, tmp_path / fmu_name)
        linked = subprocess.run(["ldd", str(library)], capture_output=True, text=True, check=True).stdout
        assert "python" not in linked.lower(), linked
        needed = subprocess.run(["readelf", "-d", str(library)], capture_output=True, text=True, check=True).stdout
        assert set(re.findall(r"Shared library: \[([^\]]+)\]", needed)) <= {"libm.so.6", "libc.so.6"}, needed
        undefined = subprocess.run(["nm", "-D", "--undefined-only", str(library)], capture_output=True, text=True,
                                   check=True).stdout
        assert not re.search(r"\bPy", undefined), undefined



def test_every_c_file_of_the_tree_is_found_by_its_name_from_its_layers_folder():
    files = hand_written_c_files()
    assert {path.parent.relative_to(native_build.C_SOURCES).parts[0] for path in files.values()} == \
        {"core", "fmi", "models"}
    assert files["plant.c"].parent.name == "core" and files["fmi_common.h"].parent.name == "fmi"
    assert files["sp_controller_model.c"].parent.name == "SpController"


def test_two_c_files_of_one_name_are_refused_as_an_fmus_flat_sources_could_not_hold_them(tmp_path, monkeypatch):
    for folder in ("core", "models/Toy"):
        (tmp_path / folder).mkdir(parents=True)
        (tmp_path / folder / "plant.c").write_text("/* one of two */\n")
    monkeypatch.setattr(native_build, "C_SOURCES", tmp_path)
    with pytest.raises(NativeBuildError, match=r"models/Toy/plant.c and core/plant.c: two C files of one name"):
        hand_written_c_files()

# ------------------------------------------------------------------ FMU state
@pytest.mark.parametrize("fmi_version", FMI_VERSIONS)
@pytest.mark.parametrize("parameter_set", ["paper", "saturated"])
def test_saved_and_serialized_states_reproduce_a_run_bit_for_bit(native_fmus, fmi_version, parameter_set):
    """In the saturated set the plant's state includes the rate limiter's applied torques."""
    plant_values = PLANT_PARAMETER_SETS[parameter_set]
    plant, control = pair(native(native_fmus, "AuvPlant", fmi_version), native(native_fmus, "SpController", fmi_version),
                          plant_values)
    closed_loop(plant, control, 100.0)
    saved = [driver.get_state() for driver in (plant, control)]
    serialized = [driver.serialize(state) for driver, state in zip((plant, control), saved)]
    first = closed_loop(plant, control, 200.0, start_time=100.0)
    for driver, state in zip((plant, control), saved):
        driver.set_state(state)
    second = closed_loop(plant, control, 200.0, start_time=100.0)
    assert all(np.array_equal(first[name], second[name]) for name in first)
    # A fresh pair of instances, given the serialized states, continues the same run.
    fresh = pair(native(native_fmus, "AuvPlant", fmi_version), native(native_fmus, "SpController", fmi_version),
                 plant_values)
    for driver, data in zip(fresh, serialized):
        driver.set_state(driver.deserialize(data))
    third = closed_loop(*fresh, 200.0, start_time=100.0)
    assert all(np.array_equal(first[name], third[name]) for name in first)


def test_a_serialized_state_of_another_fmu_is_refused(native_fmus):
    plant = Driver(native_fmus["AuvPlant_native"], "plant").initialize()
    control = Driver(native_fmus["SpController_native"], "controller").initialize()
    data = control.serialize(control.get_state())
    assert plant.call(plant.deserialize, data) is None and plant.statuses[-1] == ERROR
    assert plant.logged("fmi2DeSerializeFMUstate", "not a state of AuvPlant_native")


# ------------------------------------------------------------------ bad input: the Python twin's messages
def scenario_non_finite_plant_input(fmus, version, value=math.nan):
    plant = Driver(fmus["AuvPlant"], "plant").initialize()
    plant.do_step(0.0, 0.5)
    plant.set("tau_q", value)
    kept = plant.get("tau_q")
    plant.do_step(0.5, 0.01)
    return plant, kept


def scenario_non_finite_controller_input(fmus, version):
    control = Driver(fmus["SpController"], "controller").initialize()
    control.set("y", 20.0)
    control.set("q", math.nan)
    control.do_step(0.0, 0.01)
    return control, None


def scenario_pitch_outside_the_law(fmus, version):
    control = Driver(fmus["SpController"], "controller").initialize()
    control.set("y", 20.0)
    control.set("theta", 1.2)
    control.get("tau_q")  # the native FMU returns Error here: the outputs cannot be computed
    torque = control.get("tau_q")
    control.do_step(0.0, 0.01)
    return control, [math.isnan(v) for v in torque]


def scenario_zero_inputs_before_and_after_the_start(fmus, version):
    """Zeros before the first step (fmpy's simulate_ssp): a warning, torques 0, no refusal;
    the same geometry once engaged: refused as before."""
    control = Driver(fmus["SpController"], "controller").initialize()
    for name in MEASURED:
        control.set(name, 0.0)
    torques = control.get("tau_q", "tau_r")
    control.do_step(0.0, 0.01)
    control.set("y", 20.0)
    control.set("u", 1.0)
    control.do_step(0.01, 0.01)  # engaged here
    control.set("y", 0.0)
    control.get("tau_q")  # the native FMU returns Error here: the outputs cannot be computed
    control.do_step(0.02, 0.01)
    return control, torques


def scenario_invalid_parameters(fmus, version):
    plant = Driver(fmus["AuvPlant"], "plant", {"m55": -80.0, "integration_step": 0.0, "noise_slot": math.nan})
    plant.initialize()
    plant.do_step(0.0, 0.01)
    control = Driver(fmus["SpController"], "controller", {"lambda_q": 0.0, "path_radius": -30.0, "k7": -1.0,
                                                     "path_type": 3})
    control.initialize()
    control.do_step(0.0, 0.01)
    plant.messages += control.messages
    plant.statuses += control.statuses
    return plant, None


def scenario_singular_initial_pitch(fmus, version):
    plant = Driver(fmus["AuvPlant"], "plant", {"theta0": 1.5, "plant_min_cos_theta": 0.2}).initialize()
    plant.do_step(0.0, 0.01)
    return plant, None


def scenario_bad_steps(fmus, version):
    plant = Driver(fmus["AuvPlant"], "plant").initialize()
    for step in (0.0, -0.01, math.nan):
        plant.do_step(0.0, step)
    plant.do_step(0.0, 0.01)
    plant.do_step(0.5, 0.01)
    plant.set("m", 200.0)  # a fixed parameter after initialization
    return plant, plant.get("x")


SCENARIOS = {name[len("scenario_"):]: function for name, function in list(globals().items())
             if name.startswith("scenario_")}


@pytest.mark.parametrize("fmi_version", FMI_VERSIONS)
@pytest.mark.parametrize("scenario", SCENARIOS)
def test_bad_input_gives_the_python_twins_messages_and_statuses(project_fmus, host_native_fmus, scenario,
                                                                fmi_version):
    """The same log, message for message; the same statuses, except that the native FMU
    returns Error at once where the Python one can only log the refusal (fmi_common.h)."""
    twin, twin_result = SCENARIOS[scenario](project_fmus, 2)
    fmus = {name: native(host_native_fmus, name, fmi_version) for name in ("AuvPlant", "SpController")}
    driver, result = SCENARIOS[scenario](fmus, fmi_version)
    normalized = [(status, message.replace("fmi3DoStep", "fmi2DoStep")) for status, message in driver.messages]
    assert normalized == twin.messages
    assert result == twin_result
    assert len(driver.statuses) == len(twin.statuses)
    for python_status, native_status in zip(twin.statuses, driver.statuses):
        assert python_status == native_status or (python_status, native_status) == (OK, ERROR), \
            (twin.statuses, driver.statuses)
    assert DISCARD in driver.statuses and ERROR in driver.statuses


@pytest.mark.parametrize("controller", ["SpController", "BacksteppingController"])
@pytest.mark.parametrize("implementation", ["python", "native-fmi2", "native-fmi3"])
def test_the_laws_validity_bound_is_a_parameter_of_both_controllers(project_fmus, host_native_fmus,
                                                                   controller, implementation):
    """theta = 1.2 rad has |cos theta| = 0.362: outside the default region |cos theta| > 0.5
    and outside 0.4, inside 0.3."""
    fmu = (project_fmus[controller] if implementation == "python"
           else native(host_native_fmus, controller, int(implementation[-1])))
    for bound, inside in ((0.5, False), (0.4, False), (0.3, True)):
        control = Driver(fmu, "controller", {"min_cos_theta": bound}).initialize()
        control.set("y", 20.0)
        control.set("theta", 1.2)
        torques = control.get("tau_q", "tau_r")
        control.do_step(0.0, 0.01)
        if inside:
            assert all(map(math.isfinite, torques)) and not any(control.statuses), bound
        else:
            assert control.statuses[-1] == DISCARD, bound
            assert control.logged("|cos theta| = 0.362 is outside the law's region "
                                  f"|cos theta| > min_cos_theta = {bound:g}")


def test_refusals_return_error_at_once(host_native_fmus):
    plant = Driver(host_native_fmus["AuvPlant_native"], "plant", {"m55": -80.0})
    assert plant.statuses == [ERROR]
    assert plant.logged("parameter 'm55' = -80.0 refused at t = 0 s: it must be > 0; the previous value 80.0 is kept")
    plant.initialize()
    plant.set("tau_r", math.inf)
    assert plant.statuses[-1] == ERROR
    assert plant.get("tau_r") == [0.0]
    singular = Driver(host_native_fmus["AuvPlant_fmi3"], "plant",
                      {"theta0": 1.5, "plant_min_cos_theta": 0.2})
    singular.initialize()
    assert singular.statuses[-1] == ERROR  # exitInitializationMode
    assert singular.logged("initialization: pitch theta = 1.5 rad at t = 0 s", "plant_min_cos_theta = 0.2")


# ------------------------------------------------------------------ call sequence
@pytest.mark.parametrize("fmi_version", FMI_VERSIONS)
def test_illegal_calls_return_error_naming_the_call_and_the_state(host_native_fmus, fmi_version):
    prefix = f"fmi{fmi_version}"
    plant = Driver(native(host_native_fmus, "AuvPlant", fmi_version), "plant")
    plant.get("x")
    assert plant.statuses[-1] == ERROR
    get_name = "fmi2GetReal" if fmi_version == 2 else "fmi3GetFloat64"
    assert plant.logged(f"plant: {get_name} called in state 'instantiated'")
    plant.do_step(0.0, 0.01)
    assert plant.statuses[-1] == ERROR
    assert plant.logged(f"{prefix}DoStep called in state 'instantiated'; initialization must be exited first")
    plant.exit_initialization()
    assert plant.statuses[-1] == ERROR
    assert plant.logged(f"{prefix}ExitInitializationMode called in state 'instantiated'; "
                        "it is allowed in state 'initialization' only")
    plant.initialize()
    assert plant.statuses[-1] == OK
    plant.enter_initialization()
    assert plant.statuses[-1] == ERROR and plant.logged(f"{prefix}EnterInitializationMode called in state 'stepping'")
    plant.set("x", 1.0)
    assert plant.statuses[-1] == ERROR and plant.logged("output 'x' cannot be set")
    plant.call(plant.slave.getReal if fmi_version == 2 else plant.slave.getFloat64, [9999])
    assert plant.statuses[-1] == ERROR and plant.logged("value reference 9999 is not a variable of AuvPlant")
    plant.call(plant.slave.terminate)
    plant.do_step(0.0, 0.01)
    assert plant.statuses[-1] == ERROR
    assert plant.logged(f"{prefix}DoStep called in state 'terminated'; it is allowed in state 'stepping' only")
    assert plant.get("x") == [0.0]  # values may still be read after terminate
    plant.call(plant.slave.reset)
    plant.initialize()
    plant.do_step(0.0, 0.01)
    assert plant.statuses[-1] == OK  # usable again after reset


def test_fmi3_refuses_event_mode_and_a_mismatched_value_count(host_native_fmus):
    plant = Driver(host_native_fmus["AuvPlant_fmi3"], "plant").initialize()
    plant.call(plant.slave.enterEventMode)
    assert plant.statuses[-1] == ERROR and plant.logged("fmi3EnterEventMode is not provided")
    values = (ctypes.c_double * 1)()
    references = (ctypes.c_uint32 * 2)(plant.references["x"], plant.references["y"])
    plant.call(plant.slave.fmi3GetFloat64, plant.slave.component, references, 2, values, 1)
    assert plant.statuses[-1] == ERROR and plant.logged("2 value references but 1 values")


def test_fmi3_time_reads_back_the_communication_point_and_cannot_be_set(host_native_fmus):
    """FMI 3.0 declares the independent variable: "[The actual value can be inquired with
    fmi3Get{VariableType}]", and only fmi3EnterInitializationMode and fmi3DoStep set it."""
    for name in NAMES:
        driver = Driver(native(host_native_fmus, name, 3), "time_reader")
        driver.setup(2.5)
        driver.enter_initialization()
        assert driver.get("time") == [2.5]
        driver.exit_initialization()
        points = [2.5]
        for step in (0.01, 0.25, 1e-3):
            driver.do_step(points[-1], step)
            points.append(points[-1] + step)
            assert driver.get("time", "time") == [points[-1]] * 2
        assert not any(driver.statuses)
        driver.set("time", 7.0)
        assert driver.statuses[-1] == ERROR and driver.get("time") == [points[-1]]
        assert driver.logged("fmi3SetFloat64", "'time', the independent variable")


def test_controller_output_is_direct_feedthrough(host_native_fmus):
    """Reading tau_q after setting inputs returns the law at those inputs, no step needed."""
    control = Driver(host_native_fmus["SpController_fmi3"], "controller").initialize()
    control.set("y", 20.0)
    before = control.get("tau_r")
    control.set("psi", 0.1)
    assert control.get("tau_r") != before


# ------------------------------------------------------------------ SSP variants
def test_a_native_system_is_written_again_only_when_one_of_its_fmus_is_newer(host_native_fmus, tmp_path):
    fmus = tmp_path / "fmu"
    fmus.mkdir()
    for model in native_models():
        shutil.copy(host_native_fmus[f"{model}_native"], fmus)

    def build():
        ssps = native_build.build_native_ssps(fmu_dir=fmus, ssp_dir=tmp_path / "ssp", fmi_versions=(2,))
        return {name: path.stat().st_mtime_ns for name, path in ssps.items()}
    written = build()
    assert build() == written
    later = max(written.values()) / 1e9 + 10
    os.utime(fmus / "SpController_native.fmu", (later, later))
    again = build()
    using = {name for name in written if registry.systems()[name.split("_native")[0]].name == "SpController"}
    assert using and {name for name in written if again[name] != written[name]} == using


def test_a_native_fmu_older_than_its_c_files_is_built_again_when_its_system_is_asked_for(host_native_fmus, tmp_path):
    fmus = tmp_path / "fmu"
    fmus.mkdir()
    for model in native_models():
        shutil.copy(host_native_fmus[f"{model}_native"], fmus)
    oldest_c_file = min(path.stat().st_mtime for path in native_build.hand_written_c_files().values())
    stale = fmus / "SpController_native.fmu"
    os.utime(stale, (oldest_c_file - 10, oldest_c_file - 10))
    kept = {path.name: path.stat().st_mtime_ns for path in fmus.iterdir() if path != stale}
    assert not native_build.native_fmu_is_up_to_date("SpController", 2, fmus)
    native_build.build_native_ssps(fmu_dir=fmus, ssp_dir=tmp_path / "ssp", fmi_versions=(2,))
    assert native_build.native_fmu_is_up_to_date("SpController", 2, fmus)
    assert stale.stat().st_mtime > oldest_c_file
    assert {path.name: path.stat().st_mtime_ns for path in fmus.iterdir() if path != stale} == kept
    assert validate_fmu(str(stale)) == []


@pytest.mark.parametrize("archive", ["auv_sp_native", "auv_sp_fmi3"])
def test_native_ssps_run_in_the_orchestrate_master(native_ssps, archive, tmp_path):
    run = subprocess.run([sys.executable, "-m", "orchestrate.cli", "run", str(native_ssps[archive]),
                          "--stop-time", "20", "--no-plot", "--output", str(tmp_path)],
                         capture_output=True, text=True, cwd=REPOSITORY, timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    with zipfile.ZipFile(native_ssps[archive]) as package:
        assert f"resources/SpController{archive[len('auv_sp'):]}.fmu" in package.namelist()


def test_ecos_command_line_runs_the_native_ssp_without_preloading_python(native_ssps, tmp_path):
    """The native FMI 2.0 SSP in the Ecos command line, no LD_PRELOAD, 600 s, and the vehicle
    on the helix (|e_v|, |e_h| < 0.05 m after 300 s, the bound the Python closed loop of
    test_auv_fmus.py is held to)."""
    ecospy = pytest.importorskip("ecospy")
    shipped = Path(ecospy.__file__).parent / "binaries" / "ecos"
    if not shipped.is_file():
        pytest.skip(f"ecospy has no command line binary at {shipped}")
    command = tmp_path / "ecos"
    command.write_bytes(shipped.read_bytes())
    command.chmod(0o755)
    environment = {key: value for key, value in os.environ.items() if key != "LD_PRELOAD"}
    run = subprocess.run([str(command), "simulate", "--path", str(native_ssps["auv_sp_native"]), "--stepSize",
                          str(STEP), "--stopTime", str(STOP_TIME), "--logLevel", "warn"],
                         cwd=tmp_path, env=environment, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    with open(tmp_path / "auv_sp_native.csv", newline="") as file:
        reader = csv.reader(file, skipinitialspace=True)
        header = [name.split("[")[0] for name in next(reader)]
        data = np.array([[float(value) for value in row] for row in reader])
    time = data[:, header.index("time")]
    assert time[-1] >= STOP_TIME - STEP - 1e-9
    late = time > 300.0
    for error in ("controller::e_v", "controller::e_h"):
        assert np.max(np.abs(data[late, header.index(error)])) < 0.05, error
