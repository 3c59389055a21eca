"""Damaged data never reads as data: a results file changed after its run wrote it (4 KB
zeroed in the middle, one byte flipped, the file cut short) is refused with one line naming
the file and the place (Parquet: the column and row group whose page checksum fails; CSV:
the rows whose block no longer matches the CRC-32 the sidecar records), and an undamaged
file reads back exactly."""

import shutil

import numpy as np
import pytest

from conftest import GAIN, write_ssd
from orchestrate.cli import main
from orchestrate.errors import OrchestrateError
from orchestrate.results import load_result, read_results
from orchestrate.results.writers import BLOCK_ROWS

RAMP = [("s", "output", "m")]
STEP, STOP = 0.5, 1e4
ROWS = int(STOP / STEP) + 1


@pytest.fixture(scope="module")
def written(tmp_path_factory, toy_fmus):
    """{format: the results file of one finished run}: s = t (the ramp), y = 2 s (the gain)."""
    folder = tmp_path_factory.mktemp("damage")
    ssp = write_ssd(folder / "ramp_gain", toy_fmus, {"ramp": ("Ramp", RAMP), "gain": ("Gain", GAIN)},
                    [("ramp.s", "gain.u")], experiment=(0.0, 2.0, STEP))
    files = {}
    for format_name in ("csv", "parquet"):
        output = folder / format_name
        assert main(["run", str(ssp), "--no-plot", "--output", str(output), "--stop-time", str(STOP),
                     "--format", format_name]) == 0
        files[format_name] = output / f"results.{format_name}"
    return files


def damaged_copy(results, tmp_path, how):
    """A copy of the run's folder with its results file damaged ``how``; (path, offset):
    where the damage begins."""
    folder = tmp_path / how
    shutil.copytree(results.parent, folder)
    path = folder / results.name
    data = bytearray(path.read_bytes())
    middle = len(data) // 2
    if how == "zeroed":
        data[middle:middle + 4096] = bytes(4096)
    elif how == "flipped":
        data[middle] ^= 0x01
    else:
        del data[middle:]
    path.write_bytes(bytes(data))
    return path, middle


def refused_by_plot(capsys, path):
    code = main(["plot", str(path), "gain.y", "--output", str(path.with_suffix(".png"))])
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert code == 1 and len(lines) == 1 and lines[0].startswith("orchestrate: error: "), err
    assert not path.with_suffix(".png").exists()
    return lines[0]


def chunk_span(chunk):
    """(first byte, end) of a column chunk (its dictionary page first, where it has one)."""
    start = chunk.dictionary_page_offset if chunk.has_dictionary_page else chunk.data_page_offset
    return start, start + chunk.total_compressed_size


def parquet_chunk_at(path, offset):
    """(column, row group from 1, row groups) of the column chunk holding byte ``offset``, from
    the file's own metadata."""
    import pyarrow.parquet as pq
    metadata = pq.read_metadata(path)
    for group in range(metadata.num_row_groups):
        for column in range(metadata.num_columns):
            start, end = chunk_span(metadata.row_group(group).column(column))
            if start <= offset < end:
                return metadata.schema.names[column], group + 1, metadata.num_row_groups
    raise AssertionError(f"byte {offset} is in no column chunk")


def csv_rows_at(data, offset):
    """(first, last) row of the writer's block holding byte ``offset`` of CSV ``data``,
    counting the line feeds before it (the rows hold no texts)."""
    row = data[:offset].count(b"\n")  # the header is line 0, row r is line r
    first = (row - 1) // BLOCK_ROWS * BLOCK_ROWS + 1
    return first, min(first + BLOCK_ROWS - 1, ROWS)


@pytest.mark.parametrize("format_name", ["csv", "parquet"])
def test_an_undamaged_results_file_reads_back_exactly(written, format_name, capsys):
    if format_name == "parquet":
        pytest.importorskip("pyarrow")
    columns, data = read_results(written[format_name])
    assert len(data) == ROWS and capsys.readouterr().err == ""
    assert np.array_equal(data[:, 0], STEP * np.arange(ROWS))
    assert np.array_equal(data[:, columns.index("ramp.s")], data[:, 0])
    assert np.array_equal(data[:, columns.index("gain.y")], 2 * data[:, 0])


@pytest.mark.parametrize("how", ["zeroed", "flipped"])
def test_a_damaged_parquet_page_is_refused_naming_its_column_and_row_group(written, tmp_path, capsys, how):
    pytest.importorskip("pyarrow")
    path, offset = damaged_copy(written["parquet"], tmp_path, how)
    column, group, groups = parquet_chunk_at(written["parquet"], offset)
    line = refused_by_plot(capsys, path)
    assert line.startswith(f"orchestrate: error: {path}: damaged: column '{column}' of row group {group} "
                           f"(of {groups}) does not read back: ")
    assert "CRC checksum" in line


FOOTER_REFUSAL = ("orchestrate: error: {path}: damaged: its footer (its last {length} bytes: the columns and "
                  "where their pages are) is not what its run wrote (cut short, or its CRC-32 differs from "
                  "the one results.json records)")


def footer_length(data):
    """The bytes of a Parquet file's footer: its metadata, their length, "PAR1"."""
    return int.from_bytes(data[-8:-4], "little") + 8


def test_a_finished_runs_parquet_file_cut_short_is_refused_not_read_in_part(written, tmp_path, capsys):
    pytest.importorskip("pyarrow")
    path, _ = damaged_copy(written["parquet"], tmp_path, "cut")
    length = footer_length(written["parquet"].read_bytes())
    assert refused_by_plot(capsys, path) == FOOTER_REFUSAL.format(path=path, length=length)


def test_a_column_renamed_in_a_parquet_footer_is_refused(written, tmp_path, capsys):
    """A byte flipped in a column's name leaves a footer any reader takes: only the CRC-32
    the sidecar records of the footer tells."""
    pytest.importorskip("pyarrow")
    folder = tmp_path / "renamed"
    shutil.copytree(written["parquet"].parent, folder)
    path = folder / "results.parquet"
    data = bytearray(path.read_bytes())
    length = footer_length(data)
    name = data.rindex(b"gain.y")
    assert name > len(data) - length  # in the footer
    data[name + 5] ^= ord("y") ^ ord("z")  # gain.y becomes gain.z
    path.write_bytes(bytes(data))
    assert refused_by_plot(capsys, path) == FOOTER_REFUSAL.format(path=path, length=length)


@pytest.mark.parametrize("how", ["zeroed", "flipped"])
def test_a_damaged_csv_block_is_refused_naming_its_rows(written, tmp_path, capsys, how):
    path, offset = damaged_copy(written["csv"], tmp_path, how)
    first, last = csv_rows_at(written["csv"].read_bytes(), offset)
    line = refused_by_plot(capsys, path)
    assert line.startswith(f"orchestrate: error: {path}: damaged: rows {first} to {last} (bytes ")
    assert line.endswith("are not what its run wrote (their CRC-32 differs from the one results.json records)")


def test_a_finished_runs_csv_file_cut_short_is_refused_naming_the_rows_kept(written, tmp_path, capsys):
    path, offset = damaged_copy(written["csv"], tmp_path, "cut")
    first, _ = csv_rows_at(written["csv"].read_bytes(), offset)
    size = written["csv"].stat().st_size
    assert refused_by_plot(capsys, path) == (f"orchestrate: error: {path}: damaged: it holds {offset} bytes where "
                                             f"results.json records {size} (cut short after row {first - 1}?)")


def test_a_killed_runs_csv_file_cut_mid_line_reads_up_to_its_last_whole_line_with_a_warning(
        written, tmp_path, capsys):
    """A sidecar that says "running" (a run killed outright, here inside the write of a
    block) records no blocks: the whole rows on disk are read, as the killed-run guarantee says."""
    import json
    path, offset = damaged_copy(written["csv"], tmp_path, "cut")
    sidecar = path.with_suffix(".json")
    described = json.loads(sidecar.read_text())
    described.update(status="running", results_file=None)  # the sidecar of a run that runs
    sidecar.write_text(json.dumps(described))
    assert not path.read_bytes().endswith(b"\n")  # cut inside a line
    result = load_result(path)
    kept = written["csv"].read_bytes()[:offset].count(b"\n") - 1  # whole lines but the header
    assert len(result.data) == kept and np.array_equal(result.data[:, 0], STEP * np.arange(kept))
    assert np.array_equal(result.data[:, result.columns.index("gain.y")], 2 * result.data[:, 0])
    assert capsys.readouterr().err.strip() == (f"orchestrate: warning: {path} was cut short (a killed run?): read "
                                               "its rows up to its last whole line")


def test_a_damaged_sweep_runs_file_is_refused_naming_its_column_and_row_group(tmp_path, gain_study):
    import pyarrow.parquet as pq
    from orchestrate.sweep.runner import read_rows_of, run_sweep
    folder, study = gain_study("three", 'stop_time = 1.0\nstep_size = 0.5\n[parameters]\n'
                                        '"a.k" = { values = [1.0, 2.0, 3.0] }\n')
    runs = run_sweep(folder, study, workers=1, output=tmp_path / "sweep")
    metadata = pq.read_metadata(runs)
    _, end = chunk_span(metadata.row_group(0).column(metadata.schema.names.index("time_reached")))
    data = bytearray(runs.read_bytes())
    data[end - 1] ^= 0x01  # a byte of the values of its last page
    runs.write_bytes(bytes(data))
    with pytest.raises(OrchestrateError) as refusal:
        read_rows_of(runs)
    assert str(refusal.value).startswith(f"{runs}: damaged: column 'time_reached' of row group 1 (of 1) "
                                         "does not read back: ")


@pytest.mark.parametrize("format_name", ["csv", "parquet"])
def test_a_file_holding_other_rows_than_its_sidecar_records_is_refused(written, tmp_path, capsys, format_name):
    """The last check, behind the CRCs: the rows read against the rows recorded (here the
    record says one row more than the run wrote)."""
    import json
    if format_name == "parquet":
        pytest.importorskip("pyarrow")
    folder = tmp_path / "recount"
    shutil.copytree(written[format_name].parent, folder)
    path, sidecar = folder / written[format_name].name, folder / "results.json"
    described = json.loads(sidecar.read_text())
    described["results_file"]["rows"] += 1
    sidecar.write_text(json.dumps(described))
    assert refused_by_plot(capsys, path) == (f"orchestrate: error: {path}: damaged: it holds {ROWS} rows where "
                                             f"results.json records {ROWS + 1}")
