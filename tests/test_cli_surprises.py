"""The command line without surprises: each test pins one behaviour a newcomer would trip
over, and fails if the command line surprises in that way."""

import os
import stat
import subprocess
import sys

from conftest import FAILING, GAIN, parameter_bindings_xml, run_cli, write_ssd
from orchestrate.cli import main


def small_system(tmp_path, toy_fmus, bindings=""):
    return write_ssd(tmp_path / "small", toy_fmus, {"failing": ("Failing", FAILING), "gain": ("Gain", GAIN)},
                     [("failing.y", "gain.u")], experiment=(0.0, 1.0, 0.5), system_bindings=bindings)


def test_plot_output_without_suffix_writes_and_prints_the_png_it_wrote(capsys, tmp_path, toy_fmus):
    assert run_cli(capsys, "run", small_system(tmp_path, toy_fmus), "--output", tmp_path / "out")[0] == 0
    code, out, err = run_cli(capsys, "plot", tmp_path / "out" / "results.csv", "gain.y",
                             "--output", tmp_path / "figure")
    assert code == 0, err
    assert out.strip() == str(tmp_path / "figure.png")
    assert (tmp_path / "figure.png").read_bytes()[:4] == b"\x89PNG" and not (tmp_path / "figure").exists()


def test_plot_refuses_a_bare_name_two_components_have(capsys, tmp_path, toy_fmus):
    run_cli(capsys, "run", small_system(tmp_path, toy_fmus), "--output", tmp_path / "out")
    code, _, err = run_cli(capsys, "plot", tmp_path / "out" / "results.csv", "y")
    assert code == 1 and "'y' is ambiguous: failing.y, gain.y" in err


def test_info_into_a_closed_pipe_ends_quietly(toy_fmus):
    """``orchestrate info FMU | head -2``: the reader leaves early, which is no error."""
    completed = subprocess.run(f"'{sys.executable}' -m orchestrate info '{toy_fmus['Gain']}' | head -2",
                               shell=True, capture_output=True, text=True, timeout=60)
    assert completed.stdout.count("\n") == 2
    assert completed.stderr == ""


def test_info_columns_fit_their_longest_cell_and_counts_agree_in_number(capsys, tmp_path, toy_fmus, project_fmus):
    code, out, _ = run_cli(capsys, "info", project_fmus["AuvPlant"])
    assert code == 0
    row = next(line for line in out.splitlines() if line.startswith("damping_error_fraction "))
    assert row.split()[:3] == ["damping_error_fraction", "parameter", "fixed"]
    one = parameter_bindings_xml(inline=[("single", {"gain.k": 3.0})])
    code, out, _ = run_cli(capsys, "info", small_system(tmp_path, toy_fmus, one))
    assert "single  1 value  system" in out and "1 values" not in out


def test_pack_refuses_a_step_that_does_not_divide_the_stop_time(capsys, tmp_path, toy_fmus):
    target = tmp_path / "bad.ssp"
    code, _, err = run_cli(capsys, "pack", target, "--component", f"gain={toy_fmus['Gain']}",
                           "--stop-time", "1", "--step-size", "0.3")
    assert code == 1 and "is not start time 0.0 plus a whole number of steps of 0.3" in err
    assert not target.exists()


def test_an_archive_is_written_with_the_mode_the_umask_gives(capsys, tmp_path, toy_fmus):
    previous = os.umask(0o022)
    try:
        target = tmp_path / "gain.ssp"
        assert run_cli(capsys, "pack", target, "--component", f"gain={toy_fmus['Gain']}")[0] == 0
    finally:
        os.umask(previous)
    assert stat.S_IMODE(target.stat().st_mode) == 0o644


def test_version_names_the_package_version(capsys):
    import orchestrate
    try:
        main(["--version"])
    except SystemExit as done:
        assert done.code == 0
    assert capsys.readouterr().out.strip() == f"orchestrate {orchestrate.__version__}"


def test_a_sweep_is_made_smaller_from_the_command_line_and_its_default_transient_fits(
        capsys, tmp_path, native_ssps):
    """--max-runs and --stop-time cut a 600 s study of 4 runs to 2 runs of 4 s; the AUV
    metrics' default transient (200 s) then cannot end before the stop: it becomes half the
    run, and both replacements are said on stderr."""
    study = tmp_path / "seeds.toml"
    study.write_text('description = "four seeds"\nstop_time = 600.0\nstep_size = 0.01\n'
                     'metrics = ["rms_e_v"]\n[sampling]\nmethod = "random"\nruns = 4\n'
                     '[parameters]\n"plant.noise_seed" = { seeds_from = 1 }\n')
    code, out, err = run_cli(capsys, "sweep", native_ssps["auv_sp_native"], study, "--workers", "1",
                             "--max-runs", "2", "--stop-time", "4", "--output", tmp_path / "sweep")
    assert code == 0, err
    assert "its stop time 600 s is replaced by --stop-time 4 s" in err
    assert "the default transient of 200 s does not end before the stop time 4 s" in err
    assert "steady state from 2 s" in err
    import pyarrow.parquet as pq
    rows = pq.read_table(tmp_path / "sweep" / "runs.parquet").to_pylist()
    assert len(rows) == 2 and all(row["status"] == "ok" and row["time_reached"] == 4.0 for row in rows)


def test_run_variables_follow_the_one_naming_rule_of_plot(capsys, tmp_path, toy_fmus):
    """A bare name only where one component has the variable (Failing and Gain both have
    y and u; only Failing has echo and fail_time), as plot takes it."""
    system = small_system(tmp_path, toy_fmus)
    code, _, err = run_cli(capsys, "run", system, "--variables", "y", "--output", tmp_path / "a", "--no-plot")
    assert code == 1 and "'y' is ambiguous: failing.y, gain.y (give component.variable)" in err
    code, _, err = run_cli(capsys, "run", system, "--variables", "gain.y,echo,fail_time", "--output",
                           tmp_path / "b", "--no-plot")
    assert code == 0, err
    header = (tmp_path / "b" / "results.csv").read_text().splitlines()[0]
    assert header == "time,failing.echo,failing.fail_time,gain.y"


def test_check_of_an_ssp_says_it_is_not_an_fmu(capsys, tmp_path, toy_fmus):
    archive = tmp_path / "gain.ssp"
    assert run_cli(capsys, "pack", archive, "--component", f"gain={toy_fmus['Gain']}")[0] == 0
    code, out, _ = run_cli(capsys, "check", archive)
    assert code == 1
    assert "FAIL  readable FMU: gain.ssp is not an FMU: it holds SystemStructure.ssd: an SSP archive" in out
    assert "XSD" not in out


def test_the_summary_names_the_ssp_the_parameter_sets_and_where_the_results_are(capsys, tmp_path, toy_fmus,
                                                                                 monkeypatch):
    one = parameter_bindings_xml(inline=[("single", {"gain.k": 3.0})])
    system = small_system(tmp_path, toy_fmus, one)
    monkeypatch.chdir(tmp_path)  # a relative output folder is named by its full path
    code, out, _ = run_cli(capsys, "run", system, "--output", "out", "--no-plot")
    assert code == 0
    assert f"system      test, from {system.resolve()}" in out
    assert "parameter set single" in out and "default scheme, step 0.5 s, 0 .. 1 s" in out
    assert f"results     {(tmp_path / 'out' / 'results.csv').resolve()}" in out
    import json
    assert json.loads((tmp_path / "out" / "results.json").read_text())["parameter_sets_applied"] == ["single"]


def test_a_sweep_without_its_extra_names_every_missing_package_and_the_pip_line(capsys, tmp_path, monkeypatch,
                                                                                toy_fmus):
    """A base install (``pip install .``) has no dask, pyarrow or tqdm: the sweep said
    "internal error, ModuleNotFoundError: No module named 'pyarrow'"."""
    for module in ("dask.distributed", "pyarrow", "pyarrow.parquet", "tqdm"):
        monkeypatch.setitem(sys.modules, module, None)  # import of it raises ModuleNotFoundError
    study = tmp_path / "study.toml"
    study.write_text('name = "s"\nstop_time = 1.0\n[parameters]\n"gain.k" = [1.0, 2.0]\n')
    code, _, err = run_cli(capsys, "sweep", small_system(tmp_path, toy_fmus), study, "--output", tmp_path / "out")
    assert code == 1 and err.count("\n") == 1, err
    assert "orchestrate sweep needs dask[distributed], pyarrow, tqdm, not installed here" in err
    assert "pip install 'auv-cosim[sweep]'" in err and not (tmp_path / "out").exists()


def test_a_command_that_needs_an_optional_package_says_which_and_how_to_install_it(capsys, tmp_path, monkeypatch,
                                                                                  toy_fmus):
    """Reading a Parquet results file needs pyarrow, which the base install lacks."""
    assert run_cli(capsys, "run", small_system(tmp_path, toy_fmus), "--output", tmp_path / "out",
                   "--format", "parquet")[0] == 0
    monkeypatch.setitem(sys.modules, "pyarrow", None)
    monkeypatch.setitem(sys.modules, "pyarrow.parquet", None)
    code, _, err = run_cli(capsys, "plot", tmp_path / "out" / "results.parquet", "gain.y")
    assert code == 1 and "internal error" not in err
    assert "needs the Python package pyarrow, which is not installed here: pip install 'pyarrow'" in err
