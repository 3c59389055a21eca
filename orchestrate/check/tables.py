"""The tables of docs/compliance.md that come from the checks' declarations alone (no FMU
needed): each check's level rules and its clauses. They sit between the
``<!-- generated: checks -->`` and ``<!-- end: checks -->`` markers, which
``benchmarks/compliance_corpus.py`` rewrites (``--tables-only`` without the corpus), and a
test compares them with the declarations.
"""

import re

from .registry import CHECKS

SECTION = "checks"


def checks_tables(checks=CHECKS):
    """Markdown: the levels each check gives and when, then its FMI 2.0 and 3.0 clauses."""
    levels = ["| check | kind | FAIL when | WARN when | skip when |", "|---|---|---|---|---|"]
    levels += [f"| {check.name} | {check.kind} | {cell(check.fails or 'never')} | "
               f"{cell(check.warns or 'never')} | {cell(check.skips or 'never')} |" for check in checks]
    clauses = ["| check | FMI 2.0 | FMI 3.0 |", "|---|---|---|"]
    clauses += [f"| {check.name} | {cell(check.fmi2)} | {cell(check.fmi3)} |" for check in checks]
    return "\n".join(levels + [""] + clauses)


def cell(text):
    return text.replace("|", "\\|")


def marked(name):
    return re.compile(rf"(<!-- generated: {re.escape(name)} -->\n)(.*?)(<!-- end: {re.escape(name)} -->)", re.S)


def section(text, name):
    """What stands between the markers of section ``name`` (without the last newline)."""
    match = marked(name).search(text)
    if match is None:
        raise ValueError(f"no '<!-- generated: {name} -->' ... '<!-- end: {name} -->' markers")
    return match.group(2).removesuffix("\n")


def replace_section(text, name, content):
    section(text, name)  # the markers are there
    return marked(name).sub(lambda match: match.group(1) + content + "\n" + match.group(3), text)
