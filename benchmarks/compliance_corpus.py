"""Run ``orchestrate check`` on a corpus of FMUs (default: the Reference FMUs,
orchestrate.paths.reference_fmus_dir: ../shared/reference-fmus beside the repository or
$ORCHESTRATE_REFERENCE_FMUS) and write into docs/compliance.md the level rules and clauses
of every check (from their declarations, orchestrate/check/registry.py) and the corpus'
verdicts, with when, where and at what load they were measured.

    python benchmarks/compliance_corpus.py [CORPUS] [--output docs/compliance.md] [--json FILE]
    python benchmarks/compliance_corpus.py --tables-only    # the declarations' tables alone

The tables go between the ``<!-- generated: NAME -->`` and ``<!-- end: NAME -->`` markers of
the output file; everything else in it is left as it is.
"""

import argparse
import datetime
import json
import os
import platform
import sys
from pathlib import Path

REPOSITORY = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPOSITORY))

from orchestrate import paths  # noqa: E402
from orchestrate.check import check_fmu  # noqa: E402
from orchestrate.check.tables import SECTION, checks_tables, replace_section  # noqa: E402

DEFAULT_CORPUS = paths.reference_fmus_dir()


def corpus_table(reports, corpus, started, seconds):
    load = os.getloadavg()
    lines = [f"Measured {started:%Y-%m-%d %H:%M} UTC on {platform.node()} ({platform.machine()}, "
             f"{os.cpu_count()} cores, load average {load[0]:.1f} at the end), "
             f"{len(reports)} FMUs of `{corpus.name}` in {seconds:.0f} s, by "
             f"`python benchmarks/compliance_corpus.py`:", "",
             "| FMU | FMI | pass | FAIL | WARN | skip | not passing |", "|---|---|---:|---:|---:|---:|---|"]
    for report in reports:
        counts = {level: sum(c["status"] == level for c in report["checks"]) for level in ("pass", "fail", "warn", "skip")}
        notes = "; ".join(f"{c['status'].upper() if c['status'] != 'skip' else 'skip'} {c['name']}"
                          for c in report["checks"] if c["status"] != "pass")
        lines.append(f"| {Path(report['fmu']).parent.name}/{Path(report['fmu']).name} | {report['fmiVersion']} | "
                     f"{counts['pass']} | {counts['fail']} | {counts['warn']} | {counts['skip']} | {notes} |")
    lines += ["", "Every FAIL and WARN, as the report gives it:", ""]
    for report in reports:
        for check in report["checks"]:
            if check["status"] in ("fail", "warn"):
                detail = " ".join(check["detail"].split())
                lines.append(f"- {Path(report['fmu']).parent.name}/{Path(report['fmu']).name}, "
                             f"{check['status'].upper()} {check['name']}: {detail}")
    return "\n".join(lines)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("corpus", nargs="?", type=Path, default=DEFAULT_CORPUS)
    parser.add_argument("--output", type=Path, default=REPOSITORY / "docs" / "compliance.md")
    parser.add_argument("--json", type=Path, help="also write the reports as JSON")
    parser.add_argument("--tables-only", action="store_true",
                        help="rewrite only the tables of the checks' declarations; check no FMU")
    arguments = parser.parse_args()
    text = replace_section(arguments.output.read_text(encoding="utf-8"), SECTION, checks_tables())
    if arguments.tables_only:
        arguments.output.write_text(text, encoding="utf-8")
        return
    fmus = sorted(arguments.corpus.rglob("*.fmu"))
    if not fmus:
        raise SystemExit(f"no .fmu files under {arguments.corpus}")
    started = datetime.datetime.now(datetime.timezone.utc)
    reports = []
    for fmu in fmus:
        print(f"checking {fmu.relative_to(arguments.corpus)}", file=sys.stderr)
        reports.append(check_fmu(fmu))
    seconds = (datetime.datetime.now(datetime.timezone.utc) - started).total_seconds()
    text = replace_section(text, "corpus", corpus_table(reports, arguments.corpus, started, seconds))
    arguments.output.write_text(text, encoding="utf-8")
    if arguments.json:
        arguments.json.write_text(json.dumps(reports, indent=2) + "\n", encoding="utf-8")
    print(corpus_table(reports, arguments.corpus, started, seconds))


if __name__ == "__main__":
    main()
