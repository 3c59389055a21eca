"""Names that would corrupt the output format (docs/guarantees.md): a component named with a
comma, a line break, a quote or a carriage return is written quoted (RFC 4180), so the
header reads back to the same columns, in our reader and in others; a name is never
resolved to another column than the one it names."""

import csv
import json
from types import SimpleNamespace

import numpy as np
import pytest

from conftest import GAIN, write_ssd
from orchestrate.cli import main
from orchestrate.errors import OrchestrateError
from orchestrate.master.plan import check_column_names
from orchestrate.results import load_result, read_results

RAMP = [("s", "output", "m")]
# as the SSD holds them (XML character references) and as they are
HOSTILE = {"ramp,1": "ramp,1", "gain&#10;next": "gain\nnext", "say &quot;hi&quot;": 'say "hi"',
           "cr&#13;name": "cr\rname"}


@pytest.fixture
def hostile_system(tmp_path, toy_fmus):
    ramp, gain, say, cr = HOSTILE
    return write_ssd(tmp_path / "names", toy_fmus,
                     {ramp: ("Ramp", RAMP), gain: ("Gain", GAIN), say: ("Gain", GAIN), cr: ("Gain", GAIN)},
                     [(f"{ramp}.s", f"{gain}.u"), (f"{gain}.y", f"{say}.u")], experiment=(0.0, 2.0, 0.5))


def expected_columns():
    ramp, gain, say, cr = HOSTILE.values()
    # the connected inputs are their sources' columns (recorded once)
    return ["time", f"{ramp}.s", f"{gain}.y", f"{say}.y", f"{cr}.u", f"{cr}.y"]


@pytest.mark.parametrize("result_format", ["csv", "parquet"])
def test_a_name_with_a_comma_or_a_line_break_reads_back_as_the_same_columns(capsys, tmp_path, hostile_system,
                                                                          result_format):
    if result_format == "parquet":
        pytest.importorskip("pyarrow")
    output = tmp_path / "out"
    code = main(["run", str(hostile_system), "--no-plot", "--output", str(output), "--format", result_format])
    assert code == 0, capsys.readouterr().err
    columns, data = read_results(output / f"results.{result_format}")
    assert columns == expected_columns()
    ramp, gain, say, _ = HOSTILE.values()
    time = data[:, 0]
    # ramp s = t, each gain doubles its input: every column is where its name says
    assert np.array_equal(data[:, columns.index(f"{ramp}.s")], time)
    assert np.array_equal(data[:, columns.index(f"{gain}.y")], 2 * time)
    assert np.array_equal(data[:, columns.index(f"{say}.y")], 4 * time)
    sidecar = json.loads((output / "results.json").read_text())
    assert sidecar["status"] == "ok" and sorted(sidecar["units"]) == sorted(expected_columns()[1:])


def test_the_csv_header_is_standard_csv_for_other_readers(capsys, tmp_path, hostile_system):
    output = tmp_path / "out"
    assert main(["run", str(hostile_system), "--no-plot", "--output", str(output)]) == 0, capsys.readouterr().err
    with open(output / "results.csv", newline="", encoding="utf-8") as file:
        rows = list(csv.reader(file))
    assert rows[0] == expected_columns() and all(len(row) == len(rows[0]) for row in rows[1:])
    pandas = pytest.importorskip("pandas")
    frame = pandas.read_csv(output / "results.csv")
    assert list(frame.columns) == expected_columns() and len(frame) == 5


def test_plot_draws_the_named_column_and_never_falls_back_to_another(capsys, tmp_path, toy_fmus):
    # a component whose name holds a dot: "b.a.y" is component "b.a"'s y, never component "a"'s
    folder = write_ssd(tmp_path / "dotted", toy_fmus, {"b.a": ("Ramp", RAMP), "a": ("Gain", GAIN)}, [],
                       experiment=(0.0, 2.0, 0.5))
    output = tmp_path / "out"
    assert main(["run", str(folder), "--no-plot", "--output", str(output)]) == 0, capsys.readouterr().err
    result = load_result(output / "results.csv")
    assert result.columns == ["time", "b.a.s", "a.u", "a.y"]
    assert result.resolve("s") == "b.a.s" and result.resolve("b.a.s") == "b.a.s"
    assert result.outputs().keys() == {"s", "y"}
    for wrong in ("c.b.a.s", "a.s", "b.s"):  # no such component.variable: no other column instead
        with pytest.raises(OrchestrateError, match=f"results have no variable '{wrong}'"):
            result.resolve(wrong)
    code = main(["plot", str(output / "results.csv"), "a.s"])
    err = capsys.readouterr().err
    assert code == 1 and "results have no variable 'a.s'" in err
    assert main(["plot", str(output / "results.csv"), "b.a.s"]) == 0
    assert (output / "results_b-a-s.png").read_bytes()[:4] == b"\x89PNG"


def test_a_header_that_does_not_fit_its_rows_is_refused(tmp_path):
    broken = tmp_path / "results.csv"
    broken.write_text("time,a,b.y,c.y\n0.0,1.0,2.0\n")  # "a,b" and "c" in a header left unquoted
    with pytest.raises(OrchestrateError, match="the header names 4 columns but the rows have 3 values"):
        read_results(broken)
    twice = tmp_path / "twice.csv"
    twice.write_text("time,a.y,a.y\n0.0,1.0,2.0\n")
    with pytest.raises(OrchestrateError, match="the header names 'a.y' more than once"):
        read_results(twice)


def test_two_components_that_would_give_one_column_name_are_refused():
    variable = SimpleNamespace
    components = {"a": SimpleNamespace(recorded=[variable(name="b.x")]),
                  "a.b": SimpleNamespace(recorded=[variable(name="x")])}
    with pytest.raises(OrchestrateError, match="two columns 'a.b.x': component 'a' and component 'a.b'"):
        check_column_names(components)
