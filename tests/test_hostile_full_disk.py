"""A full disk (docs/guarantees.md): on a 2 MB file system a run fails with one line, and its
sidecar says so ("failed", the reason) and counts exactly the rows its results file holds,
CSV or Parquet, with no temporary file left beside them.

The file system is a 2 MB tmpfs the test mounts where it may (as root); elsewhere the
results writers' one write function is made to fail with ENOSPC past 2 MB, as the disk
would."""

import errno
import json
import os
import subprocess

import numpy as np
import pytest

from conftest import GAIN, write_ssd
from orchestrate.cli import main
from orchestrate.results import parquet, read_results, writers
from orchestrate.results.parquet import GROUP_ROWS

RAMP = [("s", "output", "m")]
SIZE = 2 * 1024 * 1024


@pytest.fixture
def ramp_gain(tmp_path, toy_fmus):
    """s = t, y = 2 s: every row's truth is its time."""
    return write_ssd(tmp_path / "ramp_gain", toy_fmus, {"ramp": ("Ramp", RAMP), "gain": ("Gain", GAIN)},
                     [("ramp.s", "gain.u")], experiment=(0.0, 2.0, 0.5))


@pytest.fixture
def small_disk(tmp_path, monkeypatch):
    """A folder on a file system of 2 MB."""
    disk = tmp_path / "disk"
    disk.mkdir()
    mounted = os.geteuid() == 0 and subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={SIZE}", "tmpfs", str(disk)], capture_output=True).returncode == 0
    if mounted:
        yield disk
        subprocess.run(["umount", str(disk)], check=True)
        return
    left = [SIZE]
    write_fully = parquet.write_fully

    def full_past_2_mb(file, data):
        if len(data) > left[0]:
            file.write(bytes(memoryview(data)[:left[0]]))  # what fits, as a disk takes it
            left[0] = 0
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        left[0] -= len(data)
        write_fully(file, data)
    monkeypatch.setattr(parquet, "write_fully", full_past_2_mb)
    monkeypatch.setattr(writers, "write_fully", full_past_2_mb)
    yield disk


@pytest.mark.parametrize("format_name", ["csv", "parquet"])
@pytest.mark.slow
def test_a_run_that_fills_the_disk_says_failed_and_counts_the_rows_its_file_holds(capsys, ramp_gain, small_disk,
                                                                                  format_name):
    if format_name == "parquet":
        pq = pytest.importorskip("pyarrow.parquet")
    output = small_disk / "out"
    code = main(["run", str(ramp_gain), "--no-plot", "--output", str(output), "--format", format_name,
                 "--stop-time", "1e6"])  # 2 * 10^6 rows: tens of MB
    err = capsys.readouterr().err
    assert code == 1 and len(err.strip().splitlines()) == 1, err
    assert err.startswith(f"orchestrate: error: cannot write the results to {output}: No space left on device")
    results = output / f"results.{format_name}"
    assert sorted(p.name for p in output.iterdir()) == sorted([results.name, "results.json"])
    assert sorted(p.name for p in small_disk.iterdir()) == ["out"]  # nor the claim
    described = json.loads((output / "results.json").read_text())
    assert described["status"] == "failed" and "No space left on device" in described["error"]
    columns, data = read_results(results)
    rows = len(data)
    assert described["rows"] == rows > 0 and columns == ["time", "ramp.s", "gain.y"]
    assert np.array_equal(data[:, 0], 0.5 * np.arange(rows)) and np.array_equal(data[:, 2], 2 * data[:, 0])
    if format_name == "parquet":  # any reader, not only ours: the file ends in its last footer
        assert pq.read_table(results).num_rows == rows and rows % GROUP_ROWS == 0
    else:  # the file ends with its last whole row
        assert results.read_bytes().endswith(b"\n")


def test_a_disk_full_before_the_first_row_leaves_no_sidecar_that_claims_rows(capsys, ramp_gain, small_disk):
    if not os.path.ismount(small_disk):  # never fill a real disk
        pytest.skip("the fake full disk fills only the results files")
    filler = small_disk / "filler"
    with open(filler, "wb", buffering=0) as file:  # the 2 MB disk full
        try:
            while True:
                file.write(b"\0" * 4096)
        except OSError:
            pass
    output = small_disk / "out"
    code = main(["run", str(ramp_gain), "--no-plot", "--output", str(output)])
    err = capsys.readouterr().err
    assert code == 1 and len(err.strip().splitlines()) == 1 and "No space left on device" in err, err
    left = sorted(p.name for p in output.iterdir()) if output.exists() else []
    assert all(not name.endswith(".tmp") for name in left), left
    if "results.json" in left:
        described = json.loads((output / "results.json").read_text())
        assert described["status"] == "failed" and described["rows"] == 0
