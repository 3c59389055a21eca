"""The ``orchestrate`` command line: exit codes, one-line errors, what it writes."""

import json
import math
import os
import re
import subprocess
import sys
import zipfile

import numpy as np
import pytest

from conftest import (FAILING, GAIN, REPOSITORY, alternative_sets_xml, parameter_bindings_xml, run_cli, write_ssd,
                      write_ssv)
from auv_cosim.systems import write_auv_ssp
from orchestrate.results import read_results


@pytest.fixture
def failing_system(tmp_path, toy_fmus):
    """The C FMU 'Failing' (fmi2DoStep returns fmi2Error from t = 3 s) feeding a gain."""
    return write_ssd(tmp_path / "failing_system", toy_fmus,
                     {"failing": ("Failing", FAILING), "gain": ("Gain", GAIN)},
                     [("failing.y", "gain.u")], experiment=(0.0, 10.0, 0.5))


@pytest.mark.parametrize("result_format", ["csv", "parquet"])
def test_fmu_error_at_3_s_exits_non_zero_naming_fmu_and_time_with_rows_up_to_3_s(
        capsys, tmp_path, failing_system, result_format):
    if result_format == "parquet":
        pytest.importorskip("pyarrow")
    output = tmp_path / "out"
    code, out, err = run_cli(capsys, "run", failing_system, "--output", output, "--format", result_format)
    assert code != 0
    last_line = err.strip().splitlines()[-1]
    assert last_line.startswith("orchestrate: error: FMU 'failing': fmi2DoStep returned fmi2Error at t = 3 s")
    # the FMU's own log comes before the master's line
    assert "[failing] Error: fmi2DoStep: failing on purpose" in err.strip().splitlines()[0]
    assert "Traceback" not in err
    columns, data = read_results(output / f"results.{result_format}")
    assert list(data[:, 0]) == [0.5 * k for k in range(7)]
    assert np.array_equal(data[:, columns.index("gain.y")], 2.0 * data[:, 0])
    sidecar = json.loads((output / "results.json").read_text())
    assert sidecar["status"] == "diverged" and sidecar["time_reached"] == 3.0  # it had started
    assert "fmi2Error" in sidecar["error"]


def test_fmu_discard_stops_the_run_like_an_error(capsys, tmp_path, toy_fmus):
    bindings = parameter_bindings_xml(inline=[("discard", {"failing.fail_status": 2, "failing.fail_time": 1.0})])
    folder = write_ssd(tmp_path / "discard", toy_fmus, {"failing": ("Failing", FAILING)}, [],
                       experiment=(0.0, 10.0, 0.5), system_bindings=bindings)
    code, _, err = run_cli(capsys, "run", folder, "--output", tmp_path / "out")
    assert code != 0
    assert "FMU 'failing': fmi2DoStep returned fmi2Discard at t = 1 s" in err


@pytest.fixture
def good_system(tmp_path, toy_fmus):
    """gain binds the set "double" (k = 2) and lists "triple" (k = 3) unbound, as our writer does."""
    folder = tmp_path / "good"
    (folder / "resources").mkdir(parents=True)
    write_ssv(folder / "resources" / "triple.gain.ssv", "triple", {"k": 3.0})
    gain = parameter_bindings_xml(inline=[("double", {"k": 2.0})]) + \
        alternative_sets_xml(["resources/triple.gain.ssv"])
    return write_ssd(folder, toy_fmus, {"failing": ("Failing", FAILING), "gain": ("Gain", GAIN)},
                     [("failing.y", "gain.u")], experiment=(0.0, 2.0, 0.5), extra_component_xml={"gain": gain})


def corrupt_archive(tmp_path, good_system):
    path = tmp_path / "corrupt.ssp"
    path.write_bytes(b"PK\x03\x04 this is not really a zip archive")
    return path


def schema_failure(tmp_path, good_system):
    ssd = good_system / "SystemStructure.ssd"
    ssd.write_text(ssd.read_text().replace('kind="output"', 'kind="sideways"', 1))
    return good_system


def missing_connector(tmp_path, good_system):
    ssd = good_system / "SystemStructure.ssd"
    ssd.write_text(ssd.read_text().replace('endConnector="u"', 'endConnector="v"'))
    return good_system


BAD_INPUT = [
    ("missing SSP", lambda tmp_path, system: tmp_path / "nowhere.ssp", [], "no such SSP archive or folder"),
    ("corrupt SSP", corrupt_archive, [], "not a valid SSP archive"),
    ("SSD failing the schema", schema_failure, [], "does not conform to the SSP schema"),
    ("connection to a missing connector", missing_connector, [], "has no connector 'v'"),
    ("unknown parameter set", lambda tmp_path, system: system, ["--parameter-set", "quadruple"],
     "parameter set 'quadruple' does not exist .*available: double, triple"),
    ("stop before start", lambda tmp_path, system: system, ["--start-time", "2", "--stop-time", "1"],
     "stop time 1.0 is before start time 2.0"),
    ("zero step", lambda tmp_path, system: system, ["--step-size", "0"], "step size 0.0 must be > 0"),
    ("negative step", lambda tmp_path, system: system, ["--step-size", "-0.1"], "must be > 0"),
    ("NaN step", lambda tmp_path, system: system, ["--step-size", "nan"], "step size nan is not a finite number"),
]


@pytest.mark.parametrize("make_input, options, message", [case[1:] for case in BAD_INPUT],
                         ids=[case[0] for case in BAD_INPUT])
def test_bad_input_is_a_one_line_error_and_writes_nothing(capsys, tmp_path, good_system, make_input, options, message):
    output = tmp_path / "out"
    target = make_input(tmp_path, good_system)
    code, out, err = run_cli(capsys, "run", target, "--output", output, *options)
    assert code == 1
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("orchestrate: error: ")
    assert re.search(message, lines[0]), lines[0]
    assert not output.exists()


def test_named_parameter_set_is_applied(capsys, tmp_path, good_system):
    output = tmp_path / "out"
    code, out, _ = run_cli(capsys, "run", good_system, "--parameter-set", "triple", "--output", output)
    assert code == 0
    columns, data = read_results(output / "results.csv")
    assert np.array_equal(data[:, columns.index("gain.y")], 3.0 * data[:, 0])
    assert json.loads((output / "results.json").read_text())["parameter_set"] == "triple"


def test_run_writes_results_and_a_complete_sidecar(capsys, tmp_path, good_system):
    output = tmp_path / "out"
    code, out, err = run_cli(capsys, "run", good_system, "--output", output, "--stop-time", "1.5")
    assert code == 0
    assert "status      ok" in out and "real-time factor" in out
    assert "[#" not in err  # no progress bar when stderr is not a terminal
    sidecar = json.loads((output / "results.json").read_text())
    assert {"system", "parameter_set", "algorithm", "step_size", "stop_time", "tool_versions",
            "wall_time_s", "status", "error"} <= set(sidecar)
    assert (sidecar["system"], sidecar["algorithm"], sidecar["step_size"], sidecar["stop_time"],
            sidecar["status"]) == ("test", "default", 0.5, 1.5, "ok")
    assert sidecar["tool_versions"]["fmpy"]
    columns, data = read_results(output / "results.csv")
    assert columns == ["time", "failing.y", "gain.y"] and len(data) == 4  # gain.u is failing.y's column


def test_parquet_results_hold_the_same_numbers_as_csv(capsys, tmp_path, good_system):
    pytest.importorskip("pyarrow")
    assert run_cli(capsys, "run", good_system, "--output", tmp_path / "csv")[0] == 0
    assert run_cli(capsys, "run", good_system, "--output", tmp_path / "pq", "--format", "parquet")[0] == 0
    csv_columns, csv_data = read_results(tmp_path / "csv" / "results.csv")
    pq_columns, pq_data = read_results(tmp_path / "pq" / "results.parquet")
    assert csv_columns == pq_columns and np.array_equal(csv_data, pq_data)


def test_plot_command_writes_a_png_of_the_chosen_variables(capsys, tmp_path, good_system):
    assert run_cli(capsys, "run", good_system, "--output", tmp_path / "out", "--record-all")[0] == 0
    code, out, _ = run_cli(capsys, "plot", tmp_path / "out" / "results.csv", "gain.y", "u")
    assert code == 0
    png = tmp_path / "out" / "results_gain-y_u.png"
    assert out.strip() == str(png) and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    code, _, err = run_cli(capsys, "plot", tmp_path / "out" / "results.csv", "nothing")
    assert code == 1 and "no variable 'nothing'" in err


def test_info_describes_fmu_and_system(capsys, good_system, toy_fmus):
    code, out, _ = run_cli(capsys, "info", toy_fmus["Gain"])
    assert code == 0
    assert "y" in out and "<- u" in out  # the declared feedthrough
    code, out, _ = run_cli(capsys, "info", good_system)
    assert code == 0
    assert "failing.y -> gain.u" in out and "double" in out and "triple" in out


@pytest.mark.slow
def test_auv_system_writes_results_four_figures_and_error_summary(capsys, tmp_path, project_fmus):
    ssp = write_auv_ssp("auv_sp", project_fmus, tmp_path / "auv_sp.ssp")
    with zipfile.ZipFile(ssp) as archive:
        assert {"SystemStructure.ssd", "resources/AuvPlant.fmu", "resources/SpController.fmu"} <= \
            set(archive.namelist())
    output = tmp_path / "out"
    code, out, err = run_cli(capsys, "run", ssp, "--stop-time", "3", "--output", output, "--record-all")
    assert code == 0, err
    for name in ("path.png", "errors_velocities.png", "torques.png", "disturbances.png"):
        assert (output / name).read_bytes()[:4] == b"\x89PNG"
    columns, data = read_results(output / "results.csv")
    time, e_h = data[:, 0], data[:, columns.index("controller.e_h")]
    # the RMS over time, sqrt(integral of e_h^2 dt / duration): the trapezoidal rule by hand
    rms = math.sqrt(float(np.sum(0.5 * (e_h[1:] ** 2 + e_h[:-1] ** 2) * np.diff(time))) / (time[-1] - time[0]))
    assert f"final {e_h[-1]:+.6g} m, RMS {rms:.6g} m" in out
    # default coupling is delay-free: the plant's torque at each point is what the
    # controller computed from the plant's state at that same point
    assert np.array_equal(data[:, columns.index("plant.tau_q")], data[:, columns.index("controller.tau_q")])
    assert np.array_equal(data[:, columns.index("plant.x")], data[:, columns.index("controller.x")])


def test_output_interval_and_variables_choose_rows_and_columns(capsys, tmp_path, good_system):
    output = tmp_path / "out"
    code, _, err = run_cli(capsys, "run", good_system, "--output", output, "--stop-time", "2",
                           "--output-interval", "1.0", "--variables", "gain.y,failing.y")
    assert code == 0, err
    columns, data = read_results(output / "results.csv")
    assert columns == ["time", "failing.y", "gain.y"]  # SSD component order, each its own
    assert list(data[:, 0]) == [0.0, 1.0, 2.0]
    # no --parameter-set: the one binding ("double") applies
    assert np.array_equal(data[:, 2], 2.0 * data[:, 0])


@pytest.mark.parametrize("options, message", [
    (["--output-interval", "0.75"], "output interval 0.75 is not a whole number of steps of 0.5"),
    (["--variables", "gain.nothing"], "cannot record 'gain.nothing'"),
])
def test_bad_output_choices_are_errors_before_the_run(capsys, tmp_path, good_system, options, message):
    code, _, err = run_cli(capsys, "run", good_system, "--output", tmp_path / "out", *options)
    assert code == 1 and message in err
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_run_without_ssp_builds_and_runs_the_default_system(tmp_path):
    """The README's first command, in a fresh process with an empty build folder."""
    environment = {**os.environ, "ORCHESTRATE_BUILD_DIR": str(tmp_path / "build")}
    result = subprocess.run([sys.executable, "-m", "orchestrate.cli", "run", "--stop-time", "0.5",
                             "--output", str(tmp_path / "out")], cwd=REPOSITORY, env=environment,
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "build" / "ssp" / "auv_sp.ssp").is_file()
    assert sorted(p.name for p in (tmp_path / "build" / "fmu").iterdir()) == ["AuvPlant.fmu", "SpController.fmu"]
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [
        "disturbances.png", "errors_velocities.png", "path.png", "results.csv", "results.json", "torques.png"]
    assert json.loads((tmp_path / "out" / "results.json").read_text())["stop_time"] == 0.5
    assert "e_v" in result.stdout and "e_h" in result.stdout


def test_progress_bar_redraws_at_most_a_hundred_times_and_ends_at_100_percent(capsys):
    from types import SimpleNamespace
    from orchestrate.cli.run import progress_bar
    steps = 1000
    show = progress_bar(SimpleNamespace(steps=steps, start_time=0.0, step_size=0.01))
    for k in range(steps + 1):
        show(k, steps)
    show(None, None)
    err = capsys.readouterr().err
    assert 50 <= err.count("\r") <= 101
    assert err.rstrip("\n").rsplit("\r", 1)[-1].startswith("[" + "#" * 40 + "] 100.0%  t = 10 s")
