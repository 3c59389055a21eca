"""The Modelica Association's Reference FMUs (v0.0.39, FMI 2.0 and 3.0, ../shared/reference-fmus):
FMUs this project did not write, the standard's own examples.

- ``orchestrate check`` on every one gives exactly the verdicts the standard backs: no FAIL
  but Feedthrough 2.0's two modelDescription findings (its Outputs entry has dependencies and
  dependenciesKind of different lengths, FMI 2.0.3 §2.2.8, and declares dependencies on
  parameters, which an output at a communication point may not have) and Stair's reset
  (its sources' reset() leaves the terminateSimulation flag of the first run set, so after
  fmi2Reset / fmi3Reset the FMU asks to terminate at once, where after instantiation it runs
  to 9 s: FMI 2.0.3 §2.1.6 requires the state after instantiation). Feedthrough's NaN
  accepted is a warning, and so is Feedthrough's and Resource's 'time' that lags the
  communication point; Stair's terminate request at 9 s ends each run cleanly; Clocks
  (scheduled execution only) is checked statically, its clocks needing no start.
- ``orchestrate pack`` + ``orchestrate run`` of a chain of Reference FMUs through Real,
  Integer, Boolean, Enumeration and String connections, FMI 2.0 into FMI 3.0, against values
  the FMUs' own documentation gives (Dahlquist's Euler solution, Stair's counter, the text
  of the test FMU Texts, which Feedthrough passes on), in every coupling scheme, the
  compiled loop equal to the Python loop byte for byte; the results read back with their
  types from CSV and Parquet.
- each co-simulation FMU with a closed form or documented output, run alone.
"""

import csv
import shutil
import zipfile

import numpy as np
import pytest

from orchestrate import paths
from orchestrate.check import behaviour_check_names, check_fmu, format_report
from orchestrate.check.static import RULES
from orchestrate.cli import main as orchestrate
from orchestrate.master import kernel
from orchestrate.results.files import read_typed_results

CORPUS = paths.reference_fmus_dir()
pytestmark = pytest.mark.skipif(not CORPUS.is_dir(), reason=f"no Reference FMUs corpus at {CORPUS} (set {paths.REFERENCE_FMUS_VARIABLE})")
TIME_LIMIT = 120.0

#: (FMI major version, model) of every FMU of the corpus
CORPUS_FMUS = [(2, name) for name in ("BouncingBall", "Dahlquist", "Feedthrough", "Resource", "Stair",
                                      "VanDerPol")] + \
              [(3, name) for name in ("BouncingBall", "Clocks", "Dahlquist", "Feedthrough", "Resource",
                                      "Stair", "StateSpace", "VanDerPol")]
STATIC = ["XSD", "fmpy validate_fmu", *RULES]
#: No inputs: nothing to feed NaN to, no dependency to perturb.
NO_INPUTS = {"NaN inputs": "skip", "dependencies": "skip"}
#: No event indicators: no state event to check (all but BouncingBall).
NO_INDICATORS = {"ME state events": "skip"}
#: No continuous states: no Model Exchange state or derivative to check (nor event indicators).
NO_STATES = {"ME continuous states": "skip", "ME derivatives": "skip", **NO_INDICATORS}
#: Every verdict that is not "pass", per FMU; the reasons are the module's docstring.
NOT_PASSING = {
    (2, "BouncingBall"): NO_INPUTS,
    (2, "Dahlquist"): {**NO_INPUTS, **NO_INDICATORS},
    (2, "Feedthrough"): {"fmpy validate_fmu": "fail", "Outputs": "fail", "NaN inputs": "warn",
                         "readable variables": "warn", **NO_STATES},
    (2, "Resource"): {**NO_INPUTS, **NO_STATES, "start values kept": "skip", "readable variables": "warn"},
    (2, "Stair"): {**NO_INPUTS, **NO_STATES, "reset": "fail"},
    (2, "VanDerPol"): {**NO_INPUTS, **NO_INDICATORS},
    (3, "BouncingBall"): NO_INPUTS,
    (3, "Clocks"): {"co-simulation": "skip"},
    (3, "Dahlquist"): {**NO_INPUTS, **NO_INDICATORS},
    (3, "Feedthrough"): {"NaN inputs": "warn", "readable variables": "warn", **NO_STATES},
    (3, "Resource"): {**NO_INPUTS, **NO_STATES, "start values kept": "skip", "readable variables": "warn"},
    (3, "Stair"): {**NO_INPUTS, **NO_STATES, "reset": "fail"},
    (3, "StateSpace"): {**NO_INPUTS, **NO_INDICATORS},
    (3, "VanDerPol"): {**NO_INPUTS, **NO_INDICATORS},
}


def corpus_fmu(version, name):
    return CORPUS / f"fmi{version}" / f"{name}.fmu"


@pytest.fixture(scope="session")
def corpus_reports():
    """{(version, name): report} of ``orchestrate check`` on the whole corpus, once."""
    return {key: check_fmu(corpus_fmu(*key), TIME_LIMIT) for key in CORPUS_FMUS}


def verdicts(report):
    return {check["name"]: check["status"] for check in report["checks"]}


def detail(report, name):
    return next(check["detail"] for check in report["checks"] if check["name"] == name)


@pytest.mark.parametrize("key", CORPUS_FMUS, ids=[f"fmi{v}-{n}" for v, n in CORPUS_FMUS])
def test_check_gives_the_verdicts_the_standard_backs(corpus_reports, key):
    report = corpus_reports[key]
    names = STATIC + (["co-simulation"] if key == (3, "Clocks") else ["binary exports", *behaviour_check_names()])
    expected = {name: NOT_PASSING[key].get(name, "pass") for name in names}
    assert verdicts(report) == expected, format_report(report)
    # every verdict names its clause, and only FAILs count
    assert all(check["clause"] for check in report["checks"]), format_report(report)
    assert report["failed"] == sum(status == "fail" for status in expected.values())


def test_feedthrough_2_findings_are_the_ones_the_fmi_2_standard_backs(corpus_reports):
    report = corpus_reports[2, "Feedthrough"]
    assert "dependencies and dependenciesKind attributes of the outputs" in detail(report, "fmpy validate_fmu")
    outputs = detail(report, "Outputs")
    assert ("output 'Float64_continuous_output' (line 97) declares a dependency on 'Float64_fixed_parameter', "
            "causality 'parameter'") in outputs
    assert "'Float64_tunable_parameter'" in outputs
    clause = next(c["clause"] for c in report["checks"] if c["name"] == "Outputs")
    assert clause.startswith("FMI 2.0.3 §2.2.8")


@pytest.mark.parametrize("version", [2, 3])
def test_stair_asks_to_terminate_at_9_s_which_ends_each_run_cleanly(corpus_reports, version):
    report = corpus_reports[version, "Stair"]
    for name in ("call sequence", "determinism", "two instances", "variable step size"):
        assert "the FMU asked to terminate in the step from t = 8." in detail(report, name), detail(report, name)
    assert detail(report, "call sequence").startswith("44 steps of 0.2 s")
    # the standard's finding: reset keeps the first run's termination
    assert detail(report, "reset") == (
        f"the run after fmi{version}Reset differs from the first run: the first asked to terminate in the "
        f"step from t = 8.8 s, the one after reset asked to terminate in the step from t = 0 s (a reset FMU "
        f"must be in the state it had after instantiation)")


def test_feedthrough_nan_accepted_is_a_warning_with_no_clause_behind_a_failure(corpus_reports):
    for version in (2, 3):
        check = next(c for c in corpus_reports[version, "Feedthrough"]["checks"] if c["name"] == "NaN inputs")
        assert check["status"] == "warn" and "accepted silently" in check["detail"]
        assert check["clause"].startswith("no clause")


def test_a_time_behind_the_communication_point_is_a_warning(corpus_reports):
    """Feedthrough and Resource step their fixed solver (0.1 s and 1 s) only when a whole
    solver step fits before the communication point, so after the first communication step
    (1/500 of the stop time: they declare no step size) their 'time' is still 0: read, and
    questionable, but no "shall" equates the independent variable to the communication point."""
    for key in ((2, "Feedthrough"), (3, "Feedthrough"), (2, "Resource"), (3, "Resource")):
        message = detail(corpus_reports[key], "readable variables")
        assert message.startswith("the independent variable read 1 time away from the communication point: "
                                  "'time' (value reference 0, independent)"), message
        assert message.endswith("read 0.0, not the current communication point")


def test_clock_variables_need_no_start_value(corpus_reports):
    report = corpus_reports[3, "Clocks"]
    assert verdicts(report)["causality/variability/initial"] == "pass"
    assert "scheduledExecution" in detail(report, "co-simulation")


# ------------------------------------------------------------------------------ a system of Reference FMUs
#: SSP connections of the chain: Dahlquist's x, Stair's counter and the text of the test FMU
#: Texts (tests/fmus/c) into Feedthrough 2.0, its outputs into Feedthrough 3.0 (Float64 and
#: Float32, Int32 and Int64, Boolean, Enumeration, String), whose String output goes back to
#: Texts (text_in, which Texts echoes and measures)
CHAIN = [("dq.x", "a.Float64_continuous_input"), ("st.counter", "a.Int32_input"),
         ("a.Float64_continuous_output", "b.Float64_continuous_input"),
         ("a.Float64_continuous_output", "b.Float32_continuous_input"),
         ("a.Int32_output", "b.Int32_input"), ("a.Int32_output", "b.Int64_input"),
         ("a.Boolean_output", "b.Boolean_input"), ("a.Enumeration_output", "b.Enumeration_input"),
         ("texts.text", "a.String_input"), ("a.String_output", "b.String_input"),
         ("b.String_output", "texts.text_in")]
CHAIN_STEP, CHAIN_STOP = 0.1, 5.0
#: Texts' prefix: a line break, quotes, a comma and letters beyond ASCII, which CSV must quote
#: and Parquet keep as UTF-8. Its text at t is the prefix and t in steps of 0.1 s (Texts.c).
TEXT_PREFIX = 'Zeile 1\n"über", Ω='
#: The chain's String inputs, in the order of ``STRING_DELAYS``
STRING_INPUTS = ("a.String_input", "b.String_input", "texts.text_in")
#: How many points late each of STRING_INPUTS gets the text of Texts, per scheme: default
#: moves the chain delay-free; jacobi sets every input from the outputs before any is set,
#: a point per FMU passed; gauss-seidel steps Texts last (Kahn's order breaks the cycle
#: a -> b -> texts -> a at its first element, a), so a sees the text of the point before.
STRING_DELAYS = {"default": (0, 0, 0), "jacobi": (0, 1, 2), "gauss-seidel": (1, 1, 1)}
#: Dahlquist (FIXED_SOLVER_STEP in its config.h) integrates x' = -k x by forward Euler
#: with this step, k = 1, x(0) = 1: x at t = n h is (1 - k h)^n.
DAHLQUIST_SOLVER_STEP = 0.1


@pytest.fixture(scope="module")
def chain_ssp(tmp_path_factory, texts_fmu):
    """orchestrate pack of the chain, Feedthrough 2.0's Boolean input true and its Enumeration
    input "Option 2" (value 2), Texts' prefix TEXT_PREFIX."""
    folder = tmp_path_factory.mktemp("chain")
    for target, (version, name) in {"Feedthrough2.fmu": (2, "Feedthrough"), "Feedthrough3.fmu": (3, "Feedthrough"),
                                    "Dahlquist.fmu": (2, "Dahlquist"), "Stair.fmu": (2, "Stair")}.items():
        shutil.copy(corpus_fmu(version, name), folder / target)
    shutil.copy(texts_fmu, folder / "Texts.fmu")
    arguments = ["pack", str(folder / "chain.ssp"), "--component", f"dq={folder / 'Dahlquist.fmu'}",
                 "--component", f"st={folder / 'Stair.fmu'}", "--component", f"a={folder / 'Feedthrough2.fmu'}",
                 "--component", f"b={folder / 'Feedthrough3.fmu'}", "--component", f"texts={folder / 'Texts.fmu'}",
                 "--parameter", "base:a.Boolean_input=true", "--parameter", "base:a.Enumeration_input=Option 2",
                 "--parameter", f"base:texts.prefix={TEXT_PREFIX}",
                 "--stop-time", str(CHAIN_STOP), "--step-size", str(CHAIN_STEP)]
    for start, end in CHAIN:
        arguments += ["--connect", f"{start}={end}"]
    assert orchestrate(arguments) == 0
    return folder / "chain.ssp"


def expected_text(time):
    """Texts' text at t (Texts.c: the prefix, then t in periods of 0.1 s)."""
    return f"{TEXT_PREFIX}{round(time / 0.1)}"


def delayed(values, points):
    """``values`` ``points`` communication points late (the first row stands for those before)."""
    return np.concatenate([values[:1].repeat(points), values[:len(values) - points]]) if points else values


def run_chain(chain_ssp, output, algorithm, loop, monkeypatch, format_name="csv"):
    monkeypatch.setenv("ORCHESTRATE_LOOP", loop)
    # every connector recorded: the tests follow each value from its output into each input
    assert orchestrate(["run", str(chain_ssp), "--algorithm", algorithm, "--output", str(output),
                        "--format", format_name, "--no-plot", "--record-all"]) == 0
    return output / f"results.{format_name}"


def test_the_chain_packs_with_named_enumerations_and_string_connectors_and_validates(chain_ssp):
    from lxml import etree
    from orchestrate.ssp.schema import NS, schema
    with zipfile.ZipFile(chain_ssp) as archive:
        tree = etree.fromstring(archive.read("SystemStructure.ssd")).getroottree()
    assert schema("SystemStructureDescription.xsd").validate(tree)
    connectors = tree.findall(f".//{{{NS['ssd']}}}Connector[@name='Enumeration_input']/{{{NS['ssc']}}}Enumeration")
    assert [c.get("name") for c in connectors] == ["Option", "Option"]
    items = tree.findall(f"{{{NS['ssd']}}}Enumerations/{{{NS['ssc']}}}Enumeration[@name='Option']/{{{NS['ssc']}}}Item")
    assert [(i.get("name"), i.get("value")) for i in items] == [("Option 1", "1"), ("Option 2", "2")]
    strings = tree.findall(f".//{{{NS['ssd']}}}Connector/{{{NS['ssc']}}}String/..")
    assert {c.get("name") for c in strings} >= {"String_input", "String_output", "text", "text_in", "echo"}
    connections = {(c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
                   for c in tree.iter(f"{{{NS['ssd']}}}Connection")}
    assert ("a", "String_output", "b", "String_input") in connections


@pytest.mark.parametrize("algorithm", ["default", "jacobi", "gauss-seidel"])
def test_the_chain_runs_in_every_scheme_with_the_compiled_loop_equal_to_the_python_loop(
        chain_ssp, tmp_path, monkeypatch, algorithm):
    loops = ["python", "compiled"] if kernel.available() else ["python"]
    files = [run_chain(chain_ssp, tmp_path / loop, algorithm, loop, monkeypatch) for loop in loops]
    assert files[0].read_bytes() == files[-1].read_bytes()
    columns, data, types, texts = read_typed_results(files[0])
    column = {name: data[:, i] for i, name in enumerate(columns)}
    n = np.arange(len(data))
    assert np.array_equal(column["time"], n * CHAIN_STEP)
    counter = 1 + n // 10  # Stair's counter goes up by one every second
    assert np.array_equal(column["st.counter"], counter)
    assert np.allclose(column["dq.x"], (1 - DAHLQUIST_SOLVER_STEP) ** n, rtol=1e-12, atol=0)
    integers = ("Int", "UInt", "counter", "Enumeration", "length")
    strings = {"a.String_input", "a.String_output", "b.String_input", "b.String_output", "texts.text",
               "texts.text_in", "texts.echo"}
    assert types == {**{name: "Integer" for name in columns[1:] if name.split(".")[1].startswith(integers)},
                     **{name: "Boolean" for name in columns if "Boolean" in name},
                     **{name: "String" for name in strings}}
    # the text moves at every point, as late as the scheme makes it; each output is its
    # FMU's input of the point (Feedthrough's String_output, Texts' echo and byte length)
    text = np.array([expected_text(t) for t in column["time"]], dtype=object)
    assert list(texts["texts.text"]) == list(text)
    for name, delay in zip(STRING_INPUTS, STRING_DELAYS[algorithm]):
        assert list(texts[name]) == list(delayed(text, delay)), name
    assert list(texts["a.String_output"]) == list(texts["a.String_input"])
    assert list(texts["b.String_output"]) == list(texts["b.String_input"])
    assert list(texts["texts.echo"]) == list(texts["texts.text_in"])
    assert column["texts.length"].tolist() == [len(t.encode("utf-8")) for t in texts["texts.text_in"]]
    # Dahlquist and Stair feed no input, so Feedthrough 2.0 gets their values of the point in
    # every scheme. Feedthrough 3.0 gets Feedthrough 2.0's outputs of the point (default:
    # delay-free; gauss-seidel: it steps after Feedthrough 2.0, the row recorded before the
    # FMUs step), or the outputs as they were before the point's inputs were set (jacobi: one
    # point late; the first row from the initial moves).
    def late(values):
        return np.concatenate([values[:1], values[:-1]]) if algorithm == "jacobi" else values
    assert np.array_equal(column["a.Int32_output"], counter)
    assert np.array_equal(column["a.Float64_continuous_output"], column["dq.x"])
    for name in ("b.Int32_input", "b.Int32_output", "b.Int64_output"):
        assert np.array_equal(column[name], late(counter)), name
    x = late(column["dq.x"])
    assert np.array_equal(column["b.Float64_continuous_output"], x)
    assert np.array_equal(column["b.Float32_continuous_output"], x.astype(np.float32).astype(np.float64))
    assert set(column["b.Boolean_output"]) == {1.0} and set(column["a.Boolean_output"]) == {1.0}
    assert set(column["b.Enumeration_output"]) == {2.0}


def test_the_chain_moves_its_text_delay_free_in_the_adaptive_scheme(chain_ssp, tmp_path, monkeypatch):
    """Adaptive is the default scheme with a step it chooses: every String input gets the text
    of the accepted point, Texts' text of that time (texts have no error to estimate)."""
    results = run_chain(chain_ssp, tmp_path / "adaptive", "adaptive", "auto", monkeypatch)
    columns, data, types, texts = read_typed_results(results)
    time = data[:, columns.index("time")]
    assert len(time) < round(CHAIN_STOP / CHAIN_STEP) + 1 and time[-1] == CHAIN_STOP  # steps grew
    text = [expected_text(t) for t in time]
    for name in (*STRING_INPUTS, "texts.text", "a.String_output", "b.String_output", "texts.echo"):
        assert list(texts[name]) == text, name
    assert np.array_equal(data[:, columns.index("st.counter")], 1 + np.floor(time + 1e-9))


def test_the_chain_results_keep_their_types_in_parquet_and_csv(chain_ssp, tmp_path, monkeypatch):
    pyarrow = pytest.importorskip("pyarrow.parquet")
    parquet = run_chain(chain_ssp, tmp_path / "parquet", "default", "auto", monkeypatch, "parquet")
    table = pyarrow.read_table(parquet)
    schema = table.schema
    assert str(schema.field("st.counter").type) == "int64"
    assert str(schema.field("b.UInt64_output").type) == "int64"
    assert str(schema.field("b.Boolean_output").type) == "bool"
    assert str(schema.field("dq.x").type) == "double"
    assert str(schema.field("b.String_output").type) == "string"  # BYTE_ARRAY annotated UTF8
    assert table["b.String_output"].to_pylist()[:2] == [expected_text(0.0), expected_text(CHAIN_STEP)]
    results_csv = run_chain(chain_ssp, tmp_path / "csv", "default", "auto", monkeypatch)
    # Python's csv module, RFC 4180: a String cell in quotes, its quotes doubled, its line
    # break inside them; numbers and true / false never quoted
    with open(results_csv, encoding="utf-8", newline="") as file:
        header, first = list(csv.reader(file))[:2]
    cells = dict(zip(header, first))
    assert (cells["st.counter"], cells["b.Boolean_output"], cells["b.Enumeration_output"], cells["dq.x"],
            cells["b.String_output"]) == ("1", "true", "2", "1.0", expected_text(0.0))
    text = results_csv.read_text(encoding="utf-8")
    assert ',"' + expected_text(0.0).replace('"', '""') + '",' in text and ',"1",' not in text
    csv_file = results_csv
    from_parquet, from_csv = read_typed_results(parquet), read_typed_results(csv_file)
    assert from_parquet[0] == from_csv[0] and from_parquet[2] == from_csv[2]
    assert np.array_equal(from_parquet[1], from_csv[1], equal_nan=True)  # a String column is NaN there
    assert {name: list(values) for name, values in from_parquet[3].items()} == \
        {name: list(values) for name, values in from_csv[3].items()}
    assert len(from_csv[3]) == 7 and np.isnan(from_csv[1][:, from_csv[0].index("texts.text")]).all()


# ------------------------------------------------------------------------------ FMUs alone
def run_alone(tmp_path, version, name, stop_time, step_size):
    """pack one corpus FMU as a system of its own and run it: {column: values}, types."""
    ssp = tmp_path / f"{name}.ssp"
    assert orchestrate(["pack", str(ssp), "--component", f"m={corpus_fmu(version, name)}",
                        "--stop-time", str(stop_time), "--step-size", str(step_size)]) == 0
    assert orchestrate(["run", str(ssp), "--output", str(tmp_path / "out"), "--no-plot"]) == 0
    columns, data, types, _ = read_typed_results(tmp_path / "out" / "results.csv")
    return {column: data[:, i] for i, column in enumerate(columns)}, types


@pytest.mark.parametrize("version", [2, 3])
def test_dahlquist_alone_is_its_euler_solution_of_the_exponential(tmp_path, version):
    column, _ = run_alone(tmp_path, version, "Dahlquist", 10.0, 0.1)
    n = np.arange(len(column["time"]))
    assert np.allclose(column["m.x"], (1 - DAHLQUIST_SOLVER_STEP) ** n, rtol=1e-12, atol=0)
    # and so within Euler's global error (at most max over t of t e^-t h / 2 < 0.02) of e^-t
    assert np.max(np.abs(column["m.x"] - np.exp(-column["time"]))) < 0.02


#: BouncingBall's documented model (its sources' config.h and model.c): h(0) = 1 m,
#: v(0) = 0, g = -9.81 m/s^2, e = 0.7, forward Euler with a fixed 1 ms step, and at the
#: first step that ends with h <= 0 while falling, v becomes -e v and h 0.
BALL_SOLVER_STEP, BALL_G, BALL_E = 1e-3, -9.81, 0.7


def euler_bounce_steps(count, h0=1.0):
    """The solver steps (integers) at which the ball bounces: in a flight from h0 with speed
    v0, Euler (h and v updated together) gives h_n = h0 + n dt v0 + g dt^2 n (n - 1) / 2
    after n steps, so a flight ends at the first n with h_n <= 0."""
    dt, steps, v0, h = BALL_SOLVER_STEP, [], 0.0, h0
    while len(steps) < count:
        n = 1
        while h + n * dt * v0 + BALL_G * dt ** 2 * n * (n - 1) / 2 > 0:
            n += 1
        steps.append((steps[-1] if steps else 0) + n)
        v0, h = -BALL_E * (v0 + n * BALL_G * dt), 0.0
    return steps


@pytest.mark.parametrize("version", [2, 3])
def test_bouncing_ball_bounces_when_its_documented_model_says(tmp_path, version):
    """Each bounce shows as v turning from negative to positive between two communication
    points 0.01 s apart: the first point at or after the bounce of the documented model. (Its
    Euler steps put the bounces 1.5, 5.3, 10.9 and 17.1 ms after those of the continuous
    closed form, sqrt(2 h / |g|) then flights of 2 v / |g| with v times e at each impact.)"""
    column, _ = run_alone(tmp_path, version, "BouncingBall", 3.0, 0.01)
    time, v = column["time"], column["m.v"]
    seen = time[1:][(v[:-1] < 0) & (v[1:] > 0)]
    expected = np.array(euler_bounce_steps(4)) * BALL_SOLVER_STEP
    assert len(seen) >= 4
    after = seen[:4] - expected
    assert np.all((after > -1e-9) & (after < 0.01 + 1e-9)), (seen[:4], expected)


@pytest.mark.parametrize("version", [2, 3])
def test_resource_outputs_the_first_character_of_its_resource_file(tmp_path, version):
    with zipfile.ZipFile(corpus_fmu(version, "Resource")) as fmu:
        first = fmu.read("resources/y.txt")[0]
    column, types = run_alone(tmp_path, version, "Resource", 1.0, 0.1)
    assert types["m.y"] == "Integer" and set(column["m.y"]) == {float(first)}


@pytest.mark.parametrize("version", [2, 3])
def test_stair_counts_the_seconds(tmp_path, version):
    """Stair's counter goes up by one each second (its documentation); it asks to terminate
    at 9 s, so the run stops short of that."""
    column, types = run_alone(tmp_path, version, "Stair", 8.0, 0.2)
    assert types["m.counter"] == "Integer"
    assert np.array_equal(column["m.counter"], 1 + np.floor(column["time"] + 1e-9))
