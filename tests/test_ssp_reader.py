"""Reading SSP archives and SSD folders safely, and what the reader makes of them."""

import pytest

from conftest import GAIN, parameter_bindings_xml, ssp_with_extra_entry, write_ssd, write_ssv
from orchestrate.errors import OrchestrateError
from orchestrate.master.plan import make_plan
from orchestrate.ssp.pack import pack_ssp
from orchestrate.ssp.reader import open_system, select_parameter_sets
from orchestrate.ssp.schema import SSD_NAME

RAMP = [("s", "output", "m")]


@pytest.fixture
def chain(tmp_path, toy_fmus):
    return write_ssd(tmp_path / "chain", toy_fmus, {"ramp": ("Ramp", RAMP), "gain": ("Gain", GAIN)},
                     [("ramp.s", "gain.u", 2.5, -1.0)], experiment=(1.0, 4.0, 0.25))


def test_archive_and_folder_read_the_same_system(tmp_path, chain):
    archive = pack_ssp(chain / SSD_NAME, chain / "resources", tmp_path / "chain.ssp")
    with open_system(chain) as from_folder, open_system(archive) as from_archive:
        for system in (from_folder, from_archive):
            assert list(system.components) == ["ramp", "gain"]
            assert system.components["ramp"].connectors["s"].unit == "m"
            connection = system.connections[0]
            assert (connection.start, connection.end, connection.factor, connection.offset) == \
                ("ramp.s", "gain.u", 2.5, -1.0)
            assert (system.start_time, system.stop_time, system.step_size) == (1.0, 4.0, 0.25)
            assert system.components["gain"].fmu_path.is_file()
        extracted = from_archive.components["gain"].fmu_path
    assert not extracted.exists()  # the archive's temporary folder is gone with the context


@pytest.mark.parametrize("entry, symlink, reason", [
    ("../outside.txt", False, "outside the archive folder"),
    ("resources/../../outside.txt", False, "outside the archive folder"),
    ("/etc/evil.txt", False, "outside the archive folder"),
    ("resources/link", True, "symbolic link"),
], ids=["parent", "nested parent", "absolute", "symlink"])
def test_archive_entries_escaping_the_folder_are_refused(tmp_path, chain, entry, symlink, reason):
    archive = ssp_with_extra_entry(tmp_path / "evil.ssp", chain, entry, symlink)
    with pytest.raises(OrchestrateError, match=reason):
        with open_system(archive):
            pass
    assert not (tmp_path / "outside.txt").exists()


def test_xml_with_entities_is_refused(tmp_path, chain):
    ssd = chain / SSD_NAME
    text = ssd.read_text()
    ssd.write_text(text.replace('<ssd:SystemStructureDescription',
                                '<!DOCTYPE lol [<!ENTITY lol "lol">]>\n<ssd:SystemStructureDescription', 1))
    with pytest.raises(OrchestrateError, match="DOCTYPE"):
        with open_system(chain):
            pass


def test_component_source_outside_the_ssp_is_refused(chain):
    ssd = chain / SSD_NAME
    ssd.write_text(ssd.read_text().replace('source="resources/Ramp.fmu"', 'source="../Ramp.fmu"'))
    with pytest.raises(OrchestrateError, match="must be a path inside the SSP"):
        with open_system(chain):
            pass


def test_missing_fmu_is_named(chain):
    (chain / "resources" / "Gain.fmu").unlink()
    with pytest.raises(OrchestrateError, match="component 'gain': source 'resources/Gain.fmu' not found"):
        with open_system(chain):
            pass


def test_parameter_sets_from_ssv_files_and_inline_all_apply_in_order(tmp_path, toy_fmus):
    """SSP 1.0 (ssd:ParameterBinding): every binding applies, a later one over an earlier."""
    folder = tmp_path / "sets"
    (folder / "resources").mkdir(parents=True)
    write_ssv(folder / "resources" / "fast.ssv", "fast", {"ramp.slope": 4.0})
    bindings = parameter_bindings_xml(inline=[("base", {"gain.k": 1.0})], sources=["resources/fast.ssv"])
    write_ssd(folder, toy_fmus, {"ramp": ("Ramp", RAMP), "gain": ("Gain", GAIN)}, [("ramp.s", "gain.u")],
              system_bindings=bindings)
    with open_system(folder) as system:
        assert system.parameter_set_names() == ["base", "fast"]
        for name in (None, "fast", "base"):  # naming a bound set changes nothing: it applies anyway
            applied = select_parameter_sets(system, name)
            assert [(p.name, p.value) for s in applied for p in s.values] == [("gain.k", 1.0), ("ramp.slope", 4.0)]
        assert applied[1].origin == "resources/fast.ssv"
        with pytest.raises(OrchestrateError, match="'slow' does not exist .*available: base, fast"):
            select_parameter_sets(system, "slow")


def test_ssv_failing_its_schema_is_refused(tmp_path, toy_fmus):
    folder = tmp_path / "bad_ssv"
    (folder / "resources").mkdir(parents=True)
    path = write_ssv(folder / "resources" / "bad.ssv", "bad", {"gain.k": 2.0})
    path.write_text(path.read_text().replace('value="2.0"', 'value="two"'))
    write_ssd(folder, toy_fmus, {"gain": ("Gain", GAIN)}, [],
              system_bindings=parameter_bindings_xml(sources=["resources/bad.ssv"]))
    with pytest.raises(OrchestrateError, match=r"bad.ssv: does not conform to the SSP schema"):
        with open_system(folder):
            pass


def test_inline_parameter_set_failing_its_schema_is_refused(tmp_path, toy_fmus):
    bindings = parameter_bindings_xml(inline=[("bad", {"gain.k": 2.0})]).replace('version="1.0" ', "")
    folder = write_ssd(tmp_path / "bad_inline", toy_fmus, {"gain": ("Gain", GAIN)}, [],
                       system_bindings=bindings)
    with pytest.raises(OrchestrateError, match="SystemStructureParameterValues.xsd"):
        with open_system(folder):
            pass


def test_every_binding_of_an_element_applies_the_later_winning_and_the_system_last(tmp_path, toy_fmus):
    """SSP 1.0 (ssd:ParameterBinding): several bindings of one element all apply, a later
    source taking priority; bindings at system level take precedence over the components'."""
    component_bindings = {
        "ramp": parameter_bindings_xml(inline=[("default", {"slope": 1.0}), ("steep", {"slope": 9.0})]),
        "gain": parameter_bindings_xml(inline=[("default", {"k": 2.0})]),
    }
    system_bindings = parameter_bindings_xml(inline=[("override", {"gain.k": 5.0})])
    folder = write_ssd(tmp_path / "levels", toy_fmus, {"ramp": ("Ramp", RAMP), "gain": ("Gain", GAIN)},
                       [("ramp.s", "gain.u")], system_bindings=system_bindings,
                       extra_component_xml=component_bindings)
    with open_system(folder) as system:
        assert [(s.element, s.name) for s in select_parameter_sets(system, None)] == [
            ("ramp", "default"), ("ramp", "steep"), ("gain", "default"), (None, "override")]
        plan = make_plan(system, stop_time=1.0, step_size=0.5)
    assert [(component, variable.name, value) for component, variable, value in plan.parameter_values] == [
        ("ramp", "slope", 1.0), ("ramp", "slope", 9.0), ("gain", "k", 2.0), ("gain", "k", 5.0)]
