"""What an FMI user does every day, coming from fmpy, cosim-cli or OMSimulator: run a system
and read its summary, find what the docs show."""

from conftest import gain_system, run_cli


def test_the_summary_says_why_no_figures_were_drawn(capsys, tmp_path, toy_fmus):
    system = gain_system(tmp_path / "gain", toy_fmus)
    code, out, _ = run_cli(capsys, "run", system, "--output", tmp_path / "drawn")
    assert code == 0
    assert "figures     none: no installed application draws figures of these FMUs" in out
    code, out, _ = run_cli(capsys, "run", system, "--output", tmp_path / "not", "--no-plot")
    assert code == 0
    assert "figures     none: not drawn (--no-plot)" in out


def test_info_shows_each_variables_description(capsys, project_fmus):
    code, out, _ = run_cli(capsys, "info", project_fmus["SpController"])
    assert code == 0
    header = next(line for line in out.splitlines() if line.startswith("variable"))
    assert header.split()[-1] == "description"
    row = next(line for line in out.splitlines() if line.startswith("m "))
    assert row.endswith("vehicle mass")


def test_a_mistyped_connector_or_parameter_gets_the_closest_names(capsys, tmp_path, toy_fmus):
    code, _, err = run_cli(capsys, "pack", tmp_path / "x.ssp", "--component", f"a={toy_fmus['Gain']}",
                           "--component", f"b={toy_fmus['Gain']}", "--connect", "a.yy=b.u")
    assert code == 1
    assert "component 'a' has no input or output 'yy' (did you mean 'y'?)" in err
    code, _, err = run_cli(capsys, "pack", tmp_path / "p.ssp", "--component", f"a={toy_fmus['Gain']}",
                           "--parameter", "s:a.kk=2")
    assert code == 1
    assert "has no variable 'kk' (did you mean 'k'?)" in err, err
