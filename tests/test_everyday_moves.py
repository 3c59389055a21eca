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
