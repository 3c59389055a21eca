"""String values in ``orchestrate run``: a text an FMU must not give (a null pointer, bytes
that are not UTF-8) stops the run with a one-line error naming the FMU, the variable and the
time, the rows before it kept, alike in both loops; results of texts in memory and on disk;
texts through an algebraic loop; the results files' String columns read back exactly.

The FMU is the test FMU Texts (tests/fmus/c): its text at t is its prefix and t in periods
of 0.1 s; from t = bad_from on it gives bytes that are not UTF-8 (bad_kind 1) or a null
pointer (bad_kind 2); it overwrites and frees what fmi2GetString handed out at its next call,
so a master that kept a pointer instead of copying would read '#'s.
"""

import ctypes

import numpy as np
import pytest

from orchestrate import api, load_result
from orchestrate.cli import main as orchestrate
from orchestrate.errors import OrchestrateError
from orchestrate.master import kernel, simulate
from orchestrate.results import MemoryWriter, file_writer, read_results
from orchestrate.results.files import read_typed_results
from orchestrate.results.parquet import StreamingParquetFile

LOOPS = ["python", "compiled"] if kernel.available() else ["python"]
#: texts a results file must keep as they are: empty, quotes, separators, line breaks of
#: every kind, letters beyond ASCII and beyond the BMP, leading and trailing blanks
HOSTILE_TEXTS = ["", '"', '""', ",", "a,b", "line 1\nline 2", "cr\rlf\r\n", " padded ", "Ω über 𝄞", "1.5",
                 "true", "-3"]


def pack(tmp_path, name, components, connections=(), parameters=(), stop_time=1.0):
    ssp = tmp_path / f"{name}.ssp"
    arguments = ["pack", str(ssp), "--stop-time", str(stop_time), "--step-size", "0.1"]
    for element, fmu in components.items():
        arguments += ["--component", f"{element}={fmu}"]
    for start, end in connections:
        arguments += ["--connect", f"{start}={end}"]
    for parameter in parameters:
        arguments += ["--parameter", f"base:{parameter}"]
    assert orchestrate(arguments) == 0
    return ssp


@pytest.mark.parametrize("bad_kind, problem", [
    (1, "fmi2GetString gave 'text' = b'\\xff tick', which is not UTF-8 text (FMI strings are UTF-8) at t = 0.4 s"),
    (2, "fmi2GetString gave 'text' = a null pointer, not a string at t = 0.4 s"),
])
def test_a_text_that_is_not_utf8_or_no_string_stops_the_run_naming_it_with_the_rows_before_kept(
        tmp_path, texts_fmu, monkeypatch, bad_kind, problem):
    ssp = pack(tmp_path, f"bad{bad_kind}", {"src": texts_fmu, "dst": texts_fmu}, [("src.text", "dst.text_in")],
               ["src.bad_from=0.35", f"src.bad_kind={bad_kind}"])
    files = []
    for loop in LOOPS:
        monkeypatch.setenv("ORCHESTRATE_LOOP", loop)
        run = api.run(ssp, output=tmp_path / loop)
        assert run.status == "diverged" and run.error == f"FMU 'src': {problem}"
        assert run.time_reached == pytest.approx(0.4) and len(run.result.time) == 4  # t = 0 .. 0.3 s
        assert list(run.result["src.text"]) == [f"tick {k}" for k in range(4)]
        files.append(run.results_file)
    assert files[0].read_bytes() == files[-1].read_bytes()


def test_a_run_keeps_its_texts_in_memory_by_name_and_on_disk_alike(tmp_path, texts_fmu):
    ssp = pack(tmp_path, "pair", {"src": texts_fmu, "dst": texts_fmu}, [("src.text", "dst.text_in")],
               ["src.prefix= n = "])
    run = api.run(ssp, output=tmp_path / "out")
    result = run.result
    expected = [f" n = {k}" for k in range(11)]  # the blanks kept as given
    assert result.types["dst.echo"] == "String" and result.types["dst.length"] == "Integer"
    assert list(result["dst.echo"]) == expected and result["dst.echo"].dtype == object
    assert np.isnan(result.data[:, result.columns.index("dst.echo")]).all()  # no number there
    assert result["dst.length"].tolist() == [len(text) for text in expected]
    loaded = load_result(run.results_file)
    assert loaded.types == result.types and list(loaded["dst.echo"]) == expected
    assert np.array_equal(loaded.data, result.data, equal_nan=True)


def test_a_memory_writer_that_keeps_some_columns_keeps_their_texts(tmp_path, texts_fmu):
    ssp = pack(tmp_path, "keep", {"src": texts_fmu})
    with api.planned(ssp) as plan:
        memory = MemoryWriter(keep=["src.text"])
        simulate(plan, memory)
        memory.close()
    assert memory.names == ["time", "src.text"]
    assert list(memory.texts()["src.text"]) == [f"tick {k}" for k in range(11)]
    assert list(memory.table()["src.text"]) == list(memory.texts()["src.text"])


def test_an_algebraic_loop_through_texts_settles_when_the_text_stops_changing(tmp_path, texts_fmu):
    """echo = text_in fed straight back: a loop of one String connection, solved by fixed-point
    iteration in the Python loop (the compiled one does not iterate); the text it settles on
    is text_in's start, the empty string."""
    ssp = pack(tmp_path, "loop", {"t": texts_fmu}, [("t.echo", "t.text_in")])
    with pytest.raises(OrchestrateError, match="algebraic loop: t.echo -> t.text_in -> t.echo"):
        api.run(ssp)
    run = api.run(ssp, iterate_loops=True)
    assert run.status == "ok" and set(run.result["t.echo"]) == {""} and set(run.result["t.length"]) == {0}


@pytest.mark.parametrize("format_name", ["csv", "parquet"])
def test_results_files_keep_every_text_exactly_with_the_numbers_beside_it(tmp_path, format_name):
    """A String column between numbers, written and read back: texts that look like numbers or
    Booleans stay texts, separators and line breaks stay inside their cell."""
    if format_name == "parquet":
        pytest.importorskip("pyarrow")
    path = tmp_path / f"results.{format_name}"
    writer = file_writer(path, format_name)
    numbers, texts, flags = (ctypes.c_double * 1)(), (ctypes.c_char_p * 1)(), (ctypes.c_int * 1)()
    writer.start(["x", "s", "b"], [numbers, texts, flags], ["Real", "String", "Boolean"])
    for k, text in enumerate(HOSTILE_TEXTS):
        numbers[0], texts[0], flags[0] = k / 3, text.encode("utf-8"), k % 2
        writer.append(0.1 * k)
    writer.close()
    columns, data, types, read_texts = read_typed_results(path)
    assert columns == ["time", "x", "s", "b"] and types == {"s": "String", "b": "Boolean"}
    assert list(read_texts["s"]) == HOSTILE_TEXTS
    assert data[:, 1].tolist() == [k / 3 for k in range(len(HOSTILE_TEXTS))]
    assert data[:, 3].tolist() == [k % 2 for k in range(len(HOSTILE_TEXTS))]
    assert np.isnan(data[:, 2]).all()


def test_a_quoted_cell_in_a_column_of_numbers_is_refused_naming_the_record_and_column(tmp_path):
    path = tmp_path / "results.csv"
    path.write_text('time,s\n0.0,"a"\n"0.1","b"\n', encoding="utf-8")
    with pytest.raises(OrchestrateError, match="record 3, column 'time': a text in a column of numbers"):
        read_results(path)
    path.write_text('time,s\n0.0,"a\n', encoding="utf-8")  # a quote never closed
    with pytest.raises(OrchestrateError, match="not a results table"):
        read_results(path)


def test_a_parquet_file_of_texts_cut_short_is_read_up_to_its_last_whole_group(capsys, tmp_path):
    pytest.importorskip("pyarrow")
    path = tmp_path / "results.parquet"
    strings = ["first", "zweite Zeile\n", "", "🚀"]
    parquet = StreamingParquetFile(path, ["time", "s"], ["Real", "String"])
    block = np.column_stack([np.arange(8.0), np.arange(8) % 4])
    parquet.write_group(block[:5], strings)
    parquet.write_group(block[5:], strings)
    size = path.stat().st_size
    parquet._file.close()
    with open(path, "r+b") as torn:  # a third group cut short: part of its bytes, no footer
        torn.seek(size)
        torn.write(b"\x15\x00" * 50)
    columns, data, types, texts = read_typed_results(path)
    assert types == {"s": "String"} and list(texts["s"]) == [strings[k % 4] for k in range(8)]
    assert data[:, 0].tolist() == list(range(8)) and "was cut short" in capsys.readouterr().err
