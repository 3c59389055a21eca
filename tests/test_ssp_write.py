"""Writing SSP systems: the AUV packages (structure, parameter sets, schema validity) and
the writer's checks of connections and parameter values against the FMUs."""

import re
import zipfile

import pytest
from lxml import etree

from conftest import TESTS
from auv_cosim.ssp import auv_systems
from auv_cosim.systems import write_auv_ssp
from orchestrate.errors import OrchestrateError
from orchestrate.master.plan import make_plan
from orchestrate.ssp.reader import open_system, select_parameter_sets
from orchestrate.ssp.schema import NS, SSD_NAME, schema
from orchestrate.ssp.writer import SystemDescription, write_folder, write_ssp
from auv_core.parameters import ALL_TABLES

DEFAULTS = {p.name: p.default for table in ALL_TABLES for p in table}
AUV_SYSTEMS = ("auv_sp", "auv_backstepping")
PARAMETER_SETS = ("paper", "no_disturbance", "perturbed_model", "saturated")
#: Each system's sets: those of the plant, and the backstepping law's hand tuning in its own system.
SYSTEM_SETS = {"auv_sp": PARAMETER_SETS, "auv_backstepping": (*PARAMETER_SETS, "matched_convergence")}


@pytest.fixture(scope="module")
def archives(project_fmus, tmp_path_factory):
    folder = tmp_path_factory.mktemp("auv_ssp")
    return {name: write_auv_ssp(name, project_fmus, folder / f"{name}.ssp") for name in AUV_SYSTEMS}


@pytest.fixture(scope="module")
def counter_fmu(tmp_path_factory):
    from orchestrate.fmi.pythonfmu_build import build_python_fmu
    return build_python_fmu(TESTS / "fmus_ssp" / "Counter.py", tmp_path_factory.mktemp("counter"))


@pytest.mark.parametrize("name", AUV_SYSTEMS)
def test_every_document_of_the_auv_archives_passes_the_ssp_schemas(archives, name):
    with zipfile.ZipFile(archives[name]) as archive:
        members = archive.namelist()
        assert SSD_NAME in members
        ssvs = [m for m in members if m.endswith(".ssv")]
        assert sorted(ssvs) == sorted(f"resources/{s}.{e}.ssv" for s in SYSTEM_SETS[name]
                                      for e in ("plant", "controller"))
        assert all(m.startswith("resources/") for m in members if m != SSD_NAME)
        documents = [(SSD_NAME, "SystemStructureDescription.xsd")] + \
                    [(m, "SystemStructureParameterValues.xsd") for m in ssvs]
        for member, schema_file in documents:
            tree = etree.fromstring(archive.read(member)).getroottree()
            assert schema(schema_file).validate(tree), (member, schema(schema_file).error_log.last_error)


@pytest.mark.parametrize("name, controller", [("auv_sp", "SpController"),
                                              ("auv_backstepping", "BacksteppingController")])
def test_auv_archives_hold_plant_and_controller_with_twelve_typed_connections(archives, name, controller):
    with open_system(archives[name]) as system:
        assert list(system.components) == ["plant", "controller"]
        assert system.components["controller"].source == f"resources/{controller}.fmu"
        assert len(system.connections) == 12
        assert [(c.start, c.end) for c in system.connections] == auv_systems.CONNECTIONS
        plant = system.components["plant"].connectors
        assert (plant["x"].kind, plant["x"].type_name, plant["x"].unit) == ("output", "Real", "m")
        assert (plant["tau_q"].kind, plant["tau_q"].unit) == ("input", "N.m")
        assert system.components["controller"].connectors["q"].unit == "rad/s"
        assert {"m", "rad", "m/s", "rad/s", "N.m"} <= set(system.units)
        assert (system.start_time, system.stop_time, system.step_size) == (0.0, 600.0, 0.01)
        assert system.parameter_set_names() == list(SYSTEM_SETS[name])
        # the whole system checks out against its FMUs, in every parameter set
        for parameter_set in system.parameter_set_names():
            make_plan(system, parameter_set)


def test_step_size_is_also_in_the_osp_annotation_libcosim_reads(archives):
    with zipfile.ZipFile(archives["auv_sp"]) as archive:
        document = etree.fromstring(archive.read(SSD_NAME))
    osp = "http://opensimulationplatform.com/SSP/OSPAnnotations"
    steps = document.findall(f".//{{{NS['ssd']}}}DefaultExperiment//{{{osp}}}FixedStepAlgorithm")
    assert [s.get("baseStepSize") for s in steps] == ["0.01"]


def applied_values(archive, parameter_set):
    """{(component, variable): value} that orchestrate applies for ``parameter_set``."""
    with open_system(archive) as system:
        return {(s.element, p.name): p.value for s in select_parameter_sets(system, parameter_set)
                for p in s.values}


def test_paper_set_is_the_table_defaults_and_the_default_set(archives, project_fmus):
    from fmpy.model_description import read_model_description
    paper = applied_values(archives["auv_sp"], "paper")
    assert applied_values(archives["auv_sp"], None) == paper
    for element, fmu in (("plant", "AuvPlant"), ("controller", "SpController")):
        parameters = [v.name for v in read_model_description(str(project_fmus[fmu])).modelVariables
                      if v.causality == "parameter" and v.name in DEFAULTS]
        assert parameters and all(paper[(element, name)] == DEFAULTS[name] for name in parameters)
    # the controller's inputs start where the plant starts (engines that read its outputs
    # before setting its inputs see the vehicle there)
    assert paper[("controller", "y")] == DEFAULTS["y0"]
    assert paper[("controller", "u")] == DEFAULTS["surge_speed"]


def test_no_disturbance_switches_the_disturbances_off_and_changes_nothing_else(archives):
    paper = applied_values(archives["auv_sp"], "paper")
    calm = applied_values(archives["auv_sp"], "no_disturbance")
    assert calm[("plant", "disturbance_enabled")] is False
    assert {key for key in paper if paper[key] != calm[key]} == {("plant", "disturbance_enabled")}


def test_matched_convergence_is_the_backstepping_hand_tuning_and_changes_nothing_else(archives):
    from auv_core.parameters import BACKSTEPPING_MATCHED_CONVERGENCE
    paper = applied_values(archives["auv_backstepping"], "paper")
    tuned = applied_values(archives["auv_backstepping"], "matched_convergence")
    assert {key[1]: tuned[key] for key in tuned if tuned[key] != paper[key]} == {
        name: value for name, value in BACKSTEPPING_MATCHED_CONVERGENCE.items() if value != DEFAULTS[name]}
    assert all(key[0] == "controller" for key in tuned if tuned[key] != paper[key])


def test_saturated_switches_the_plants_actuator_limits_on_and_changes_nothing_else(archives):
    paper = applied_values(archives["auv_sp"], "paper")
    saturated = applied_values(archives["auv_sp"], "saturated")
    switches = {("plant", "torque_limit_enabled"), ("plant", "rate_limit_enabled")}
    assert all(saturated[key] is True and paper[key] is False for key in switches)
    assert {key for key in paper if paper[key] != saturated[key]} == switches
    # the limits themselves are the table's, fin-sized for this vehicle (auv_core.parameters)
    assert saturated[("plant", "max_pitch_torque")] == DEFAULTS["max_pitch_torque"] == 13.0
    assert saturated[("plant", "max_yaw_torque_rate")] == DEFAULTS["max_yaw_torque_rate"] == 26.0


@pytest.mark.parametrize("name", AUV_SYSTEMS)
def test_perturbed_model_puts_the_plant_20_percent_off_the_controllers_nominal_model(archives, name):
    paper = applied_values(archives[name], "paper")
    perturbed = applied_values(archives[name], "perturbed_model")
    coefficients = ("m11", "m22", "m33", "m55", "m66", "Y_v", "Y_vv", "Z_w", "Z_ww",
                    "M_q", "M_qq", "N_r", "N_rr")
    for coefficient in coefficients:
        assert perturbed[("plant", coefficient)] == pytest.approx(1.2 * DEFAULTS[coefficient], rel=1e-15)
        # the controller keeps the nominal model
        assert perturbed[("controller", coefficient)] == DEFAULTS[coefficient]
    changed = {key for key in paper if paper[key] != perturbed[key]}
    assert changed == {("plant", c) for c in coefficients}


# ------------------------------------------------------------------------------ any FMUs
def two_gains(toy_fmus, connections, parameter_sets=None):
    return SystemDescription("gains", {"first": toy_fmus["Gain"], "second": toy_fmus["Gain"]},
                             connections, parameter_sets or {}, stop_time=1.0, step_size=0.1)


def test_a_written_system_of_any_fmus_runs(tmp_path, toy_fmus):
    system = two_gains(toy_fmus, [("first.y", "second.u")],
                       {"base": {"first": {"k": 3.0}, "second": {"b": 1.0}}})
    archive = write_ssp(system, tmp_path / "gains.ssp")
    folder = write_folder(system, tmp_path / "gains")
    for path in (archive, folder):
        with open_system(path) as read:
            assert [(c.start, c.end) for c in read.connections] == [("first.y", "second.u")]
            plan = make_plan(read)
            assert [(c, v.name, value) for c, v, value in plan.parameter_values] == [
                ("first", "k", 3.0), ("second", "b", 1.0)]
            assert (plan.stop_time, plan.step_size) == (1.0, 0.1)


@pytest.mark.parametrize("connection, message", [
    (("first.u", "second.u"), "the start must be an output, 'first.u' is input"),
    (("first.y", "second.y"), "the end must be an input, 'second.y' is output"),
    (("first.nothing", "second.u"), "component 'first' has no input or output 'nothing'"),
    (("first.k", "second.u"), "component 'first' has no input or output 'k'"),
    (("third.y", "second.u"), "no component named 'third'"),
], ids=["from input", "to output", "unknown connector", "parameter", "unknown component"])
def test_bad_connection_is_refused_and_nothing_written(tmp_path, toy_fmus, connection, message):
    target = tmp_path / "bad.ssp"
    with pytest.raises(OrchestrateError, match=message):
        write_ssp(two_gains(toy_fmus, [connection]), target)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("start, end, types", [
    ("counter.count", "gain.u", "Integer -> Real"),
    ("gain.y", "counter.enabled", "Real -> Boolean"),
], ids=["integer to real", "real to boolean"])
def test_connection_between_incompatible_types_is_refused(tmp_path, toy_fmus, counter_fmu, start, end, types):
    system = SystemDescription("mixed", {"counter": counter_fmu, "gain": toy_fmus["Gain"]}, [(start, end)])
    with pytest.raises(OrchestrateError, match=f"types differ \\({types}\\)"):
        write_ssp(system, tmp_path / "mixed.ssp")


@pytest.mark.parametrize("values, message", [
    ({"gain_factor": 3.0}, "component 'first' has no variable 'gain_factor'"),
    ({"y": 3.0}, "'first.y' \\(output, continuous\\) cannot be given a start value"),
    ({"k": "three"}, "component 'first': 'k' is Real; 'three' is not a Real value"),
    ({"k": True}, "component 'first': 'k' is Real; True is not a Real value"),
], ids=["unknown", "output", "text for real", "boolean for real"])
def test_bad_parameter_value_is_refused(tmp_path, toy_fmus, values, message):
    system = two_gains(toy_fmus, [], {"bad": {"first": values}})
    with pytest.raises(OrchestrateError, match=f"parameter set 'bad': {message}"):
        write_ssp(system, tmp_path / "bad.ssp")


@pytest.mark.parametrize("components, sets, name", [
    ({"../up": "Gain"}, {}, "component name '../up'"),
    ({"first": "Gain"}, {"a/b": {"first": {"k": 1.0}}}, "parameter set name 'a/b'"),
    ({"first": "Gain"}, {"": {"first": {"k": 1.0}}}, "parameter set name ''"),
], ids=["component", "set with slash", "empty set"])
def test_names_that_would_make_odd_file_names_are_refused(tmp_path, toy_fmus, components, sets, name):
    system = SystemDescription("odd", {e: toy_fmus[f] for e, f in components.items()}, [], sets)
    with pytest.raises(OrchestrateError, match=f"{re.escape(name)}: use letters, digits"):
        write_ssp(system, tmp_path / "odd.ssp")
    assert not (tmp_path / "odd.ssp").exists()


def test_typed_values_are_written_with_their_fmi_types(tmp_path, counter_fmu):
    system = SystemDescription("typed", {"counter": counter_fmu}, [],
                               {"start": {"counter": {"enabled": False, "level": 2.5}}})
    folder = write_folder(system, tmp_path / "typed")
    ssv = etree.parse(str(folder / "resources" / "start.counter.ssv"))
    values = {p.get("name"): (etree.QName(p[0]).localname, p[0].get("value"))
              for p in ssv.iter(f"{{{NS['ssv']}}}Parameter")}
    assert values == {"enabled": ("Boolean", "false"), "level": ("Real", "2.5")}


@pytest.mark.slow
def test_backstepping_on_the_perturbed_plant_converges_onto_the_helix(archives, tmp_path, capsys):
    from orchestrate.cli import main
    from orchestrate.results import read_results
    code = main(["run", str(archives["auv_backstepping"]), "--parameter-set", "perturbed_model",
                 "--stop-time", "200", "--no-plot", "--output", str(tmp_path)])
    assert code == 0, capsys.readouterr().err
    columns, data = read_results(tmp_path / "results.csv")
    settled = data[:, 0] >= 150.0
    # the vehicle starts 10 m off the helix in depth and across its track (paper, section 5)...
    assert abs(data[0, columns.index("controller.e_v")]) == abs(data[0, columns.index("controller.e_h")]) == 10.0
    # ... and 150 s later it is on it, to centimetres, despite the 20 % model error
    for error in ("controller.e_v", "controller.e_h"):
        assert max(abs(data[settled, columns.index(error)])) < 0.05, error


@pytest.mark.parametrize("name", AUV_SYSTEMS)
def test_shipped_archives_bind_one_set_per_element_and_carry_the_omsimulator_annotation(archives, name):
    """SSP 1.0 applies every binding of an element (a later one winning), libcosim the first,
    OMSimulator all in turn: with one binding per element every engine runs the same
    vehicle. The other sets are listed, unbound, for --parameter-set."""
    with zipfile.ZipFile(archives[name]) as archive:
        document = etree.fromstring(archive.read(SSD_NAME))
    components = document.findall(f".//{{{NS['ssd']}}}Component")
    bound = {c.get("name"): [b.get("source") for b in c.iterfind(f".//{{{NS['ssd']}}}ParameterBinding")]
             for c in components}
    assert bound == {element: [f"resources/paper.{element}.ssv"] for element in ("plant", "controller")}
    oms = "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"
    masters = document.findall(f"{{{NS['ssd']}}}System/{{{NS['ssd']}}}Annotations/{{{NS['ssc']}}}Annotation"
                               f"[@type='org.openmodelica']/{{{oms}}}Annotations/{{{oms}}}SimulationInformation/"
                               f"{{{oms}}}FixedStepMaster")
    assert [m.get("stepSize") for m in masters] == ["0.01"]


@pytest.mark.parametrize("parameter_set", PARAMETER_SETS)
@pytest.mark.slow
def test_each_named_set_is_selectable_and_runs_as_an_archive_binding_only_that_set(
        archives, project_fmus, tmp_path, parameter_set):
    """--parameter-set NAME on the shipped archive gives, bit for bit, the run of an archive
    whose one binding per element is NAME (what the archives of before meant by NAME)."""
    from auv_cosim.systems import auv_system
    from orchestrate.api import run
    alone = auv_system("auv_sp", project_fmus)
    alone.parameter_sets = {parameter_set: alone.parameter_sets[parameter_set]}
    reference_archive = write_ssp(alone, tmp_path / f"only_{parameter_set}.ssp")
    options = dict(stop_time=2.0, algorithm="jacobi")
    selected = run(archives["auv_sp"], parameter_set=parameter_set, **options)
    reference = run(reference_archive, **options)
    assert selected.status == reference.status == "ok", selected.error
    assert selected.result.columns == reference.result.columns
    assert (selected.result.data == reference.result.data).all()
    assert applied_values(archives["auv_sp"], parameter_set) == applied_values(reference_archive, None)


def test_only_the_default_set_is_bound_even_on_elements_it_leaves_alone(tmp_path, toy_fmus):
    """The first set named is the default: an element it gives no values keeps no binding,
    and a later set's values for it are an alternative, not a binding."""
    system = two_gains(toy_fmus, [], {"base": {"first": {"k": 2.0}}, "fast": {"second": {"k": 5.0}}})
    with open_system(write_folder(system, tmp_path / "sets")) as opened:
        assert [(s.element, s.name) for s in opened.parameter_sets] == [("first", "base")]
        assert [(s.element, s.name) for s in opened.alternative_sets] == [("second", "fast")]
        assert [(s.element, s.name) for s in select_parameter_sets(opened, "fast")] == [
            ("first", "base"), ("second", "fast")]
