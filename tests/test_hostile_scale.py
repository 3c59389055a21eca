"""Inputs of a size or shape nobody planned for: a results table of very many columns, a
sidecar that is not what a run writes, an FMU with very many variables. Each gets a
one-line answer of bounded length (never every name on one line, never a traceback), and
``plot`` gives each column its own default file. (How long the work takes at 10^6 columns
and 10^5 variables: ``benchmarks/wide_inputs.py``.)"""

import json
import sys
import zipfile

import pytest

from conftest import TESTS, run_cli
from orchestrate.check import check_fmu
from orchestrate.results.table import LISTED_NAMES


def header_only_csv(path, columns):
    path.write_text("time," + ",".join(columns) + "\n", encoding="utf-8")
    return path


def one_error_line(code, err, *fragments):
    assert code == 1 and err.startswith("orchestrate: error: ") and err.count("\n") == 1, err
    for fragment in fragments:
        assert fragment in err, err


def test_a_missing_name_among_many_columns_lists_a_few(capsys, tmp_path):
    wide = header_only_csv(tmp_path / "wide.csv", [f"c{i}.v{i}" for i in range(5000)])
    code, _, err = run_cli(capsys, "plot", wide, "nothing")
    one_error_line(code, err, "no variable 'nothing'", f"and {5000 - LISTED_NAMES} more")
    assert len(err) < 1000
    code, out, err = run_cli(capsys, "plot", wide, "v4999")  # a bare name: the one column that has it
    assert code == 0 and out.strip().endswith("wide_v4999.png"), err


def test_an_ambiguous_bare_name_lists_a_few_candidates(capsys, tmp_path):
    wide = header_only_csv(tmp_path / "wide.csv", [f"c{i}.v" for i in range(1000)])
    code, _, err = run_cli(capsys, "plot", wide, "v")
    one_error_line(code, err, "'v' is ambiguous: c0.v, c1.v", f"and {1000 - LISTED_NAMES} more")


def test_a_header_naming_many_columns_twice_lists_a_few(capsys, tmp_path):
    wide = header_only_csv(tmp_path / "twice.csv", [f"c{i}.v" for i in range(1000)] * 2)
    code, _, err = run_cli(capsys, "plot", wide, "c0.v")
    one_error_line(code, err, "more than once", f"and {1000 - LISTED_NAMES} more")


def test_columns_that_differ_only_in_unsafe_characters_get_their_own_files(capsys, tmp_path):
    names = ["m.a|b", "m.a\\b", "m.a-b", "m.a.b", "m.a b"]
    table = header_only_csv(tmp_path / "meta.csv", names)
    written = []
    for name in names:
        code, out, err = run_cli(capsys, "plot", table, name)
        assert code == 0, err
        written.append(out.strip())
    assert len(set(written)) == len(names), written
    assert written[3].endswith("meta_m-a-b.png")  # an ordinary name keeps its plain file name


@pytest.mark.parametrize("sidecar, message", [
    ([1, 2], "a JSON list, expected an object"),
    ({"units": ["m"]}, "'units' must map names to texts, not be a JSON list"),
    ({"models": {"m": 3}}, "'models' must map names to texts"),
    ("[" * 100000 + "]" * 100000, "nested too deeply to read"),
], ids=["a list", "units a list", "a model not a text", "nested 10^5 deep"])
def test_a_sidecar_of_another_shape_is_one_line(capsys, tmp_path, sidecar, message):
    table = header_only_csv(tmp_path / "results.csv", ["m.x"])
    (tmp_path / "results.json").write_text(sidecar if isinstance(sidecar, str) else json.dumps(sidecar))
    code, _, err = run_cli(capsys, "plot", table, "m.x")
    one_error_line(code, err, str(tmp_path / "results.json"), "not a results sidecar", message)


def test_an_fmu_that_keeps_none_of_many_start_values_is_told_in_a_bounded_line(tmp_path):
    """Gain3 with 2000 more parameters its binary does not know: each read is refused."""
    sys.path.insert(0, str(TESTS / "fmus" / "c"))
    from c_fmus import build_c_fmu
    gain = build_c_fmu("Gain3", tmp_path / "gain")
    with zipfile.ZipFile(gain) as original:
        files = {name: original.read(name) for name in original.namelist()}
    extra = "".join(f'<Float64 name="p{i}" valueReference="{100 + i}" causality="parameter" '
                    f'variability="fixed" start="1"/>' for i in range(2000))
    files["modelDescription.xml"] = files["modelDescription.xml"].replace(
        b"</ModelVariables>", extra.encode() + b"</ModelVariables>")
    wide = tmp_path / "Wide.fmu"
    with zipfile.ZipFile(wide, "w") as archive:
        for name, data in files.items():
            archive.writestr(name, data)
    report = check_fmu(wide, 120, only=["start values kept"])
    (check,) = [c for c in report["checks"] if c["name"] == "start values kept"]
    assert check["status"] == "fail" and check["detail"].startswith(
        "in initialization mode, nothing set: 'p0' (value reference 100): fmi3GetFloat64 returned status error")
    assert check["detail"].endswith("; and 1992 more") and len(check["detail"]) < 2000, check["detail"][-300:]
