"""What an FMI user does every day, coming from fmpy, cosim-cli or OMSimulator: run a system
and read its summary, find what the docs show."""

import json
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest

import orchestrate
from conftest import GAIN, gain_system, parameter_bindings_xml, run_cli, write_ssd, write_ssv
from orchestrate import apps, paths
from orchestrate.apps import Application
from orchestrate.errors import OrchestrateError
from orchestrate.paths import reference_fmus_dir
from orchestrate.results import read_results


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


# ------------------------------------------------------------------------------ found by name
def test_a_shipped_system_and_study_are_found_by_name_from_any_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # an empty folder: no build/ or ssp/ below it
    assert apps.find_system("auv_sp") == paths.ssp_dir() / "auv_sp.ssp"
    assert apps.find_system("build/ssp/auv_sp.ssp") == paths.ssp_dir() / "auv_sp.ssp"  # as the docs spell it
    assert apps.find_study("monte_carlo").name == "monte_carlo.toml"
    assert apps.find_study("ssp/studies/monte_carlo.toml") == apps.find_study("monte_carlo")


def test_a_missing_file_in_a_folder_of_the_users_is_never_taken_for_a_shipped_one(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(OrchestrateError, match="mine/auv_sp.ssp: no such SSP archive or folder"):
        apps.find_system("mine/auv_sp.ssp")
    with pytest.raises(OrchestrateError, match=r"no such study file.*did you mean 'monte_carlo'"):
        apps.find_study("monte_carl")


def test_list_names_every_shipped_system_and_study_and_where_it_is(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, _ = run_cli(capsys, "list")
    assert code == 0
    systems, studies = out.split("studies (")
    for name in ("auv_sp", "auv_backstepping", "auv_sp_native", "auv_sp_fmi3"):
        assert f"\n  {name} " in systems
    built = next(line for line in systems.splitlines() if line.startswith("  auv_sp "))
    assert ("auv_sp.ssp" in built and "parameter sets: paper" in built) or "not built yet" in built
    assert "monte_carlo" in studies and "monte_carlo.toml" in studies


def test_orchestrates_own_options_are_taken_after_the_subcommand(capsys, tmp_path):
    code, out, _ = run_cli(capsys, "list", "--build-dir", tmp_path / "elsewhere")
    assert code == 0
    assert f"built into {tmp_path / 'elsewhere' / 'ssp'}" in out


def test_a_commands_build_dir_holds_for_that_command_only(capsys, tmp_path):
    """orchestrate.cli.main called in a process (a notebook, a test) with --build-dir: the
    next call, and the API, use the build folder they used before, rather than building
    everything again into the other folder."""
    from orchestrate import paths
    before = paths.build_dir()
    assert run_cli(capsys, "list", "--build-dir", tmp_path / "elsewhere")[0] == 0
    assert paths.build_dir() == before


# ------------------------------------------------------------------------------ no compiler
def without_binaries(fmu, target):
    """A copy of ``fmu`` with its binaries/ left out: what a build without this machine's C
    compiler writes."""
    with zipfile.ZipFile(fmu) as source, zipfile.ZipFile(target, "w") as copy:
        for item in source.infolist():
            if not item.filename.startswith("binaries/"):
                copy.writestr(item, source.read(item))
    return target


def test_build_fails_naming_each_fmu_it_wrote_without_a_binary_for_this_machine(capsys, tmp_path, monkeypatch,
                                                                                 toy_fmus):
    stripped = without_binaries(toy_fmus["Gain3"], tmp_path / "Gain3.fmu")

    class Shipping(Application):
        def build(self, report):
            report(str(stripped))
            return [stripped, toy_fmus["Gain3"]]
    monkeypatch.setattr(apps, "applications", lambda: [Shipping()])
    code, _, err = run_cli(capsys, "build", "--output", tmp_path / "build")
    assert code == 1
    assert f"1 FMU written without a binary for this machine" in err and str(stripped) in err
    assert str(toy_fmus["Gain3"]) not in err
    code, out, _ = run_cli(capsys, "build", "--output", tmp_path / "build", "--sources-only")
    assert code == 0
    assert f"note: {stripped} carries no binary for this machine" in out


# ------------------------------------------------------------------------------ one FMU alone
def test_one_fmu_runs_alone_and_the_summary_says_so(capsys, tmp_path, toy_fmus):
    code, out, _ = run_cli(capsys, "run", toy_fmus["Gain3"], "--stop-time", "1", "--step-size", "0.25",
                           "--output", tmp_path / "alone")
    assert code == 0, out
    assert "the FMU Gain3.fmu alone (its inputs and outputs recorded)" in out
    columns, data = read_results(tmp_path / "alone" / "results.csv")[:2]
    assert columns[0] == "time" and len(data) == 5
    assert {column.split(".", 1)[1] for column in columns[1:]} >= {"u", "y"}


@pytest.mark.parametrize("name, step", [("Dahlquist", 0.1), ("VanDerPol", 0.01), ("BouncingBall", 0.01)])
def test_a_reference_fmu_run_alone_equals_fmpys_simulate_fmu(name, step):
    fmu = reference_fmus_dir() / "fmi2" / f"{name}.fmu"
    if not fmu.is_file():
        pytest.skip(f"the Reference FMUs corpus is not at {reference_fmus_dir()}")
    ours = orchestrate.run(fmu, step_size=step)
    theirs = fmpy.simulate_fmu(str(fmu), fmi_type="CoSimulation", step_size=step, output_interval=step)
    assert ours.ok, ours.error
    assert np.array_equal(ours.result.time, theirs["time"])
    for variable in theirs.dtype.names[1:]:
        assert np.array_equal(ours.result[f"{name}.{variable}"], theirs[variable]), variable


# ------------------------------------------------------------------------------ studies shortened
def test_a_studys_own_transient_is_kept_in_proportion_when_stop_time_shortens_it():
    from auv_cosim.app import APPLICATION
    options = {"transient": 200.0, "settling_band": 0.1}
    notes = APPLICATION.fit_metric_options(options, {"transient": 200.0}, 100.0, "monte_carlo", 600.0)
    assert options["transient"] == pytest.approx(100.0 / 3.0)
    assert "chosen for runs of 600 s" in notes[0] and "the same fraction of the run" in notes[0]


def test_a_study_whose_own_transient_outlasts_its_runs_is_refused_with_the_remedy():
    from auv_cosim.app import APPLICATION
    with pytest.raises(OrchestrateError, match="must end before the stop time .*set a shorter transient"):
        APPLICATION.fit_metric_options({"transient": 700.0, "settling_band": 0.1}, {"transient": 700.0},
                                       600.0, "long")


def test_a_shipped_study_shortened_from_the_command_line_runs(capsys, tmp_path, native_ssps):
    pytest.importorskip("dask.distributed")
    code, _, err = run_cli(capsys, "sweep", native_ssps["auv_sp_native"], "monte_carlo", "--workers", "1",
                           "--max-runs", "1", "--stop-time", "30", "--output", tmp_path / "sweep")
    assert code == 0, err
    assert "its transient of 200 s, chosen for runs of 600 s" in err and "steady state from 10 s" in err


# ------------------------------------------------------------------------------ start values
def test_set_changes_a_controller_gain_for_one_run_and_the_sidecar_records_it(capsys, tmp_path, native_ssps):
    ssp = native_ssps["auv_sp_native"]
    common = ("--stop-time", "5", "--no-plot", "--variables", "controller.tau_q")
    assert run_cli(capsys, "run", ssp, *common, "--output", tmp_path / "default")[0] == 0
    code, out, err = run_cli(capsys, "run", ssp, *common, "--output", tmp_path / "set", "--set", "controller.k1=0.1")
    assert code == 0, err
    default = read_results(tmp_path / "default" / "results.csv")[1]
    changed = read_results(tmp_path / "set" / "results.csv")[1]
    assert not np.array_equal(default, changed)
    record = json.loads((tmp_path / "set" / "results.json").read_text())
    assert record["start_values"] == {"controller.k1": 0.1}
    assert json.loads((tmp_path / "default" / "results.json").read_text())["start_values"] == {}


def test_start_values_in_the_api_are_set_after_the_parameter_sets_and_a_bare_name_is_enough(tmp_path, toy_fmus):
    system = write_ssd(tmp_path / "gain", toy_fmus, {"a": ("Gain", GAIN)}, [], experiment=(0.0, 1.0, 0.5),
                       system_bindings=parameter_bindings_xml(inline=[("s", {"a.k": 5.0, "a.b": 1.0})]))
    run = orchestrate.run(system, start_values={"k": 3.0, "a.u": 2.0})
    assert run.ok, run.error
    assert list(run.result["a.y"]) == [3.0 * 2.0 + 1.0] * 3   # k from start_values, b from the set
    assert run.plan.start_values == {"a.k": 3.0, "a.u": 2.0}


def test_a_parameter_file_applies_after_the_sets_and_set_after_it(capsys, tmp_path, toy_fmus):
    system = gain_system(tmp_path / "gain", toy_fmus)
    ssv = write_ssv(tmp_path / "mine.ssv", "mine", {"a.k": 4.0, "b": 0.5})
    code, _, err = run_cli(capsys, "run", system, "--parameter-file", ssv, "--set", "a.u=1",
                           "--output", tmp_path / "out")
    assert code == 0, err
    columns, data = read_results(tmp_path / "out" / "results.csv")[:2]
    assert list(data[:, columns.index("a.y")]) == [4.5] * 3
    record = json.loads((tmp_path / "out" / "results.json").read_text())
    assert record["parameter_files"] == [str(ssv)] and "mine" in record["parameter_sets_applied"]
    code, _, err = run_cli(capsys, "run", system, "--parameter-file", ssv, "--set", "a.k=1", "--set", "a.u=1",
                           "--output", tmp_path / "later")
    assert code == 0, err
    columns, data = read_results(tmp_path / "later" / "results.csv")[:2]
    assert list(data[:, columns.index("a.y")]) == [1.5] * 3


@pytest.mark.parametrize("setting, message", [
    ("controller.k1=fast", "start value controller.k1=fast: 'fast' is not a number for the Real variable 'k1'"),
    ("controller.k1=-1", "start value controller.k1=-1: -1.0 is outside the range the FMU declares for 'k1' "
                         "(0 .. inf)"),
    ("controller.e_h=1", "start value controller.e_h=1: 'controller.e_h' (output, continuous) cannot be "
                         "given a start value"),
    ("controller.kk1=1", "component 'controller' has no variable 'kk1' (did you mean 'k1' or"),
    ("nothing=1", "start value nothing=1: no component.variable of that name"),
    ("controller.k1", "--set 'controller.k1': give COMPONENT.VARIABLE=VALUE"),
])
def test_a_bad_start_value_is_one_line_naming_the_variable_the_value_and_the_rule(capsys, tmp_path, native_ssps,
                                                                                  setting, message):
    code, out, err = run_cli(capsys, "run", native_ssps["auv_sp_native"], "--set", setting,
                             "--output", tmp_path / "out")
    assert code == 1
    assert message in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "out").exists()


def test_integer_and_boolean_start_values_are_parsed_and_checked_against_their_type(texts_fmu):
    with orchestrate.api.planned(texts_fmu, start_values={"bad_kind": "2", "log_terminate": "true"}) as plan:
        assert plan.start_values == {"Texts.bad_kind": 2, "Texts.log_terminate": True}
    with pytest.raises(OrchestrateError, match=r"start value bad_kind=4294967296: 4294967296 is outside the "
                                               r"range of the Integer variable 'bad_kind' \(-2147483648"):
        with orchestrate.api.planned(texts_fmu, start_values={"bad_kind": "4294967296"}):
            pass
    with pytest.raises(OrchestrateError, match=r"'maybe' is not a Boolean for 'log_terminate' \(true, false"):
        with orchestrate.api.planned(texts_fmu, start_values={"log_terminate": "maybe"}):
            pass


def test_a_sweep_sets_its_start_values_in_every_run_and_refuses_a_bad_one_before_any(capsys, tmp_path, gain_study):
    from orchestrate.sweep.runner import worker_system
    folder, study = gain_study("two", 'stop_time = 1.0\nstep_size = 0.5\n[parameters]\n"a.k" = { values = [1.0, 2.0] }\n')
    code, _, err = run_cli(capsys, "sweep", folder, study, "--workers", "1", "--output", tmp_path / "sweep",
                           "--set", "b=0.5")
    assert code == 0, err
    experiment = json.loads((tmp_path / "sweep" / "sweep.json").read_text())["experiment"]
    assert experiment["start_values"] == {"a.b": 0.5}
    plan = worker_system(folder).plan(experiment)
    assert [(c, v.name, value) for c, v, value in plan.parameter_values] == [("a", "b", 0.5)]
    code, _, err = run_cli(capsys, "sweep", folder, study, "--workers", "1", "--output", tmp_path / "bad",
                           "--set", "a.b=x")
    assert code == 1 and "start value a.b=x: 'x' is not a number for the Real variable 'b'" in err
    assert not (tmp_path / "bad").exists()


# ------------------------------------------------------------------------------ inputs from a table
INPUTS_CSV = """time,Float64_continuous_input,Float64_discrete_input,Int32_input,Boolean_input
0,0,1,1,false
0.5,1,2,3,true
0.5,2,4,5,false
1.0,-1,3,7,true
"""


def test_inputs_from_a_csv_give_what_fmpys_simulate_fmu_gives_with_the_same_input(capsys, tmp_path):
    fmu = reference_fmus_dir() / "fmi2" / "Feedthrough.fmu"
    if not fmu.is_file():
        pytest.skip(f"the Reference FMUs corpus is not at {reference_fmus_dir()}")
    table = tmp_path / "inputs.csv"
    table.write_text(INPUTS_CSV)
    code, _, err = run_cli(capsys, "run", fmu, "--input", table, "--step-size", "0.1", "--stop-time", "1.5",
                           "--output", tmp_path / "out")
    assert code == 0, err
    ours = orchestrate.results.load_result(tmp_path / "out" / "results.csv")
    signals = np.array([(0, 0, 1, 1, False), (0.5, 1, 2, 3, True), (0.5, 2, 4, 5, False), (1.0, -1, 3, 7, True)],
                       dtype=[("time", float), ("Float64_continuous_input", float), ("Float64_discrete_input", float),
                              ("Int32_input", np.int32), ("Boolean_input", np.bool_)])
    theirs = fmpy.simulate_fmu(str(fmu), fmi_type="CoSimulation", step_size=0.1, output_interval=0.1,
                               stop_time=1.5, input=signals)
    assert np.array_equal(ours.time, theirs["time"])
    for variable in theirs.dtype.names[1:]:
        assert np.array_equal(ours[f"Feedthrough.{variable}"], theirs[variable]), variable
    # interpolated between rows, jumping at the time given twice, held after the last row
    assert list(theirs["Float64_continuous_output"][:8]) == pytest.approx([0, 0, 0.2, 0.4, 0.6, 0.8, 2.0, 1.4])
    assert json.loads((tmp_path / "out" / "results.json").read_text())["inputs"] == str(table)


def test_a_continuous_input_is_interpolated_and_set_before_each_step(tmp_path, toy_fmus):
    table = tmp_path / "u.csv"
    table.write_text("time,u\n0,0\n1,2\n")
    run = orchestrate.run(toy_fmus["Gain"], inputs=table, stop_time=1.0, step_size=0.25)
    assert run.ok, run.error
    # the row of a point shows the input set before the step that led to it, as fmpy's rows do
    assert list(run.result["Gain.u"]) == [0.0, 0.0, 0.5, 1.0, 1.5]
    assert list(run.result["Gain.y"]) == [2.0 * u for u in run.result["Gain.u"]]


@pytest.mark.parametrize("text, message", [
    ("time,uu\n0,1\n", "column 'uu' is no input of component 'Gain' (did you mean 'u'?)"),
    ("time,k\n0,1\n", "column 'k' is no input of component 'Gain'"),
    ("t,u\n0,1\n", "the first column must be 'time', not 't'"),
    ("time,u\n1,1\n0,2\n", "the times must not decrease (line 3 goes back to 0 s)"),
])
def test_a_bad_input_table_is_one_line_before_anything_runs(capsys, tmp_path, toy_fmus, text, message):
    table = tmp_path / "u.csv"
    table.write_text(text)
    code, _, err = run_cli(capsys, "run", toy_fmus["Gain"], "--input", table, "--output", tmp_path / "out")
    assert code == 1 and message in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "out").exists()


# ------------------------------------------------------------------------------ recording
def test_a_connected_value_is_recorded_once_by_default_and_beside_its_source_with_record_all(capsys, tmp_path,
                                                                                            native_ssps):
    ssp = native_ssps["auv_sp_native"]
    code, out, err = run_cli(capsys, "run", ssp, "--stop-time", "2", "--output", tmp_path / "once")
    assert code == 0, err
    once, data = read_results(tmp_path / "once" / "results.csv")[:2]
    assert "plant.x" in once and "controller.x" not in once
    assert "controller.tau_q" in once and "plant.tau_q" not in once
    # what reads the AUV's columns finds each on its source: the summary's errors, the figures
    assert "e_h         final" in out and (tmp_path / "once" / "torques.png").is_file()
    code, _, err = run_cli(capsys, "run", ssp, "--stop-time", "2", "--output", tmp_path / "all", "--record-all",
                           "--no-plot")
    assert code == 0, err
    every, all_data = read_results(tmp_path / "all" / "results.csv")[:2]
    with orchestrate.api.planned(ssp) as plan:
        assert len(every) - len(once) == len(plan.links)
    assert np.array_equal(all_data[:, every.index("plant.x")], all_data[:, every.index("controller.x")])
    assert all(np.array_equal(data[:, once.index(c)], all_data[:, every.index(c)]) for c in once)


# ------------------------------------------------------------------------------ odd corners
def test_plot_takes_a_comma_list_refuses_the_sidecar_and_a_missing_folder_in_one_line(capsys, tmp_path, toy_fmus):
    system = gain_system(tmp_path / "gain", toy_fmus)
    assert run_cli(capsys, "run", system, "--output", tmp_path / "out", "--set", "a.u=1")[0] == 0
    results = tmp_path / "out" / "results.csv"
    code, out, err = run_cli(capsys, "plot", results, "a.u,a.y", "--output", tmp_path / "both.png")
    assert code == 0, err
    assert out.strip() == str(tmp_path / "both.png") and (tmp_path / "both.png").read_bytes()[:4] == b"\x89PNG"
    code, _, err = run_cli(capsys, "plot", tmp_path / "out" / "results.json", "a.y")
    assert code == 1 and err.strip() == (f"orchestrate: error: {tmp_path / 'out' / 'results.json'} is a run's "
                                         f"sidecar (what ran, the units), not its results: give the results file "
                                         f"beside it, {results}")
    code, _, err = run_cli(capsys, "plot", results, "a.y", "--output", tmp_path / "nonexist" / "x")
    assert code == 1 and len(err.strip().splitlines()) == 1 and "Errno" not in err
    assert f"cannot write {tmp_path / 'nonexist' / 'x.png'}: there is no folder {tmp_path / 'nonexist'}" in err


def test_the_apis_folder_errors_name_the_python_argument_beside_the_flag(tmp_path, toy_fmus):
    system = gain_system(tmp_path / "gain", toy_fmus)
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "mine.txt").write_text("mine")
    with pytest.raises(OrchestrateError, match=r"give --overwrite \(overwrite=True\) .* --output \(output=\)"):
        orchestrate.run(system, output=tmp_path / "full")


# ------------------------------------------------------------------------------ a folder that keeps your files
def test_a_rerun_replaces_only_what_the_earlier_run_wrote_and_keeps_the_users_files(capsys, tmp_path, monkeypatch,
                                                                                    native_ssps):
    monkeypatch.chdir(tmp_path)
    ssp = native_ssps["auv_sp_native"]
    assert run_cli(capsys, "run", ssp, "--stop-time", "1")[0] == 0
    folder = tmp_path / "results" / "auv_sp"
    record = json.loads((folder / "results.json").read_text())
    assert record["files"] == ["results.csv", "results.json", *record["figures"]] and "path.png" in record["figures"]
    (folder / "notes.txt").write_text("what I saw")
    code, out, _ = run_cli(capsys, "plot", folder / "results.csv", "e_h")
    assert code == 0
    plotted = Path(out.strip())
    assert plotted.parent == folder and plotted.name not in record["files"]
    # the next run, without figures: the earlier run's figures go, the user's files stay
    assert run_cli(capsys, "run", ssp, "--stop-time", "1", "--no-plot")[0] == 0
    assert (folder / "notes.txt").read_text() == "what I saw" and plotted.is_file()
    assert sorted(p.name for p in folder.iterdir()) == sorted(["notes.txt", plotted.name, "results.csv",
                                                               "results.json"])


def test_a_sidecar_cannot_make_a_rerun_remove_a_file_outside_its_folder(capsys, tmp_path, toy_fmus):
    system = gain_system(tmp_path / "gain", toy_fmus)
    output = tmp_path / "out"
    assert run_cli(capsys, "run", system, "--output", output)[0] == 0
    (tmp_path / "precious.txt").write_text("keep")
    record = json.loads((output / "results.json").read_text())
    (output / "results.json").write_text(json.dumps({**record, "files": ["../precious.txt", "results.csv",
                                                                         "results.json"]}))
    assert run_cli(capsys, "run", system, "--output", output, "--overwrite")[0] == 0
    assert (tmp_path / "precious.txt").read_text() == "keep"


# ------------------------------------------------------------------------------ the docs' examples
DOCS = Path(__file__).resolve().parent.parent / "docs"


def test_the_ssp_guides_python_example_names_what_it_imports():
    text = DOCS.joinpath("ssp.md").read_text(encoding="utf-8")
    line = next(part for part in text.split("`") if part.startswith("from orchestrate"))
    namespace = {}
    exec(line, namespace)  # the import the guide gives, as a reader would type it
    assert {"SystemDescription", "write_ssp"} <= set(namespace)


def test_the_sweep_guides_usage_line_names_every_option_of_sweep():
    import re
    from orchestrate.cli import argument_parser
    usage = DOCS.joinpath("sweeps.md").read_text(encoding="utf-8").split("```")[1]
    sweep = argument_parser(["sweep"])._subparsers._group_actions[0].choices["sweep"]
    options = {option for action in sweep._actions for option in action.option_strings
               if option.startswith("--") and option not in ("--help", "--build-dir")}
    assert options <= set(re.findall(r"--[a-z-]+", usage)), options - set(re.findall(r"--[a-z-]+", usage))


def test_a_python_fmu_rebuilt_with_other_code_runs_its_new_code_in_the_same_process(tmp_path):
    """A notebook's loop: run a Python FMU, change its code, rebuild, run again. The first
    run's model module (and its copy of pythonfmu) came from a folder that is gone; the
    second run imports the rebuilt model, and the installed pythonfmu is pythonfmu again."""
    import sys

    from orchestrate.fmi.pythonfmu_build import build_python_fmu
    script = (Path(__file__).parent / "fmus" / "Gain.py").read_text()
    outputs = []
    for version, offset in enumerate(("", " + 100.0")):
        folder = tmp_path / f"v{version}"
        folder.mkdir()
        (folder / "Gain.py").write_text(script.replace("self.k * self.u + self.b", f"self.k * self.u + self.b{offset}"))
        fmu = build_python_fmu(folder / "Gain.py", folder)
        run = orchestrate.run(fmu, stop_time=0.2, output=tmp_path / f"run{version}")
        outputs.append(run.result.series("y")[-1])
    assert outputs == [0.0, 100.0]
    # nothing left pointing into a folder that is gone (other tests' live FMUs may be on the path)
    assert not [entry for entry in sys.path if "orchestrate-" in entry and not Path(entry).exists()]
    assert Path(sys.modules["pythonfmu"].__file__).exists()


def test_a_python_fmu_is_built_in_a_process_that_ran_python_fmus_before(tmp_path, toy_fmus):
    """A notebook's order: run a Python FMU first, then build one. The run imported the
    installed glue (orchestrate.python_fmu) against the FMU's own copy of pythonfmu, which
    goes with the run's folder: the glue must go with it, or the builder, which knows the
    installed pythonfmu's Fmi2Slave only, finds no model class in the script (a fresh
    interpreter: this test session has long imported both)."""
    import subprocess
    import sys
    script = f"""
import orchestrate
from orchestrate.fmi.pythonfmu_build import build_python_fmu
assert orchestrate.run({str(toy_fmus['Gain'])!r}, stop_time=0.2, output={str(tmp_path / 'first')!r}).status == "ok"
fmu = build_python_fmu({str(Path(__file__).parent / 'fmus' / 'Gain.py')!r}, {str(tmp_path)!r})
print(orchestrate.run(fmu, stop_time=0.2, output={str(tmp_path / 'second')!r}).status)
"""
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.split()[-1] == "ok"
