"""Hostile and broken SSP input through ``orchestrate run``: each case is refused with a
one-line message before any FMU is instantiated, writes no results, and extracts nothing
outside a temporary folder that is gone afterwards."""

import tempfile

import pytest

from conftest import GAIN, TESTS, parameter_bindings_xml, ssp_with_extra_entry, write_ssd
from orchestrate.master import loop as master
from orchestrate.cli import main
from orchestrate.ssp.schema import SSD_NAME

COUNTER = [("enabled", "input", None, "Boolean"), ("count", "output", None, "Integer"),
           ("level", "input", "m"), ("level_out", "output", "m")]


@pytest.fixture(scope="module")
def fmus(toy_fmus, tmp_path_factory):
    from orchestrate.fmi.pythonfmu_build import build_python_fmu
    counter = build_python_fmu(TESTS / "fmus_ssp" / "Counter.py", tmp_path_factory.mktemp("counter"))
    return {**toy_fmus, "Counter": counter}


@pytest.fixture
def sandbox(tmp_path, monkeypatch):
    """A private temporary folder for the reader, and a master that must not be reached."""
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))

    def instantiate(*_):
        raise AssertionError("an FMU was instantiated for input that should have been refused")
    monkeypatch.setattr(master, "instantiate", instantiate)
    return scratch


def refused(capsys, sandbox, path, *options):
    """Run ``path``; assert the one-line refusal and that nothing was left behind."""
    output = sandbox.parent / "results"
    code = main(["run", str(path), "--no-plot", "--output", str(output), *options])
    err = capsys.readouterr().err
    assert code == 1, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("orchestrate: error: "), err
    assert not output.exists()
    assert list(sandbox.iterdir()) == []  # the extraction folder is gone
    return lines[0]


@pytest.fixture
def gains(tmp_path, fmus):
    return write_ssd(tmp_path / "gains", fmus, {"a": ("Gain", GAIN), "b": ("Gain", GAIN)},
                     [("a.y", "b.u")], experiment=(0.0, 1.0, 0.1))


@pytest.mark.parametrize("entry, symlink, message", [
    ("../outside.txt", False, "would be extracted outside the archive folder"),
    ("resources/../../../outside.txt", False, "would be extracted outside the archive folder"),
    ("{root}/outside.txt", False, "would be extracted outside the archive folder"),
    ("resources\\..\\..\\outside.txt", False, "would be extracted outside the archive folder"),
    ("resources/link.fmu", True, "is a symbolic link"),
], ids=["parent", "nested parent", "absolute", "backslashes", "symlink"])
def test_archive_entry_escaping_the_extraction_folder_is_refused(capsys, sandbox, tmp_path, gains,
                                                                 entry, symlink, message):
    entry = entry.format(root=tmp_path)
    archive = ssp_with_extra_entry(tmp_path / "hostile.ssp", gains, entry, symlink)
    line = refused(capsys, sandbox, archive)
    assert message in line and "hostile.ssp" in line
    assert not (tmp_path / "outside.txt").exists()
    assert not (tmp_path.parent / "outside.txt").exists()


def with_doctype(folder, doctype, reference):
    ssd = folder / SSD_NAME
    text = ssd.read_text()
    text = text.replace("<ssd:SystemStructureDescription", f"{doctype}\n<ssd:SystemStructureDescription", 1)
    ssd.write_text(text.replace('name="gains">', f'name="gains" description="{reference}">', 1))
    return folder


BOMB = ("<!DOCTYPE bomb [<!ENTITY a \"aaaaaaaaaa\">"
        + "".join(f"<!ENTITY {chr(98 + i)} \"{('&' + chr(97 + i) + ';') * 10}\">" for i in range(8))
        + "]>")


@pytest.mark.parametrize("doctype, reference", [
    ('<!DOCTYPE s [<!ENTITY secret SYSTEM "file:///etc/hostname">]>', "&secret;"),
    (BOMB, "&i;"),
], ids=["external entity", "entity expansion bomb"])
def test_ssd_with_entities_is_refused_without_expanding_them(capsys, sandbox, gains, doctype, reference):
    line = refused(capsys, sandbox, with_doctype(gains, doctype, reference))
    assert "DOCTYPE" in line


def test_ssv_with_an_external_entity_is_refused(capsys, sandbox, tmp_path, fmus):
    folder = tmp_path / "evil_ssv"
    (folder / "resources").mkdir(parents=True)
    (folder / "resources" / "evil.ssv").write_text(
        '<?xml version="1.0"?>\n<!DOCTYPE s [<!ENTITY secret SYSTEM "file:///etc/hostname">]>\n'
        '<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
        'version="1.0" name="evil"><ssv:Parameters/></ssv:ParameterSet>')
    write_ssd(folder, fmus, {"a": ("Gain", GAIN)}, [], experiment=(0.0, 1.0, 0.1),
              system_bindings=parameter_bindings_xml(sources=["resources/evil.ssv"]))
    line = refused(capsys, sandbox, folder)
    assert "evil.ssv" in line and "DOCTYPE" in line


def test_ssd_failing_the_schema_is_refused(capsys, sandbox, gains):
    ssd = gains / SSD_NAME
    ssd.write_text(ssd.read_text().replace('endConnector="u"', 'endConnector="u" gain="2"'))
    line = refused(capsys, sandbox, gains)
    assert "does not conform to the SSP schema SystemStructureDescription.xsd" in line


def test_binding_to_a_parameter_the_fmu_does_not_have_is_refused(capsys, sandbox, tmp_path, fmus):
    folder = write_ssd(tmp_path / "unknown_parameter", fmus, {"a": ("Gain", GAIN)}, [],
                       experiment=(0.0, 1.0, 0.1),
                       system_bindings=parameter_bindings_xml(inline=[("base", {"a.gain_factor": 2.0})]))
    line = refused(capsys, sandbox, folder)
    assert "component 'a' has no variable 'gain_factor'" in line


@pytest.mark.parametrize("start, end", [("counter.count", "gain.u"), ("gain.y", "counter.enabled")],
                         ids=["integer to real", "real to boolean"])
def test_connection_between_incompatible_types_is_refused(capsys, sandbox, tmp_path, fmus, start, end):
    folder = write_ssd(tmp_path / "mixed", fmus, {"counter": ("Counter", COUNTER), "gain": ("Gain", GAIN)},
                       [(start, end)], experiment=(0.0, 1.0, 0.1))
    line = refused(capsys, sandbox, folder)
    assert f"{start} -> {end}" in line, line
