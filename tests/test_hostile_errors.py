"""One line, the real reason, no traceback (docs/guarantees.md): each of the examples below
ends in one line naming the file, value or folder; the first error wins over a failing
cleanup; --resume redoes what it cannot read, with a warning. (Corrupt deflate data is in
test_hostile_archives.py, --stop-time 1e308 and --step-size 5e-324 in
test_hostile_numbers.py.)"""

import shutil
import subprocess
import sys

import pytest

from conftest import gain_system, write_ssd
from orchestrate.cli import main
from orchestrate.errors import OrchestrateError

RAMP = [("s", "output", "m")]


def one_line(capsys, code):
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert code == 1 and len(lines) == 1 and lines[0].startswith("orchestrate: error: "), err
    assert "Traceback" not in err
    return lines[0]


def test_a_unit_with_factor_0_is_one_line_naming_the_unit(capsys, tmp_path, toy_fmus):
    units = ('<ssd:Units><ssc:Unit name="m"><ssc:BaseUnit m="1"/></ssc:Unit>'
             '<ssc:Unit name="nothing"><ssc:BaseUnit m="1" factor="0"/></ssc:Unit></ssd:Units>')
    folder = write_ssd(tmp_path / "zero", toy_fmus, {"ramp": ("Ramp", RAMP), "gain": ("Gain", [
        ("u", "input", "nothing"), ("y", "output")])}, [("ramp.s", "gain.u")], experiment=(0.0, 1.0, 0.5),
        units=units)
    line = one_line(capsys, main(["run", str(folder), "--no-plot", "--output", str(tmp_path / "out")]))
    assert "SystemStructure.ssd: Units: unit 'nothing' has factor 0.0" in line
    assert "the factor must be a finite number other than 0" in line


def test_invalid_utf8_in_an_ssd_is_reported_as_such_not_as_a_missing_file(capsys, tmp_path, toy_fmus):
    folder = gain_system(tmp_path / "latin1", toy_fmus)
    ssd = folder / "SystemStructure.ssd"
    ssd.write_bytes(ssd.read_bytes().replace(b'name="test"', b'name="t\xe9st"', 1))
    line = one_line(capsys, main(["run", str(folder), "--no-plot", "--output", str(tmp_path / "out")]))
    assert "SystemStructure.ssd: not well-formed XML: Invalid bytes in character encoding" in line
    assert "not found" not in line


def test_a_study_with_a_nan_value_is_refused_before_any_run(tmp_path, toy_fmus):
    pytest.importorskip("pyarrow")
    from orchestrate.sweep.runner import run_sweep
    folder = gain_system(tmp_path / "gain", toy_fmus)
    study = tmp_path / "nan.toml"
    study.write_text('stop_time = 1.0\nstep_size = 0.5\n[parameters]\n"a.k" = { values = [1.0, nan] }\n')
    with pytest.raises(OrchestrateError, match="parameter 'a.k': value nan is not a finite number; list finite numbers only"):
        run_sweep(folder, study, workers=1, output=tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_an_unexpected_exception_is_still_one_line(capsys, monkeypatch):
    from orchestrate.cli import info

    def broken(arguments):
        raise TypeError("an argument of the wrong kind")
    monkeypatch.setattr(info, "info_command", broken)
    monkeypatch.delenv("ORCHESTRATE_TRACEBACK", raising=False)
    line = one_line(capsys, main(["info", "x.fmu"]))
    assert line == ("orchestrate: error: internal error, TypeError: an argument of the wrong kind "
                    "(ORCHESTRATE_TRACEBACK=1 shows where)")


# ------------------------------------------------------------------------------ small file systems
def in_a_small_file_system(mount_point, options, command):
    """Run ``command`` with a tmpfs (``options``: "ro", "size=...") mounted at ``mount_point``
    in a mount namespace of its own (so nothing stays mounted); skipped where that is not
    allowed."""
    if shutil.which("unshare") is None:
        pytest.skip("no unshare here")
    mount_point.mkdir()
    script = 'mount -t tmpfs -o "$1" tmpfs "$2" || exit 99; shift 2; exec "$@"'
    result = subprocess.run(["unshare", "--mount", "--map-root-user", "sh", "-c", script, "sh", options,
                             str(mount_point), *command], capture_output=True, text=True, timeout=300)
    if result.returncode == 99 or "unshare:" in result.stderr:
        pytest.skip(f"cannot mount a tmpfs in a namespace here: {result.stderr.strip()}")
    return result


def orchestrate(*arguments):
    return [sys.executable, "-m", "orchestrate.cli", *map(str, arguments)]


def test_an_output_folder_on_a_read_only_mount_is_reported_as_read_only(tmp_path, toy_fmus):
    folder = gain_system(tmp_path / "gain", toy_fmus)
    mount = tmp_path / "ro"
    result = in_a_small_file_system(mount, "ro", orchestrate("run", folder, "--no-plot", "--output", mount / "out"))
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 1 and len(lines) == 1, result.stderr
    # the folder is claimed first (orchestrate.folder_claims), by a file beside it: that is refused
    assert lines[0] == (f"orchestrate: error: cannot write the results to {mount / 'out'}: Read-only file "
                        f"system (claiming it with {mount / '.out.orchestrate-lock'})")


@pytest.mark.slow
def test_parquet_on_a_full_disk_is_one_line_and_keeps_the_groups_written(tmp_path, toy_fmus):
    from orchestrate.results.parquet import GROUP_ROWS
    folder = write_ssd(tmp_path / "ramp", toy_fmus, {"ramp": ("Ramp", RAMP)}, [], experiment=(0.0, 1.0, 0.5))
    mount = tmp_path / "small"
    # room for a few groups of 2 columns of 8-byte values: the disk fills mid-run
    check = ("import sys, numpy; from orchestrate.results import read_results; "
             "c, d = read_results(sys.argv[1]); print(len(d), bool((d[:, 1] == d[:, 0]).all()))")
    command = ["sh", "-c", f'"$@"; code=$?; {sys.executable} -c "{check}" "{mount}/out/results.parquet"; exit $code',
               "sh", *orchestrate("run", folder, "--no-plot", "--output", mount / "out", "--format", "parquet",
                                  "--stop-time", "1e6")]
    result = in_a_small_file_system(mount, f"size={4 * GROUP_ROWS * 2 * 8 + 8192}", command)
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 1 and len(lines) == 1, result.stderr
    assert lines[0] == f"orchestrate: error: cannot write the results to {mount / 'out'}: No space left on device"
    rows, consistent = result.stdout.strip().splitlines()[-1].split()  # after the run's summary
    assert int(rows) >= GROUP_ROWS and int(rows) % GROUP_ROWS == 0 and consistent == "True"


# ------------------------------------------------------------------------------ resume
@pytest.fixture
def small_sweep(gain_study):
    return gain_study("three", 'stop_time = 1.0\nstep_size = 0.5\n[parameters]\n"a.k" = { values = [1.0, 2.0, 3.0] }\n')


@pytest.mark.slow
def test_resume_redoes_a_truncated_part_and_runs_file_with_a_warning(capsys, tmp_path, small_sweep):
    import pyarrow.parquet as pq
    from orchestrate.sweep.runner import PARTS, run_sweep
    folder, study = small_sweep
    output = tmp_path / "sweep"
    runs = run_sweep(folder, study, workers=1, output=output, max_runs=2)
    assert pq.read_table(runs).num_rows == 2
    # a part cut short (a full disk), beside a runs file cut short
    whole = runs.read_bytes()
    (output / PARTS / "run-000002-0123456789abcdef.parquet").write_bytes(whole[:len(whole) // 2])
    runs.write_bytes(whole[:-10])
    capsys.readouterr()
    complete = pq.read_table(run_sweep(folder, study, workers=1, output=output, resume=True)).to_pylist()
    err = capsys.readouterr().err
    assert err.count("orchestrate: warning:") == 2 and "its runs will be run again" in err
    assert [row["run_index"] for row in complete] == [0, 1, 2]
    assert all(row["status"] == "ok" for row in complete)
    assert sorted(p.name for p in output.iterdir() if p.name.endswith(".unreadable")) == ["runs.parquet.unreadable"]


def test_resume_over_a_truncated_sweep_json_is_one_line(capsys, tmp_path, small_sweep):
    folder, study = small_sweep
    output = tmp_path / "sweep"
    output.mkdir()
    (output / "sweep.json").write_text('{"study": {"name": "three"')
    line = one_line(capsys, main(["sweep", str(folder), str(study), "--workers", "1", "--output", str(output),
                                  "--resume"]))
    assert f"cannot resume {output}: {output / 'sweep.json'} is not readable" in line
    # left as it was, for its owner to look at
    assert [p.name for p in output.iterdir()] == ["sweep.json"]
    assert (output / "sweep.json").read_text() == '{"study": {"name": "three"'
