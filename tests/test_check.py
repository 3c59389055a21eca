"""`orchestrate check` (docs/compliance.md): every FMU the project builds passes with no finding, and
each deliberately broken fixture FMU (tests/check_fixtures) is caught by the right check
with a message that says what is wrong.

Behaviour checks run with a generous time limit (the machine is shared, and a slow check
must not look like a hang), except for the fixture that hangs on purpose.
"""

import io
import json
import os
import signal
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import fmpy
import pytest

from auv_cosim import registry
from auv_cosim.native_build import native_models
from orchestrate.check import check_fmu, format_report, run_check
from orchestrate.check.isolation import WorkerPool

from c_fixtures import C_FIXTURES, build_c_fixture

FIXTURES = Path(__file__).resolve().parent / "check_fixtures"
GENEROUS_TIME_LIMIT = 600.0
HANG_TIME_LIMIT = 5.0
PYTHON_FIXTURES = ("MissingInitialUnknown", "WrongDependency", "Nondeterministic", "LosesState",
                   "AcceptsNaN")
@pytest.fixture(scope="module")
def fixture_fmus(tmp_path_factory):
    """{name: path} of every check fixture, built for this module."""
    from orchestrate.fmi.pythonfmu_build import build_python_fmu
    folder = tmp_path_factory.mktemp("check_fixtures")
    fmus = {name: build_python_fmu(FIXTURES / f"{name}.py", folder, [FIXTURES / "lag_fixture.py"])
            for name in PYTHON_FIXTURES}
    fmus.update({name: build_c_fixture(name, folder) for name in C_FIXTURES})
    return fmus


def statuses(report):
    return {check["name"]: check["status"] for check in report["checks"]}


def detail(report, name):
    return next(check["detail"] for check in report["checks"] if check["name"] == name)


def failed_checks(report):
    return [check["name"] for check in report["checks"] if check["status"] == "fail"]


# ------------------------------------------------------------------------------ the project's FMUs
#: Models whose torque outputs sit at their limit at the start values (the paper's initial
#: errors ask for some 200 N m, the saturation-aware controllers command 13): there the torques'
#: dependencies are inactive, which FMI allows and the dependencies check warns of.
SATURATED_AT_START = {"SpAntiWindupController", "BacksteppingAntiWindupController"}
#: The saturation-aware controllers' integral states, fed the torque the actuators apply.
FED_THE_APPLIED_TORQUE = {"SpAntiWindupController": ("xi_q", "xi_r"),
                          "BacksteppingAntiWindupController": ("d_q_estimate", "d_r_estimate")}


def expected_statuses(report, name, model_exchange):
    """Every check passes; for a model of SATURATED_AT_START the dependencies check warns, and
    only of its two limited torques. The Model Exchange checks skip an FMU without
    ``model_exchange`` (pythonfmu has none), and the state events check every FMU of ours:
    the plant has no event indicator, and a controller's (the wrapped yaw error's jump) does
    not cross with its inputs held at their start values."""
    found = statuses(report)
    skipping = {"ME state events"} | (set() if model_exchange else
                                      {"ME call sequence", "ME continuous states", "ME derivatives"})
    expected = {check: "skip" if check in skipping else "pass" for check in found}
    if model_exchange and name in FED_THE_APPLIED_TORQUE:
        # its integral is fed the applied torque: in co-simulation the rate-limited actuator's,
        # from 0 at the start, in Model Exchange the limited command (no rate limit without a held
        # command): the interfaces' states move apart from the first step, which the check names
        warned = next(c for c in report["checks"] if c["name"] == "ME derivatives")
        assert any(f"state '{state}' moves at" in warned["detail"] for state in FED_THE_APPLIED_TORQUE[name]), \
            format_report(report)
        expected["ME derivatives"] = "warn"
    if name in SATURATED_AT_START:
        dependencies = next(c for c in report["checks"] if c["name"] == "dependencies")
        inactive = [line for line in dependencies["info"] if "did not show" in line]
        assert inactive and all(line.startswith(("'tau_q' declares", "'tau_r' declares")) for line in inactive), \
            format_report(report)
        expected["dependencies"] = "warn"
    return found, expected


@pytest.mark.slow
@pytest.mark.parametrize("name", list(registry.MODELS))
def test_project_python_fmu_passes_every_check(project_fmus, name):
    """The verdict the README's tour promises: every check passes, none warns or skips (but
    for the inactive dependencies of torques at their limit, SATURATED_AT_START)."""
    report = check_fmu(project_fmus[name], GENEROUS_TIME_LIMIT)
    found, expected = expected_statuses(report, name, model_exchange=False)
    assert found == expected, format_report(report)


@pytest.mark.slow
@pytest.mark.parametrize("fmi_version", [2, 3])
def test_project_native_fmus_pass_every_check(native_fmus, fmi_version):
    suffix = registry.NATIVE_SUFFIX[fmi_version]
    built = {name: path for name, path in native_fmus.items() if name.endswith(suffix)}
    assert sorted(built) == sorted(name + suffix for name in native_models())
    for name, path in built.items():
        report = check_fmu(path, GENEROUS_TIME_LIMIT)
        found, expected = expected_statuses(report, name.removesuffix(suffix), model_exchange=True)
        assert found == expected, format_report(report)


@pytest.mark.parametrize("name", [model.name for model in registry.controllers()])
def test_project_controllers_show_their_declared_dependencies_off_the_symmetric_start(project_fmus, name):
    """At the controllers' start values (x = 0, every angle and side speed 0: the vehicle on a
    radius of the helix) the partial derivatives of e_v and psi_e in y, of theta_e in v and w,
    vanish: the helix angle atan2(y, x) does not move with y there, and v and w enter through
    sin(psi) and sin(theta). Their declared dependencies show with the inputs moved off that
    point, so the check passes without a warning."""
    report = check_fmu(project_fmus[name], GENEROUS_TIME_LIMIT, only=["dependencies"])
    dependencies = next(c for c in report["checks"] if c["name"] == "dependencies")
    assert dependencies["status"] == ("warn" if name in SATURATED_AT_START else "pass"), format_report(report)
    (shown_off_start,) = [line for line in dependencies["info"] if "showed only" in line]
    assert "showed only with the Real inputs moved off their start values" in shown_off_start
    assert all(pair in shown_off_start for pair in ("'e_v' on 'y'", "'psi_e' on 'y'", "'theta_e' on 'v'",
                                                    "'theta_e' on 'w'"))


def test_a_declared_dependency_absent_everywhere_is_still_a_warning(tmp_path):
    """Lag2's state output x does not feed through its input u: declared, the dependency
    shows neither at the start values nor off them."""
    correct = build_c_fixture("Lag2", tmp_path)
    declared_wrongly = tmp_path / "Lag2_overdeclared.fmu"
    with zipfile.ZipFile(correct) as source, zipfile.ZipFile(declared_wrongly, "w") as target:
        for item in source.infolist():
            data = source.read(item)
            if item.filename == "modelDescription.xml":
                data = data.replace(b'<Unknown index="3" dependencies=""/>', b'<Unknown index="3" dependencies="2"/>', 1)
            target.writestr(item, data)
    report = check_fmu(declared_wrongly, GENEROUS_TIME_LIMIT, only=["dependencies"])
    dependencies = next(c for c in report["checks"] if c["name"] == "dependencies")
    assert dependencies["status"] == "warn", format_report(report)
    assert dependencies["info"] == ["'x' declares a dependency on 'u' that did not show at t = 0.03 s, with the "
                                    "Real inputs moved off their start values (it may be inactive there)"]


@pytest.mark.parametrize("name", ["Lag2", "Lag3"])
@pytest.mark.slow
def test_correct_c_fixtures_pass_every_check(fixture_fmus, name):
    """The C fixtures without a BROKEN_ macro are correct FMI 2.0 / 3.0 FMUs: this is what
    shows that the broken variants fail for their defect alone."""
    report = check_fmu(fixture_fmus[name], GENEROUS_TIME_LIMIT)
    assert report["failed"] == 0, format_report(report)
    assert report["fmiVersion"] == ("3.0" if name == "Lag3" else "2.0")


# ------------------------------------------------------------------------------ broken fixtures
def test_missing_initial_unknown_is_named(fixture_fmus):
    report = check_fmu(fixture_fmus["MissingInitialUnknown"], GENEROUS_TIME_LIMIT, only=[])
    assert statuses(report)["InitialUnknowns"] == "fail", format_report(report)
    assert detail(report, "InitialUnknowns") == "InitialUnknowns lacks 'y'"


@pytest.mark.slow
def test_wrong_dependency_declaration_is_observed(fixture_fmus):
    report = check_fmu(fixture_fmus["WrongDependency"], GENEROUS_TIME_LIMIT)
    assert failed_checks(report) == ["dependencies"], format_report(report)
    message = detail(report, "dependencies")
    assert "'y' changes with input 'u'" in message and "declare no dependency" in message


@pytest.mark.slow
def test_segfault_in_do_step_is_a_finding_not_the_end(fixture_fmus):
    report = check_fmu(fixture_fmus["Lag2_segfault"], GENEROUS_TIME_LIMIT)
    message = detail(report, "call sequence")
    assert statuses(report)["call sequence"] == "fail"
    assert "crashed" in message and "SIGSEGV" in message, message
    # the checker survived: the checks that take no step still ran and passed
    assert statuses(report)["illegal call sequence"] == "pass", format_report(report)
    assert statuses(report)["binary exports"] == "pass"


@pytest.mark.slow
def test_endless_loop_in_do_step_hits_the_time_limit(fixture_fmus):
    report = check_fmu(fixture_fmus["Lag2_endless"], HANG_TIME_LIMIT,
                       only=["call sequence", "illegal call sequence"])
    message = detail(report, "call sequence")
    assert statuses(report)["call sequence"] == "fail"
    assert f"did not finish within the time limit of {HANG_TIME_LIMIT:g} s" in message, message
    assert statuses(report)["illegal call sequence"] == "pass", format_report(report)


def test_missing_exports_are_listed(fixture_fmus):
    report = check_fmu(fixture_fmus["Lag2_missing_exports"], GENEROUS_TIME_LIMIT)
    assert failed_checks(report) == ["binary exports"], format_report(report)
    assert detail(report, "binary exports").endswith(
        "does not export 2 required functions: fmi2Reset, fmi2CancelStep")
    assert set(statuses(report)[name] for name in ("call sequence", "reset")) == {"skip"}


def test_nondeterministic_output_is_caught_as_a_warning(fixture_fmus):
    """No clause requires two runs to agree: a nondeterminism is a warning, not a FAIL."""
    report = check_fmu(fixture_fmus["Nondeterministic"], GENEROUS_TIME_LIMIT,
                       only=["call sequence", "determinism"])
    assert failed_checks(report) == [] and statuses(report)["determinism"] == "warn", format_report(report)
    message = detail(report, "determinism")
    assert message.startswith("two runs with the same inputs differ: output 'x' at t = 0.01 s"), message


def test_state_round_trip_that_loses_state_is_caught(fixture_fmus):
    report = check_fmu(fixture_fmus["LosesState"], GENEROUS_TIME_LIMIT,
                       only=["get/set FMU state", "serialized FMU state", "reset"])
    assert failed_checks(report) == ["get/set FMU state", "serialized FMU state"], format_report(report)
    assert "does not restore the run" in detail(report, "get/set FMU state")
    assert "output 'x' at t = 1 s" in detail(report, "get/set FMU state")


def test_instances_sharing_state_are_caught(fixture_fmus):
    report = check_fmu(fixture_fmus["Lag2_shared_state"], GENEROUS_TIME_LIMIT,
                       only=["determinism", "reset", "two instances"])
    assert failed_checks(report) == ["two instances"], format_report(report)
    assert detail(report, "two instances").startswith(
        "the first of two instances stepped side by side (different inputs) differs from its run "
        "alone: output 'x' at t = 0.02 s"), detail(report, "two instances")


def test_nan_accepted_silently_is_a_warning_not_a_failure(fixture_fmus):
    """No clause of FMI 2.0 requires an FMU to refuse NaN: accepting it is questionable, a
    warning, and it does not count in the exit code."""
    report = check_fmu(fixture_fmus["AcceptsNaN"], GENEROUS_TIME_LIMIT, only=["NaN inputs"])
    assert failed_checks(report) == [] and report["warned"] == 1, format_report(report)
    assert statuses(report)["NaN inputs"] == "warn"
    assert "does not require an FMU to refuse NaN" in next(
        c["clause"] for c in report["checks"] if c["name"] == "NaN inputs")
    assert detail(report, "NaN inputs") == (
        "input 'u' = NaN at t = 0.03 s was accepted silently: the set call and the next doStep "
        "returned ok")


def test_a_declared_independent_variable_the_getter_refuses_is_named(fixture_fmus):
    """An FMU whose getter refuses its declared independent variable ('time' through
    fmi3GetFloat64) fails 'readable variables': a tool that reads time could not run it."""
    report = check_fmu(fixture_fmus["Lag3_unreadable_time"], GENEROUS_TIME_LIMIT, only=["readable variables"])
    assert failed_checks(report) == ["readable variables"], format_report(report)
    assert detail(report, "readable variables") == (
        "2 reads of declared variables refused or wrong: 'time' (value reference 0, independent): "
        "fmi3GetFloat64 after exitInitializationMode at t = 0 s returned status error: "
        "fmi3GetFloat64: unknown value reference; 'time' (value reference 0, independent): fmi3GetFloat64 "
        "after the first doStep at t = 0.01 s returned status error: fmi3GetFloat64: unknown value reference")


def test_a_declared_parameter_the_getter_refuses_is_named(fixture_fmus):
    report = check_fmu(fixture_fmus["Lag2_unreadable_parameter"], GENEROUS_TIME_LIMIT,
                       only=["readable variables", "call sequence"])
    assert failed_checks(report) == ["readable variables"], format_report(report)
    assert detail(report, "readable variables").startswith(
        "2 reads of declared variables refused or wrong: 'T' (value reference 5, parameter): fmi2GetReal "
        "after exitInitializationMode at t = 0 s returned status error: fmi2GetReal: unknown value reference")


def test_a_declared_start_the_fmu_does_not_use_is_caught(fixture_fmus):
    report = check_fmu(fixture_fmus["Lag2_ignored_start"], GENEROUS_TIME_LIMIT, only=["start values kept"])
    assert failed_checks(report) == ["start values kept"], format_report(report)
    assert detail(report, "start values kept") == (
        "in initialization mode, nothing set: 'k' (value reference 0): declared start 2.0, reported 2.5")
    assert next(c["clause"] for c in report["checks"] if c["name"] == "start values kept").startswith(
        "FMI 2.0.3 §2.2.7")


# ------------------------------------------------------------------------------ report and CLI
def test_json_report_and_exit_code_count_failed_checks(fixture_fmus, tmp_path):
    report_file = tmp_path / "report.json"
    with open(tmp_path / "report.txt", "w") as text:
        failed = run_check([fixture_fmus["WrongDependency"], fixture_fmus["Lag2_missing_exports"],
                            tmp_path / "missing.fmu"], report_file, GENEROUS_TIME_LIMIT,
                           only=["dependencies"], out=text)
    document = json.loads(report_file.read_text())
    assert failed == document["failed"] == 3  # dependencies, binary exports, unreadable FMU
    assert [report["failed"] for report in document["fmus"]] == [1, 1, 1]
    first = document["fmus"][0]
    assert first["model"] == "WrongDependency" and first["fmiVersion"] == "2.0"
    check = next(c for c in first["checks"] if c["name"] == "dependencies")
    assert set(check) == {"name", "kind", "status", "detail", "info", "seconds", "clause"}
    assert check["clause"].startswith("FMI 2.0.3 §2.2.8")
    assert check["kind"] == "behaviour" and check["status"] == "fail"
    assert document["fmus"][2]["checks"][0]["name"] == "readable FMU"
    text = (tmp_path / "report.txt").read_text()
    assert "FAIL  dependencies" in text and "3 FMUs, 3 failed checks, 0 warnings" in text


@pytest.mark.parametrize("name", ["Lag2_segfault", "Lag2_shared_state", "Lag3"])
@pytest.mark.slow
def test_checks_forked_from_a_warm_worker_give_the_verdicts_of_one_interpreter_per_check(fixture_fmus, name):
    """A crash, a finding and a pass: the same verdicts, details included, either way."""
    warm = check_fmu(fixture_fmus[name], GENEROUS_TIME_LIMIT, warm=True)
    cold = check_fmu(fixture_fmus[name], GENEROUS_TIME_LIMIT, warm=False)
    def verdicts(report):
        return [(c["name"], c["status"], c["detail"], c["info"]) for c in report["checks"]]
    assert verdicts(warm) == verdicts(cold), format_report(warm) + "\n" + format_report(cold)


@pytest.mark.slow
def test_fmus_checked_at_once_report_as_one_at_a_time_in_the_order_given(fixture_fmus, tmp_path):
    fmus = [fixture_fmus["WrongDependency"], tmp_path / "missing.fmu", fixture_fmus["Lag2"]]
    documents, texts = [], []
    for jobs in (1, 3):
        text = io.StringIO()
        failed = run_check(fmus, tmp_path / f"{jobs}.json", GENEROUS_TIME_LIMIT, only=["dependencies", "reset"],
                           out=text, jobs=jobs)
        assert failed == 2  # WrongDependency's dependencies, the missing FMU
        documents.append(json.loads((tmp_path / f"{jobs}.json").read_text()))
        texts.append(text.getvalue())
    def verdicts(document):
        return [(report["fmu"], [(c["name"], c["status"], c["detail"]) for c in report["checks"]])
                for report in document["fmus"]]
    assert verdicts(documents[0]) == verdicts(documents[1])
    assert [report["fmu"] for report in documents[1]["fmus"]] == [str(path) for path in fmus]
    summary = texts[1].splitlines()[-5:]
    assert summary[0].split() == ["FMU", "FMI", "pass", "FAIL", "WARN", "skip", "seconds"]
    assert summary[1].split()[:6] == [str(fmus[0]), "2.0", "9", "1", "0", "0"]
    assert summary[2].split()[:6] == [str(fmus[1]), "-", "0", "1", "0", "0"]
    assert summary[4] == "3 FMUs, 2 failed checks, 0 warnings"


def test_a_warm_worker_lost_between_fmus_is_a_failed_check_then_replaced(fixture_fmus, tmp_path):
    with WorkerPool(1) as workers:
        with workers.runner() as runner:
            worker = runner.process
            os.killpg(worker.pid, signal.SIGKILL)
            worker.wait()
            runner.prepare(tmp_path)  # a lost worker: nothing to say yet
            lost = runner.run("binary exports", tmp_path, GENEROUS_TIME_LIMIT)
        assert lost["status"] == "fail" and "worker process ended unexpectedly" in lost["detail"]
        report = check_fmu(fixture_fmus["Lag2"], GENEROUS_TIME_LIMIT, only=["reset"], workers=workers)
    assert statuses(report)["binary exports"] == statuses(report)["reset"] == "pass", format_report(report)


@pytest.mark.slow
def test_command_line_exit_code_is_the_number_of_failed_checks(fixture_fmus, tmp_path):
    completed = subprocess.run(
        [sys.executable, "-m", "orchestrate.cli", "check", "--checks", "nan-inputs,Dependencies",
         str(fixture_fmus["MissingInitialUnknown"])],
        capture_output=True, text=True, timeout=GENEROUS_TIME_LIMIT)
    # InitialUnknowns, and fmpy's validate_fmu, which checks the set of InitialUnknowns too
    assert completed.returncode == 2, completed.stdout + completed.stderr
    assert "FAIL  InitialUnknowns: InitialUnknowns lacks 'y'" in completed.stdout


# ------------------------------------------------------------------------------ static rules
def lag2_description(tmp_path, *replacements):
    """orchestrate.check.static's Description of Lag2.xml with (old, new) text replacements applied."""
    from orchestrate.check.static import Description
    text = (FIXTURES / "Lag2.xml").read_text()
    for old, new in replacements:
        assert old in text, old
        text = text.replace(old, new)
    (tmp_path / "modelDescription.xml").write_text(text)
    return Description(tmp_path)


@pytest.mark.parametrize("broken", [
    None,  # valid: the description is fmpy's reading, parsed once
    ('<Unknown index="4" dependencies="1 2 5"/>', ""),  # the model structure (InitialUnknowns)
    ('name="x0"', 'name="k"'),  # a variable name twice
    ('causality="parameter" variability="fixed">\n      <Real start="0.5"/>',
     'causality="parameter" variability="fixed">\n      <Real start="0.5" nominal="-"/>'),  # the XSD
    "backslash"])
def test_fmpy_validation_finds_what_validate_fmu_finds(tmp_path, broken):
    from fmpy.validation import validate_fmu

    from orchestrate.check.static import fmpy_validation
    text = (FIXTURES / "Lag2.xml").read_text()
    if isinstance(broken, tuple):
        assert broken[0] in text, broken[0]
        text = text.replace(*broken)
    (tmp_path / "modelDescription.xml").write_text(text)
    fmu = tmp_path / "Lag2.fmu"
    with zipfile.ZipFile(fmu, "w") as archive:
        archive.writestr("modelDescription.xml", text)
        if broken == "backslash":
            archive.writestr("resources\\data.txt", "1")
    problems, md = fmpy_validation(fmu, tmp_path)
    assert problems == [" ".join(problem.split()) for problem in validate_fmu(str(fmu))]
    assert (md is None) == bool(problems)
    if broken is None:
        assert [variable.name for variable in md.modelVariables] == ["k", "u", "x", "y", "x0", "T"]
    else:
        assert problems


def test_static_rules_pass_on_the_correct_description(tmp_path):
    from orchestrate.check.static import RULES, xsd_problems
    description = lag2_description(tmp_path)
    assert xsd_problems(tmp_path) == []
    assert {name: rule(description) for name, rule in RULES.items()} == {name: [] for name in RULES}


def test_initial_unknowns_out_of_order_and_on_unknowns_are_findings(tmp_path):
    from orchestrate.check.static import initial_unknowns_problems
    description = lag2_description(tmp_path, (
        '<Unknown index="3" dependencies="5"/>\n      <Unknown index="4" dependencies="1 2 5"/>',
        '<Unknown index="4" dependencies="1 3"/>\n      <Unknown index="3" dependencies="5"/>'))
    assert initial_unknowns_problems(description) == [
        "InitialUnknowns is not ordered by index: 4 3",
        "initial unknown 'y' (line 37) depends on 'x', which is not known in initialization mode "
        "(causality 'output', initial 'calculated')"]


def test_outputs_must_list_exactly_the_outputs(tmp_path):
    from orchestrate.check.static import outputs_problems
    description = lag2_description(tmp_path, ('<Unknown index="3" dependencies=""/>',
                                              '<Unknown index="1" dependencies=""/>'))
    assert outputs_problems(description) == ["Outputs lacks 'x'", "Outputs must not list 'k'"]


def test_units_ranges_and_the_causality_table_read_as_written(tmp_path):
    from orchestrate.check.static import combination_problems, start_range_problems, unit_problems
    description = lag2_description(
        tmp_path, ('<Real start="0.3" unit="s" min="0.001"/>', '<Real start="0" unit="ms" min="0.001"/>'),
        ('causality="input" variability="continuous"', 'causality="input" variability="continuous" initial="exact"'),
        ('causality="parameter" variability="fixed">\n      <Real start="0.5"/>',
         'causality="parameter" variability="continuous">\n      <Real start="0.5"/>'))
    assert unit_problems(description) == ["'T' (line 27): unit 'ms' is not in UnitDefinitions"]
    assert start_range_problems(description) == ["'T' (line 27): start 0 is outside [0.001, inf]"]
    assert combination_problems(description) == [
        "'u' (line 15): initial 'exact' is not allowed for causality 'input', variability "
        "'continuous' (it must be absent)",
        "'x0' (line 24): causality 'parameter' with variability 'continuous' is not allowed "
        "(allowed: fixed, tunable)"]


# ------------------------------------------------------------------------------ Model Exchange
ME_CHECKS = ["ME call sequence", "ME continuous states", "ME derivatives", "ME state events"]


def test_a_correct_model_exchange_fmu_passes_the_model_exchange_checks(fixture_fmus):
    report = check_fmu(fixture_fmus["LagME2"], GENEROUS_TIME_LIMIT)
    assert failed_checks(report) == [], format_report(report)
    verdicts = {check["name"]: check["status"] for check in report["checks"]}
    assert [verdicts[name] for name in ME_CHECKS] == ["pass", "pass", "pass", "skip"]  # no event indicators
    assert verdicts["call sequence"] == "skip"  # the co-simulation one: it has no co-simulation


@pytest.mark.parametrize("name, check, said", [
    ("LagME2_no_continuous_time", "ME call sequence", "fmi2EnterContinuousTimeMode at t = 0 s returned status error"),
    ("LagME2_states_ignored", "ME continuous states", "is got back as"),
    ("LagME2_zero_nominal", "ME continuous states", "is 0.0, not > 0"),
    ("LagME2_wrong_derivative", "ME derivatives", "whose variable reads"),
])
def test_each_broken_model_exchange_fixture_fails_its_own_check(fixture_fmus, name, check, said):
    report = check_fmu(fixture_fmus[name], GENEROUS_TIME_LIMIT, only=ME_CHECKS)
    if name == "LagME2_no_continuous_time":  # every ME check enters continuous-time mode
        assert check in failed_checks(report), format_report(report)
    else:
        assert failed_checks(report) == [check], format_report(report)
    assert said in detail(report, check)


def test_an_event_indicator_whose_crossing_changes_nothing_is_questioned(fixture_fmus):
    report = check_fmu(fixture_fmus["LagME2_idle_indicator"], GENEROUS_TIME_LIMIT, only=ME_CHECKS)
    verdicts = {check["name"]: check["status"] for check in report["checks"]}
    assert verdicts["ME state events"] == "warn", format_report(report)
    assert "event indicator 0 crossed at t = " in detail(report, "ME state events")
    assert failed_checks(report) == []
