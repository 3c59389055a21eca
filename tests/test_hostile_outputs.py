"""The sidecar and the data never disagree (docs/guarantees.md): results.json is written
first, saying "running", and again at the end; a run into a folder that holds anything is
refused, naming it and --overwrite, or with --overwrite replaces it whole; a Parquet run
killed mid-way leaves its finished row groups readable."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from conftest import GAIN, write_ssd
from orchestrate import api
from orchestrate.cli import main
from orchestrate.errors import OrchestrateError
from orchestrate.results import read_results
from orchestrate.results.parquet import GROUP_ROWS

RAMP = [("s", "output", "m")]


@pytest.fixture
def ramp_gain(tmp_path, toy_fmus):
    """s = t (the ramp), y = 2 s (the gain): every row's truth is its time."""
    return write_ssd(tmp_path / "ramp_gain", toy_fmus, {"ramp": ("Ramp", RAMP), "gain": ("Gain", GAIN)},
                     [("ramp.s", "gain.u")], experiment=(0.0, 2.0, 0.5))


def sidecar(folder):
    return json.loads((folder / "results.json").read_text())


def refused(capsys, *arguments):
    code = main([str(a) for a in arguments])
    err = capsys.readouterr().err
    assert code == 1 and len(err.strip().splitlines()) == 1, err
    return err.strip()


def start_killable_run(ssp, output, *options):
    """``orchestrate run`` in its own process, returned once its results file has rows."""
    process = subprocess.Popen([sys.executable, "-m", "orchestrate.cli", "run", str(ssp), "--no-plot",
                                "--output", str(output), *options],
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    return process


def wait_for(condition, process, timeout=120):
    deadline = time.monotonic() + timeout
    while not condition():
        assert process.poll() is None, process.stderr.read()
        assert time.monotonic() < deadline, "the run never got there"
        time.sleep(0.02)


def test_a_rerun_killed_leaves_its_own_running_sidecar_beside_its_rows_never_the_old_one(capsys, tmp_path,
                                                                                         ramp_gain):
    output = tmp_path / "out"
    assert main(["run", str(ramp_gain), "--no-plot", "--output", str(output)]) == 0
    assert sidecar(output)["status"] == "ok" and sidecar(output)["stop_time"] == 2.0
    rerun = start_killable_run(ramp_gain, output, "--overwrite", "--stop-time", "1e6")
    results = output / "results.csv"
    wait_for(lambda: results.is_file() and results.stat().st_size > 20000, rerun)
    rerun.send_signal(signal.SIGKILL)
    rerun.wait(timeout=60)
    described = sidecar(output)
    assert described["status"] == "running" and described["stop_time"] == 1e6
    columns, data = read_results(results)
    assert len(data) >= 1000 and columns == ["time", "ramp.s", "gain.y"]
    assert np.array_equal(data[:, 0], 0.5 * np.arange(len(data)))
    assert np.array_equal(data[:, 1], data[:, 0]) and np.array_equal(data[:, 2], 2 * data[:, 0])
    assert sorted(p.name for p in output.iterdir()) == ["results.csv", "results.json"]


def test_a_run_into_a_folder_that_holds_anything_is_refused_naming_it_and_the_flag(capsys, tmp_path,
                                                                                  ramp_gain):
    output = tmp_path / "out"
    assert main(["run", str(ramp_gain), "--no-plot", "--output", str(output)]) == 0
    before = {p.name: p.read_bytes() for p in output.iterdir()}
    line = refused(capsys, "run", ramp_gain, "--no-plot", "--output", output, "--stop-time", "1")
    assert line == (f"orchestrate: error: {output} is not empty: give --overwrite (overwrite=True) to replace it "
                    "with this run's results, or another --output (output=)")
    assert {p.name: p.read_bytes() for p in output.iterdir()} == before
    with pytest.raises(OrchestrateError, match="is not empty: give --overwrite"):
        api.run(ramp_gain, output=output)
    # a folder that is not a run's is not replaced even with --overwrite
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("years of work")
    line = refused(capsys, "run", ramp_gain, "--no-plot", "--output", mine, "--overwrite")
    assert f"{mine} holds no results.json: --overwrite (overwrite=True) replaces only the files of an earlier run" in line
    assert (mine / "thesis.tex").read_text() == "years of work"


def test_overwrite_with_another_format_replaces_the_earlier_runs_files_and_keeps_the_rest(capsys, tmp_path, ramp_gain):
    output = tmp_path / "out"
    assert main(["run", str(ramp_gain), "--no-plot", "--output", str(output)]) == 0
    (output / "notes.txt").write_text("the user's, not the run's")
    assert main(["run", str(ramp_gain), "--no-plot", "--output", str(output), "--overwrite",
                 "--format", "parquet", "--stop-time", "1"]) == 0, capsys.readouterr().err
    # the earlier run's CSV file goes with it; what the run did not write stays
    assert sorted(p.name for p in output.iterdir()) == ["notes.txt", "results.json", "results.parquet"]
    described = sidecar(output)
    assert (described["status"], described["format"], described["stop_time"], described["rows"]) == \
        ("ok", "parquet", 1.0, 3)
    assert not list(tmp_path.glob(".out.replaced-*"))


@pytest.mark.slow
def test_a_killed_parquet_run_keeps_its_finished_row_groups_readable(tmp_path, ramp_gain):
    pq = pytest.importorskip("pyarrow.parquet")
    output = tmp_path / "out"
    run = start_killable_run(ramp_gain, output, "--format", "parquet", "--stop-time", "1e6")
    results = output / "results.parquet"
    # two row groups of 3 columns of 8-byte values are on disk
    wait_for(lambda: results.is_file() and results.stat().st_size > 2 * GROUP_ROWS * 3 * 8, run)
    run.send_signal(signal.SIGKILL)
    run.wait(timeout=60)
    columns, data = read_results(results)
    rows = len(data)
    assert rows >= 2 * GROUP_ROWS and rows % GROUP_ROWS == 0
    assert np.array_equal(data[:, 0], 0.5 * np.arange(rows))
    assert np.array_equal(data[:, columns.index("ramp.s")], data[:, 0])
    assert np.array_equal(data[:, columns.index("gain.y")], 2 * data[:, 0])
    assert sidecar(output)["status"] == "running"
    # the file ends in a footer, for any reader, unless the kill fell inside the one write
    # of a group and its footer (a fraction of a millisecond a group): then ours reads back
    try:
        table = pq.read_table(results)
    except (OSError, ValueError):  # pyarrow's ArrowInvalid is a ValueError
        return
    assert table.num_rows == rows and table.column_names == columns


def test_a_parquet_file_torn_mid_group_is_read_up_to_its_last_footer_with_a_warning(capsys, tmp_path):
    pytest.importorskip("pyarrow")
    from orchestrate.results.parquet import StreamingParquetFile
    path = tmp_path / "results.parquet"
    writer = StreamingParquetFile(path, ["time", "x"])
    block = np.column_stack([np.arange(100.0), np.arange(100.0) ** 2])
    writer.write_group(block[:60])
    writer.write_group(block[60:])
    size = path.stat().st_size
    writer._file.close()
    with open(path, "r+b") as torn:  # a third group cut short: its bytes, no footer after
        torn.seek(size)
        torn.write(os.urandom(300))
    columns, data = read_results(path)
    assert columns == ["time", "x"] and np.array_equal(data, block)
    assert "was cut short (a killed run?): read its first 100 rows" in capsys.readouterr().err


def test_a_sweep_into_a_folder_that_holds_no_sweep_is_refused(tmp_path, ramp_gain):
    pytest.importorskip("pyarrow")
    from orchestrate.sweep.runner import run_sweep
    output = tmp_path / "out"
    output.mkdir()
    (output / "results.csv").write_text("time\n")
    study = tmp_path / "study.toml"
    study.write_text('stop_time = 1.0\nstep_size = 0.5\n[parameters]\n"gain.k" = { values = [1.0, 2.0] }\n')
    with pytest.raises(OrchestrateError, match=f"{output} is not empty and holds no sweep"):
        run_sweep(ramp_gain, study, workers=1, output=output)
    assert sorted(p.name for p in output.iterdir()) == ["results.csv"]


def test_each_run_replaces_the_earlier_runs_files_in_the_default_folder_but_no_foreign_folder(capsys, tmp_path,
                                                                                               ramp_gain, monkeypatch):
    monkeypatch.chdir(tmp_path)
    default = tmp_path / "results" / "test"
    assert main(["run", str(ramp_gain), "--no-plot"]) == 0
    (default / "notes.txt").write_text("the user's")
    assert main(["run", str(ramp_gain), "--no-plot", "--stop-time", "1"]) == 0, capsys.readouterr().err
    assert sorted(p.name for p in default.iterdir()) == ["notes.txt", "results.csv", "results.json"]
    assert sidecar(default)["stop_time"] == 1.0
    (default / "results.json").unlink()
    line = refused(capsys, "run", ramp_gain, "--no-plot")
    assert "holds no results.json" in line and (default / "results.csv").is_file()
