"""``orchestrate pack`` writes only what ``orchestrate run`` reads: it refuses, in one line
and before writing, what a run of the archive would refuse (two connections into one input,
a parameter set file name over 255 bytes, times that are not finite), and keeps every time
it is given (a start time alone is the archive's DefaultExperiment)."""

import pytest

from conftest import run_cli
from orchestrate.ssp.reader import open_system


def gains(toy_fmus, *names):
    return [option for name in names for option in ("--component", f"{name}={toy_fmus['Gain']}")]


def refused(capsys, target, arguments, *fragments):
    code, _, err = run_cli(capsys, "pack", target, *arguments)
    assert code == 1 and err.startswith("orchestrate: error: ") and err.count("\n") == 1, err
    for fragment in fragments:
        assert fragment in err, err
    assert not target.exists()


def test_pack_refuses_two_connections_into_one_input(capsys, tmp_path, toy_fmus):
    refused(capsys, tmp_path / "two.ssp", [*gains(toy_fmus, "a", "b", "c"), "--connect", "a.y=c.u",
                                           "--connect", "b.y=c.u"],
            "input 'c.u' is the end of two connections (from 'a.y' and 'b.y')")


def test_pack_refuses_a_parameter_set_file_name_a_run_cannot_write(capsys, tmp_path, toy_fmus):
    long_name = "g" * 300
    refused(capsys, tmp_path / "long.ssp", [*gains(toy_fmus, long_name), "--parameter", f"s:{long_name}.k=2"],
            "the parameter set file", "at most 255 bytes")


def test_a_long_name_that_fits_packs_and_runs(capsys, tmp_path, toy_fmus):
    name = "g" * 240  # s.<name>.ssv: 246 bytes
    target = tmp_path / "fits.ssp"
    assert run_cli(capsys, "pack", target, *gains(toy_fmus, name), "--parameter", f"s:{name}.k=2",
                   "--stop-time", "1", "--step-size", "0.5")[0] == 0
    code, _, err = run_cli(capsys, "run", target, "--output", tmp_path / "out", "--no-plot")
    assert code == 0, err


@pytest.mark.parametrize("option, value", [("--start-time", "inf"), ("--start-time", "nan"),
                                           ("--stop-time", "inf"), ("--step-size", "nan")])
def test_pack_refuses_a_time_that_is_not_finite(capsys, tmp_path, toy_fmus, option, value):
    refused(capsys, tmp_path / "inf.ssp", [*gains(toy_fmus, "a"), option, value], "is not a finite number")


def test_pack_refuses_times_the_doubles_cannot_resolve(capsys, tmp_path, toy_fmus):
    refused(capsys, tmp_path / "fine.ssp", [*gains(toy_fmus, "a"), "--start-time", "1e15", "--stop-time",
                                            "1.00000000001e15", "--step-size", "0.01"], "too fine")


def test_a_start_time_alone_is_kept_and_the_archive_runs_from_it(capsys, tmp_path, toy_fmus):
    target = tmp_path / "late.ssp"
    assert run_cli(capsys, "pack", target, *gains(toy_fmus, "a"), "--start-time", "5")[0] == 0
    with open_system(target) as system:
        assert (system.start_time, system.stop_time, system.step_size) == (5.0, None, None)
    code, out, err = run_cli(capsys, "run", target, "--stop-time", "6", "--step-size", "0.5",
                             "--output", tmp_path / "out", "--no-plot")
    assert code == 0 and "5 .. 6 s" in out, (out, err)
