"""How a check of ``orchestrate check`` is declared, and how it gives its verdict.

A check is one ``Check`` record: its name, its kind (``static``: the modelDescription;
``behaviour``: what the binary does), the clause of FMI 2.0 (the 2.0.3 document) and of
FMI 3.0 it enforces, and its level rules: when it FAILs, when it WARNs, when it skips. A
static rule or a behaviour check gets its record from the ``static_rule`` or
``behaviour_check`` decorator on its function; the checks the runner makes itself (the
archive, the XSD, fmpy's validation...) are records without a function. The runner, the
text and JSON reports, ``--checks`` and the tables of docs/compliance.md all read these
records (the list is ``registry.CHECKS``), so a check cannot lack a clause or a level rule:
a record without one is refused when it is made.

Levels, the same for every check:
- ``fail``: a "shall" / "must" of the standard (or its XSD) is violated; only these count
  in the exit code. A behaviour check also fails when the FMU crashes, hangs past the time
  limit or an FMI call errs where the check needs it to succeed.
- ``warn``: legal, but questionable (a NaN input accepted, a declared dependency that does
  not show, a NaN output, runs that differ where no clause requires them to agree).
- ``skip``: the check does not apply, with the reason (a capability flag the FMU does not
  declare, no co-simulation interface, no inputs...), or could not run (the binary cannot
  be used, the FMU asked to terminate before the check could judge anything).
- ``pass``.

FMI 3.0 sections are named by their title (the numbering moved between 3.0 drafts and
releases).
"""

import re
from dataclasses import dataclass
from typing import Callable, Optional

LEVELS = ("pass", "fail", "warn", "skip")
KINDS = ("static", "behaviour")


class DeclarationError(ValueError):
    """A check declared without what every check must say."""


@dataclass(frozen=True)
class Check:
    """One check: what the reports, ``--checks`` and the docs say of it, and its function
    (``run``: a static rule takes a ``static.Description`` and returns its problems, a
    behaviour check takes the extracted FMU's folder and its model description and returns
    a verdict; None for the checks the runner makes itself)."""

    name: str
    kind: str
    fmi2: str = ""
    fmi3: str = ""
    fails: str = ""
    warns: str = ""
    skips: str = ""
    run: Optional[Callable] = None

    def __post_init__(self):
        problems = declaration_problems(self)
        if problems:
            raise DeclarationError(f"check {self.name!r}: " + "; ".join(problems))

    def __call__(self, *arguments):
        return self.run(*arguments)

    @property
    def slug(self):
        """'get/set FMU state' -> 'get-set-fmu-state': how it is named on the command line."""
        return slug(self.name)

    def clause(self, fmi3):
        """The clause it enforces for FMI 3.0 (``fmi3``) or 2.0."""
        return self.fmi3 if fmi3 else self.fmi2

    def levels(self):
        """{level: when} of the levels other than pass that its own findings give."""
        return {level: when for level, when in (("fail", self.fails), ("warn", self.warns),
                                                 ("skip", self.skips)) if when}


def slug(name):
    return re.sub(r"[^a-z0-9]+", "-", name.lower()).strip("-")


def declaration_problems(check):
    """What the record lacks: a name, a known kind, both clauses, a level rule."""
    problems = []
    if not check.name.strip() or not slug(check.name):
        problems.append("no name")
    if check.kind not in KINDS:
        problems.append(f"kind {check.kind!r} is not one of {', '.join(KINDS)}")
    for version, text in (("FMI 2.0", check.fmi2), ("FMI 3.0", check.fmi3)):
        if not text.strip():
            problems.append(f"no {version} clause (write 'no clause: ...' and why, where none applies)")
    if not (check.fails or check.warns or check.skips).strip():
        problems.append("no level rule: say when it fails, warns or skips")
    return problems


def static_rule(name, **declaration):
    """Declare a rule of the modelDescription: ``function(description)`` -> [problem]."""
    return lambda function: Check(name, "static", run=function, **declaration)


def behaviour_check(name, kind="behaviour", **declaration):
    """Declare a check run in a process of its own: ``function(unzip_dir, md)`` -> a verdict
    (``passed``, ``skipped``...) or a raised ``Finding`` / ``Questionable``. ``kind`` is
    what the reports call it (binary exports loads the binary but runs none of it: static)."""
    return lambda function: Check(name, kind, run=function, **declaration)


# ------------------------------------------------------------------------------ verdicts
class Finding(Exception):
    """A check's failure: the message is the finding's detail; ``info`` what else was seen.
    ``level`` is "fail" (a clause of the standard is violated) or "warn" (Questionable)."""

    level = "fail"

    def __init__(self, detail, info=()):
        super().__init__(detail)
        self.info = list(info)


class Questionable(Finding):
    """A finding that no "shall" of the standard backs: legal but questionable, a warning."""

    level = "warn"


def failed(detail, info=()):
    return {"status": "fail", "detail": detail, "info": list(info)}


def warned(detail, info=()):
    return {"status": "warn", "detail": detail, "info": list(info)}


def passed(detail="", info=()):
    return {"status": "pass", "detail": detail, "info": list(info)}


def skipped(detail):
    return {"status": "skip", "detail": detail, "info": []}
