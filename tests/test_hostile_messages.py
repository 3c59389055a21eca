"""Messages that mislead (docs/guarantees.md): each of these exits 1, and its one line names
the value, the rule and the fix, not something else that happened to go wrong next."""

import zipfile

import numpy as np
import pytest

from conftest import GAIN, gain_system, run_cli, write_ssd
from zip_bombs import write_zip
from orchestrate.cli import main
from orchestrate.cli import plot as plot_command


def one_line_error(capsys, *arguments, code=1):
    exit_code = main([str(a) for a in arguments])
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert exit_code == code and len(lines) == 1 and lines[0].startswith("orchestrate: error: "), err
    return lines[0][len("orchestrate: error: "):]


@pytest.fixture
def gain(tmp_path, toy_fmus):
    return gain_system(tmp_path / "gain", toy_fmus)


def study(tmp_path, text):
    path = tmp_path / "study.toml"
    path.write_text("stop_time = 1.0\nstep_size = 0.5\n" + text)
    return path


def test_a_metrics_string_is_refused_as_not_a_list_not_as_its_letters(capsys, tmp_path, gain):
    pytest.importorskip("dask.distributed")
    path = study(tmp_path, 'metrics = "rms_e_v"\n[parameters]\n"a.k" = { values = [1.0, 2.0] }\n')
    line = one_line_error(capsys, "sweep", gain, path, "--output", tmp_path / "out")
    assert line == (f"{path}: metrics = 'rms_e_v' must be a list of metric names, e.g. "
                    'metrics = ["rms_e_v"]')


@pytest.mark.parametrize("values, said", [
    ('[true, "x", 1.0]', "value 'x' is not a number or true / false; list numbers, or true / false, only"),
    ("[1e400]", "value inf is not a finite number (a number beyond 1.8e308 reads as inf); list finite "
                "numbers only"),
    ("[true, 1.0]", "values [True, 1.0] mix true / false and numbers; list one kind only")])
def test_listed_values_that_are_no_numbers_are_refused_naming_the_value(capsys, tmp_path, gain, values, said):
    pytest.importorskip("dask.distributed")
    path = study(tmp_path, f'[parameters]\n"a.k" = {{ values = {values} }}\n')
    line = one_line_error(capsys, "sweep", gain, path, "--output", tmp_path / "out")
    assert line == f"{path} parameter 'a.k': {said}"


def test_a_variable_named_twice_in_variables_is_refused_as_such(capsys, tmp_path, gain):
    line = one_line_error(capsys, "run", gain, "--no-plot", "--output", tmp_path / "out", "--variables", "a.y,a.y")
    assert line == "cannot record 'a.y' twice ('a.y' names it already): name each variable once in --variables"
    line = one_line_error(capsys, "run", gain, "--no-plot", "--output", tmp_path / "out", "--variables", "a.y,y")
    assert line == "cannot record 'y' twice ('a.y' names it already): name each variable once in --variables"


def test_a_negative_time_in_any_spelling_is_a_value_not_an_option(capsys, tmp_path, gain):
    line = one_line_error(capsys, "run", gain, "--no-plot", "--output", tmp_path / "out", "--start-time", "-inf")
    assert line == "start time -inf is not a finite number"
    assert main(["run", str(gain), "--no-plot", "--output", str(tmp_path / "out"), "--start-time", "-1e0",
                 "--stop-time", "1"]) == 0, capsys.readouterr().err


@pytest.mark.parametrize("with_sources", [False, True], ids=["binaries only", "with sources"])
def test_an_fmu_without_a_binary_for_this_platform_names_those_it_has_and_the_fix(capsys, tmp_path, toy_fmus,
                                                                                with_sources, monkeypatch):
    import fmpy
    from orchestrate.master import isolation
    monkeypatch.setattr(isolation, "wine_loader", lambda: None)  # else Wine would try its Windows binary
    with zipfile.ZipFile(toy_fmus["Failing"]) as fmu:
        files = {info.filename: fmu.read(info) for info in fmu.infolist() if not info.is_dir()}
    library = f"binaries/{fmpy.platform}/Failing{fmpy.sharedLibraryExtension}"
    files["binaries/win64/Failing.dll"] = files.pop(library)  # as if built for Windows only
    files = {name: data for name, data in files.items() if with_sources or not name.startswith("sources/")}
    if with_sources:
        files.setdefault("sources/Failing.c", b"/* the FMU's C code */\n")
    fmu = write_zip(tmp_path / "Failing.fmu", files)
    folder = write_ssd(tmp_path / "system", {"Failing": fmu}, {"f": ("Failing", [("y", "output")])}, [],
                       experiment=(0.0, 1.0, 0.5))
    line = one_line_error(capsys, "run", folder, "--no-plot", "--output", tmp_path / "out")
    fix = (f"compile its C sources for {fmpy.platform} ('fmpy compile' on the FMU) and use the FMU that "
           "writes") if with_sources else \
        f"run it on one of those platforms, or get a {fmpy.platform} build from whoever made it"
    assert line == (f"component 'f' (resources/Failing.fmu): no {library} for this platform "
                    f"({fmpy.platform_tuple}): it has binaries for win64 only; {fix}; Wine would run its "
                    f"Windows binary in an isolation worker, but wine64 is not installed (Debian wine64)")
    assert not (tmp_path / "out").exists()


def test_an_fmi3_fmu_without_a_binary_for_this_platform_is_refused_before_loading(capsys, tmp_path, toy_fmus):
    import fmpy
    with zipfile.ZipFile(toy_fmus["Gain3"]) as fmu:
        files = {info.filename: fmu.read(info) for info in fmu.infolist() if not info.is_dir()}
    library = f"binaries/{fmpy.platform_tuple}/Gain3{fmpy.sharedLibraryExtension}"
    files["binaries/aarch64-linux/Gain3.so"] = files.pop(library)
    files = {name: data for name, data in files.items() if not name.startswith("sources/")}
    fmu = write_zip(tmp_path / "Gain3.fmu", files)
    folder = write_ssd(tmp_path / "system", {"Gain3": fmu}, {"g": ("Gain3", GAIN)}, [], experiment=(0.0, 1.0, 0.5))
    line = one_line_error(capsys, "run", folder, "--no-plot", "--output", tmp_path / "out")
    assert line == (f"component 'g' (resources/Gain3.fmu): no {library} for this platform ({fmpy.platform_tuple}): "
                    f"it has binaries for aarch64-linux only; run it on one of those platforms, or get a "
                    f"{fmpy.platform_tuple} build from whoever made it")


# ------------------------------------------------------------------------------ values, names, warnings
def one_error_line(code, err, *fragments):
    assert code == 1 and err.startswith("orchestrate: error: ") and err.count("\n") == 1, err
    for fragment in fragments:
        assert fragment in err, err


@pytest.mark.parametrize("value, said", [("nan", "nan is not a finite Real value for 'k'"),
                                         ("1e400", "inf is not a finite Real value for 'k'")])
def test_a_parameter_no_variable_can_hold_is_named(capsys, tmp_path, toy_fmus, value, said):
    code, _, err = run_cli(capsys, "pack", tmp_path / "out.ssp", "--component", f"gain={toy_fmus['Gain']}",
                           "--parameter", f"s:gain.k={value}")
    one_error_line(code, err, f"--parameter gain.k: {said}")


def test_control_characters_in_a_name_are_shown_escaped(capsys, tmp_path):
    table = tmp_path / "results.csv"
    table.write_text("time,m.x\n0,1\n")
    code, _, err = run_cli(capsys, "plot", table, "m.\x1b[2Jx\x07")
    one_error_line(code, err, "no variable 'm.\\x1b[2Jx\\x07'")
    assert "\x1b" not in err and "\x07" not in err


def test_a_library_warning_is_one_line_of_ours(capsys, tmp_path, monkeypatch):
    load_result = plot_command.load_result

    def loaded_after_numpy_warns(path):
        np.mean(np.array([]))  # numpy: RuntimeWarning "Mean of empty slice", with its source line
        return load_result(path)
    monkeypatch.setattr(plot_command, "load_result", loaded_after_numpy_warns)
    table = tmp_path / "results.csv"
    table.write_text("time,m.x\n0,1\n1,2\n")
    code, _, err = run_cli(capsys, "plot", table, "m.x")
    assert code == 0
    assert err.startswith("orchestrate: warning: RuntimeWarning: Mean of empty slice"), err
    assert all(line.startswith("orchestrate: warning: ") for line in err.splitlines()), err


def test_a_header_only_results_file_plots_without_a_warning(capsys, tmp_path):
    table = tmp_path / "results.csv"
    table.write_text("time,m.x\n")
    code, _, err = run_cli(capsys, "plot", table, "m.x")
    assert code == 0 and err == ""


@pytest.mark.parametrize("transient", ["-1.0", "nan"])
def test_a_negative_transient_in_a_study_is_refused(capsys, tmp_path, native_ssps, transient):
    pytest.importorskip("dask.distributed")
    study = tmp_path / "study.toml"
    study.write_text(f'stop_time = 10.0\nstep_size = 0.01\ntransient = {transient}\n'
                     '[parameters]\n"plant.noise_seed" = {{ values = [1, 2] }}\n'.replace("{{", "{").replace("}}", "}"))
    code, _, err = run_cli(capsys, "sweep", native_ssps["auv_sp_native"], study, "--output", tmp_path / "sweep")
    one_error_line(code, err, f"transient {float(transient)!r} must be a finite number >= 0")
    assert not (tmp_path / "sweep").exists()
