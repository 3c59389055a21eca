"""The compiled CSV formatter (orchestrate/results/csv_format.c): every double written as
CPython's repr writes it (David Gay's shortest round-trip dtoa, our independent truth), so a
file reads back bit for bit and is the same text as a file written with repr."""

import ctypes
import subprocess

import numpy as np
import pytest

from orchestrate import compiled
from orchestrate.results import CsvWriter, csv_format


def as_repr(values, columns):
    return "".join(",".join(map(repr, row)) + "\n" for row in values.reshape(-1, columns).tolist())


def edge_values():
    powers = np.array([2.0 ** k for k in range(-1074, 1024)])
    tiny = np.array([5e-324, 1e-323, 2.2250738585072014e-308, 2.225073858507201e-308,
                     4.9406564584124654e-324, 1.7976931348623157e308])
    decimals = np.array([0.1, 0.2, 0.3, 1.0, 2.0, 600.0, 0.01, 1e-4, 1e-5, 9.999999999999999e-5,
                         1e16, 9999999999999998.0, 1e22, 1e23, 9007199254740993.0, 1e20, 1e21,
                         123456789012345680.0, 5e-5, 0.5, 0.25, 1.5e300, 3.0e-300])
    every = np.concatenate([powers, np.nextafter(powers, np.inf), np.nextafter(powers, 0.0), tiny, decimals])
    return np.concatenate([every, -every, [0.0, -0.0]])


@pytest.fixture(scope="module")
def formatter():
    if csv_format.library() is None:
        pytest.skip(f"no compiled formatter: {csv_format.unavailable_reason()}")
    return csv_format.library()


@pytest.mark.slow
def test_every_double_is_written_as_repr_writes_it(formatter):
    rng = np.random.default_rng(20261214)
    bits = rng.integers(0, 2 ** 64 - 1, 400_000, dtype=np.uint64, endpoint=True)
    values = np.concatenate([bits.view(np.float64), edge_values(),
                             rng.integers(1, 10 ** 6, 50_000) * 10.0 ** rng.integers(-30, 30, 50_000),
                             np.arange(60001) * 0.01, rng.standard_normal(50_000)])
    values = values[np.isfinite(values)]
    values = values[:len(values) - len(values) % 7].reshape(-1, 7)
    assert csv_format.format_rows(values).decode("ascii") == as_repr(values, 7)


def test_non_finite_values_are_written_as_repr_writes_them(formatter):
    values = np.array([[np.nan, np.inf, -np.inf, -np.nan]])
    assert csv_format.format_rows(values) == b"nan,inf,-inf,nan\n"


def test_the_text_reads_back_as_the_same_doubles_bit_for_bit(formatter):
    rng = np.random.default_rng(7)
    values = rng.integers(0, 2 ** 63, (2000, 5), dtype=np.uint64).view(np.float64)
    values = np.where(np.isfinite(values), values, 1.0)
    lines = csv_format.format_rows(values).decode("ascii").splitlines()
    back = np.array([[float(text) for text in line.split(",")] for line in lines])
    assert back.view(np.uint64).tolist() == values.view(np.uint64).tolist()


def test_a_value_the_compiled_code_cannot_certify_is_written_by_repr(formatter):
    """1e20 scales to an exact integer through an inexact multiplier: the C code stops before
    it (done = 1), and format_rows has repr write it, in its place, with its separator."""
    values = np.array([0.5, 1e20, 0.25, 3.0])
    out = ctypes.create_string_buffer(csv_format.CHARACTERS_PER_VALUE * 4)
    done = ctypes.c_longlong()
    written = formatter.csv_format_values(values.ctypes.data, 4, 2, 0, out, ctypes.byref(done))
    assert (done.value, out.raw[:written]) == (1, b"0.5,")
    assert csv_format.format_rows(values.reshape(2, 2)) == b"0.5,1e+20\n0.25,3.0\n"


def test_without_a_c_compiler_repr_writes_the_same_text(monkeypatch):
    values = edge_values()[:4200].reshape(-1, 3)
    monkeypatch.setattr(csv_format.LIBRARY, "_loaded", None)  # restored after the test
    monkeypatch.setattr(csv_format.LIBRARY, "_unavailable", None)
    monkeypatch.setattr(compiled, "compiler", lambda: None)
    assert csv_format.library() is None and "no C compiler" in csv_format.unavailable_reason()
    assert csv_format.format_rows(values).decode("ascii") == as_repr(values, 3)


def test_the_csv_writer_streams_rows_that_read_back_exactly(tmp_path, formatter):
    rng = np.random.default_rng(3)
    rows = np.column_stack([np.arange(2500) * 0.01, rng.standard_normal((2500, 3)) * 1e-7])
    arrays = [(ctypes.c_double * 3)()]
    writer = CsvWriter(tmp_path / "results.csv")
    writer.start(["a.x", "a.y", "b.z"], arrays)
    writer.append_rows(rows)
    writer.close()
    text = (tmp_path / "results.csv").read_text(encoding="utf-8")
    assert text == "time,a.x,a.y,b.z\n" + as_repr(rows, 4)
    back = np.loadtxt(tmp_path / "results.csv", delimiter=",", skiprows=1)
    assert back.view(np.uint64).tolist() == rows.view(np.uint64).tolist()


def test_the_formatter_compiles_without_a_warning(tmp_path):
    cc = compiled.compiler()
    if cc is None:
        pytest.skip("no C compiler")
    result = subprocess.run([cc, *csv_format.FLAGS, str(csv_format.SOURCE), "-o", str(tmp_path / "f.so")],
                            capture_output=True, text=True)
    assert result.returncode == 0 and result.stderr == ""
