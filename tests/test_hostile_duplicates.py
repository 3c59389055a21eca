"""Duplicates (docs/guarantees.md): an archive that holds a file twice, at any depth,
is refused by the one archive reader naming the archive and the entry (readers differ on
which copy they take); a parameter set that sets a parameter twice is refused naming both
places; two bindings of one parameter follow SSP 1.0 (the later one applies) with a warning
naming both."""

import warnings
import zipfile

import pytest

from conftest import GAIN, pack_folder, gain_system, parameter_bindings_xml, write_ssd, write_ssv
from orchestrate.cli import main
from orchestrate.errors import OrchestrateError
from orchestrate.results import read_results
from orchestrate.ssp.reader import open_system


def copy_with_extra(source, target, extra):
    """``source`` (a zip) copied to ``target`` with the entries ``extra`` ({name: bytes})
    appended: names it already has are then in it twice."""
    with zipfile.ZipFile(source) as original, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as copy:
        for info in original.infolist():
            copy.writestr(info, original.read(info))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # zipfile's "Duplicate name": the point here
            for name, data in extra.items():
                copy.writestr(name, data)
    return target


def one_line_error(capsys, arguments):
    code = main([str(a) for a in arguments])
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert code == 1 and len(lines) == 1 and lines[0].startswith("orchestrate: error: "), err
    return lines[0]


def test_an_fmu_inside_an_ssp_with_a_second_model_description_is_refused_naming_both(capsys, tmp_path, toy_fmus):
    with zipfile.ZipFile(toy_fmus["Gain"]) as gain:
        other = gain.read("modelDescription.xml").replace(b'guid="', b'guid="x')
    twice = copy_with_extra(toy_fmus["Gain"], tmp_path / "Gain.fmu", {"modelDescription.xml": other})
    with zipfile.ZipFile(twice) as check:  # the archive does hold two, and zipfile would read the second
        assert [i.filename for i in check.infolist()].count("modelDescription.xml") == 2
        assert check.read("modelDescription.xml") == other
    ssp = pack_folder(gain_system(tmp_path / "system", {"Gain": twice}), tmp_path / "system.ssp")
    line = one_line_error(capsys, ["run", ssp, "--no-plot", "--output", tmp_path / "out"])
    assert line == (f"orchestrate: error: {ssp}!resources/Gain.fmu: entry 'modelDescription.xml' is in the "
                    "archive twice; an archive must name each file once")
    assert not (tmp_path / "out").exists()
    # given on its own, to the commands that open an FMU
    line = one_line_error(capsys, ["info", twice])
    assert f"{twice}: entry 'modelDescription.xml' is in the archive twice" in line


def test_an_ssp_with_two_system_structures_is_refused(capsys, tmp_path, toy_fmus):
    folder = gain_system(tmp_path / "system", toy_fmus)
    other = (folder / "SystemStructure.ssd").read_text().replace('name="test"', 'name="other"')
    ssp = copy_with_extra(pack_folder(folder, tmp_path / "one.ssp"), tmp_path / "two.ssp",
                          {"SystemStructure.ssd": other})
    line = one_line_error(capsys, ["run", ssp, "--no-plot", "--output", tmp_path / "out"])
    assert line == (f"orchestrate: error: {ssp}: entry 'SystemStructure.ssd' is in the archive twice; an "
                    "archive must name each file once")


@pytest.mark.parametrize("second, said", [
    ("resources/./Gain.fmu", "'resources/./Gain.fmu' is in the archive twice (the same file as "
                             "'resources/Gain.fmu')"),
    ("RESOURCES/gain.FMU", "'RESOURCES/gain.FMU' is in the archive twice (the same file as "
                           "'resources/Gain.fmu')")])
def test_two_names_of_one_file_are_refused(tmp_path, toy_fmus, second, said):
    folder = gain_system(tmp_path / "system", toy_fmus)
    ssp = copy_with_extra(pack_folder(folder, tmp_path / "one.ssp"), tmp_path / "two.ssp", {second: b"not an FMU"})
    with pytest.raises(OrchestrateError) as refused:
        with open_system(ssp):
            pass
    assert str(refused.value) == f"{ssp}: entry {said}; an archive must name each file once"


def test_a_parameter_set_that_sets_a_parameter_twice_is_refused_naming_both(capsys, tmp_path, toy_fmus):
    folder = write_ssd(tmp_path / "system", toy_fmus, {"gain": ("Gain", GAIN)}, [], experiment=(0.0, 1.0, 0.5),
                       system_bindings=parameter_bindings_xml(sources=["resources/heavy.ssv"]))
    ssv = write_ssv(folder / "resources" / "heavy.ssv", "heavy", {"gain.k": 1e6})
    text = ssv.read_text()
    first = text.index("<ssv:Parameter ")
    end = text.index("</ssv:Parameter>") + len("</ssv:Parameter>")
    again = text[first:end].replace("1000000.0", "185.0")
    ssv.write_text(text[:end] + "\n" + again + text[end:])  # the second on a line of its own
    line = one_line_error(capsys, ["run", folder, "--no-plot", "--output", tmp_path / "out"])
    assert line == ("orchestrate: error: resources/heavy.ssv: parameter set 'heavy' sets 'gain.k' twice "
                    "(1000000.0 on line 2, 185.0 on line 3): set each parameter once")


def test_a_parameter_two_bindings_set_is_the_later_ones_with_a_warning(capsys, tmp_path, toy_fmus):
    bindings = parameter_bindings_xml(inline=[("base", {"gain.k": 1e6})], sources=["resources/light.ssv"])
    folder = write_ssd(tmp_path / "system", toy_fmus, {"ramp": ("Ramp", [("s", "output")]),
                                                       "gain": ("Gain", GAIN)},
                       [("ramp.s", "gain.u")], experiment=(0.0, 1.0, 0.5), system_bindings=bindings)
    write_ssv(folder / "resources" / "light.ssv", "light", {"gain.k": 185.0})
    assert main(["run", str(folder), "--no-plot", "--output", str(tmp_path / "out")]) == 0
    err = capsys.readouterr().err
    assert err.strip() == (f"orchestrate: warning: 'gain.k' is bound twice: 1000000.0 in inline in "
                           f"{folder / 'SystemStructure.ssd'}, then 185.0 in resources/light.ssv; the later "
                           "binding applies (SSP 1.0)")
    columns, data = read_results(tmp_path / "out" / "results.csv")
    assert list(data[:, columns.index("gain.y")]) == [185.0 * t for t in data[:, 0]]
