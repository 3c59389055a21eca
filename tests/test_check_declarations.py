"""The checks of ``orchestrate check`` are declared once (orchestrate/check/declare.py, listed
in orchestrate/check/registry.py): every one names its FMI 2.0 and 3.0 clauses and its level
rules, every declared one runs, and docs/compliance.md's tables of them are what the
declarations say. No FMU and no corpus needed."""

import io
import types
from pathlib import Path

import pytest

from orchestrate.check import check_fmu, model_exchange, run_check, sequence, state, static, variables
from orchestrate.check.declare import Check, DeclarationError, behaviour_check, declaration_problems, static_rule
from orchestrate.check.registry import BEHAVIOUR, CHECKS, registry_problems
from orchestrate.check.tables import SECTION, checks_tables, section
from orchestrate.errors import OrchestrateError

COMPLIANCE_DOC = Path(__file__).resolve().parents[1] / "docs" / "compliance.md"
CHECK_MODULES = (model_exchange, sequence, state, static, variables)


def toy_function(unzip_dir, md):
    return {"status": "pass", "detail": "", "info": []}


def test_every_check_names_both_clauses_and_a_level_rule():
    assert {check.name: declaration_problems(check) for check in CHECKS} == {check.name: [] for check in CHECKS}
    assert all(check.clause(False).startswith(("FMI 2.0", "no clause")) for check in CHECKS)
    assert all(check.clause(True).startswith(("FMI 3.0", "no clause")) for check in CHECKS)


def test_a_check_declared_without_a_clause_is_refused_with_its_name():
    with pytest.raises(DeclarationError, match=r"check 'toy': no FMI 3\.0 clause"):
        behaviour_check("toy", fmi2="FMI 2.0.3 §1", fails="always")(toy_function)
    with pytest.raises(DeclarationError, match=r"check 'toy rule': no FMI 2\.0 clause .*; no FMI 3\.0 clause"):
        static_rule("toy rule", fmi2=" ", fmi3="", fails="always")(lambda description: [])


def test_a_check_declared_without_a_level_rule_is_refused():
    with pytest.raises(DeclarationError, match="no level rule"):
        behaviour_check("toy", fmi2="FMI 2.0.3 §1", fmi3="FMI 3.0 'x'")(toy_function)
    declared = behaviour_check("toy", fmi2="FMI 2.0.3 §1", fmi3="FMI 3.0 'x'", warns="sometimes")(toy_function)
    assert declared.levels() == {"warn": "sometimes"} and declared.kind == "behaviour"


def test_every_check_declared_in_a_check_module_is_in_the_registry():
    declared = {value.name for module in CHECK_MODULES for value in vars(module).values()
                if isinstance(value, Check)}
    assert declared == {check.name for check in CHECKS}
    # and the toy module below would be caught: a declared check the registry does not list
    toy = types.SimpleNamespace(toy=behaviour_check("toy", fmi2="FMI 2.0.3 §1", fmi3="FMI 3.0 'x'",
                                                    fails="always")(toy_function))
    assert {v.name for v in vars(toy).values() if isinstance(v, Check)} - {c.name for c in CHECKS} == {"toy"}


def test_two_checks_of_one_command_line_name_are_ambiguous():
    assert registry_problems(CHECKS) == []
    twin = behaviour_check("Get/Set FMU state", fmi2="FMI 2.0.3 §2.1.8", fmi3="FMI 3.0 'x'",
                           fails="always")(toy_function)
    assert registry_problems(CHECKS + (twin,)) == [
        "checks 'get/set FMU state' and 'Get/Set FMU state' share the command-line name 'get-set-fmu-state'"]


def test_the_compliance_doc_tables_are_the_declarations():
    committed = section(COMPLIANCE_DOC.read_text(encoding="utf-8"), SECTION)
    assert committed == checks_tables(), (
        "docs/compliance.md's tables of the checks are stale: run python benchmarks/compliance_corpus.py --tables-only")


def test_a_check_added_without_regenerating_the_doc_makes_its_tables_stale():
    committed = section(COMPLIANCE_DOC.read_text(encoding="utf-8"), SECTION)
    toy = behaviour_check("toy", fmi2="FMI 2.0.3 §1", fmi3="FMI 3.0 'x'", fails="always")(toy_function)
    regenerated = checks_tables(CHECKS + (toy,))
    assert regenerated != committed
    assert "| toy | behaviour | always | never | never |" in regenerated.splitlines()
    assert "| toy | FMI 2.0.3 §1 | FMI 3.0 'x' |" in regenerated.splitlines()


def test_a_report_carries_the_declared_clause_of_each_verdict(tmp_path):
    not_an_fmu = tmp_path / "notes.fmu"
    not_an_fmu.write_text("not a zip archive")
    report = check_fmu(not_an_fmu)
    (verdict,) = report["checks"]
    assert (verdict["name"], verdict["kind"], verdict["status"]) == ("readable FMU", "static", "fail")
    assert verdict["clause"] == static.READABLE_FMU.fmi2 == "FMI 2.0.3 §2.3: an FMU is a zip file"


def test_checks_offers_exactly_the_declared_behaviour_checks():
    with pytest.raises(OrchestrateError) as error:
        run_check([], only=["no-such-check"], out=io.StringIO())
    offered = str(error.value).split("the behaviour checks are: ")[1].split(", ")
    assert offered == [check.slug for check in BEHAVIOUR]
    assert "binary-exports" not in offered and "get-set-fmu-state" in offered
