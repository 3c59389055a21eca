"""The repository stands alone, and docs/model.md is what the code points at.

- No file of the repository's folders points outside it: no section of a document that is not
  in the repository, no numbered issue of a tracker a reader of the code cannot see.
- Every section of docs/model.md that the code, the tests or the docs point at (by
  ``docs/model.md#`` and the section's anchor) is a heading of docs/model.md, and every link
  in docs/model.md reaches a file of the repository, with the function or class its label
  names defined in it.
- The values docs/model.md quotes (the vehicle, the gains, parameters named) are the
  defaults of auv_core/parameters.py.
- The README's documentation list links docs/model.md.
"""

import re
from pathlib import Path

import pytest

REPOSITORY = Path(__file__).resolve().parent.parent
#: The folders the repository's own text lives in (README.md is checked beside them).
FOLDERS = ("orchestrate", "fmu_src", "plant_fmu", "controller_fmu", "ssp", "tests", "docs", "benchmarks")
MODEL_DOC = REPOSITORY / "docs" / "model.md"

#: Pointers that mean nothing to a reader of this repository: a section of a document kept
#: outside it, that document's path, a tracker's issue number. The character classes (and the
#: split strings below) keep this file from matching itself.
OUTSIDE_POINTERS = re.compile(r"\b[s]pec\s+sections?\b|shared/[s]pec|\b[Ii]ssues?\s+#?\d")
MODEL_ANCHOR = re.compile(r"(?:docs/)?model\.md#([A-Za-z0-9_-]+)")
MARKDOWN_LINK = re.compile(r"\[(?P<label>[^\]]*)\]\((?P<target>[^)\s]+)\)")
HEADING = re.compile(r"^#{1,6}\s+(?P<title>.+?)\s*#*\s*$", re.MULTILINE)
FENCE = re.compile(r"^```.*?^```", re.MULTILINE | re.DOTALL)


def repository_texts():
    """(path, text) of every text file in FOLDERS and of README.md; binaries are skipped."""
    paths = [REPOSITORY / "README.md"]
    for folder in FOLDERS:
        paths += sorted(path for path in (REPOSITORY / folder).rglob("*")
                        if path.is_file() and "__pycache__" not in path.parts)
    for path in paths:
        try:
            yield path, path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue


def github_anchor(title):
    """The anchor GitHub gives a heading: a link's text kept, lower case, punctuation but
    hyphens and underscores dropped, spaces to hyphens."""
    title = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", title)
    return re.sub(r"[^\w\- ]", "", title.strip().lower()).replace(" ", "-")


def model_anchors():
    return {github_anchor(match["title"]) for match in HEADING.finditer(FENCE.sub("", MODEL_DOC.read_text()))}


def test_github_anchor_follows_githubs_rule():
    assert github_anchor("Path-following errors") == "path-following-errors"
    assert github_anchor("Gains and region of validity") == "gains-and-region-of-validity"
    assert github_anchor("The `saturated` set, (not) the paper's") == "the-saturated-set-not-the-papers"
    assert github_anchor("`noise_slot` and [links](x.md)") == "noise_slot-and-links"


def test_no_file_points_outside_the_repository():
    hits = [f"{path.relative_to(REPOSITORY)}:{text.count(chr(10), 0, match.start()) + 1}: {match.group(0)!r}"
            for path, text in repository_texts() for match in OUTSIDE_POINTERS.finditer(text)]
    assert not hits, ("pointers outside the repository (say the reason, or point into docs/model.md):\n"
                      + "\n".join(hits))


def test_the_pattern_of_outside_pointers_catches_each_form():
    spec, issue = "spec", "issue"
    for text in (f"({spec} section 2)", f"{spec}\nsections 2-4", f"../shared/{spec}/x.md", f"({issue} 13)",
                 f"{issue.title()} 11: the FMUs", f"{issue}s 3 and 4", f"{issue} #7"):
        assert OUTSIDE_POINTERS.search(text), text
    for text in ("the FMI specification, section 2.2", f"an {issue} of timing", "docs/model.md#noise",
                 f"{spec}_from_file_location"):
        assert not OUTSIDE_POINTERS.search(text), text


def test_every_model_md_anchor_the_repository_names_is_a_heading_of_model_md():
    anchors = model_anchors()
    referenced = {}
    for path, text in repository_texts():
        if path.suffix == ".md" and path.parent == MODEL_DOC.parent and path != MODEL_DOC:
            names = MODEL_ANCHOR.finditer(text)  # docs link it as model.md#...
        elif path == MODEL_DOC:
            names = re.finditer(r"\]\(#([A-Za-z0-9_-]+)\)", text)  # its own links
        else:
            names = re.finditer(r"docs/model\.md#([A-Za-z0-9_-]+)", text)
        for match in names:
            referenced.setdefault(match.group(1), []).append(str(path.relative_to(REPOSITORY)))
    assert len(referenced) >= 10, "the code should point into docs/model.md by its sections"
    missing = {anchor: sorted(set(paths)) for anchor, paths in referenced.items() if anchor not in anchors}
    assert not missing, f"anchors that are no heading of docs/model.md (headings give {sorted(anchors)}): {missing}"


def defines(source, name):
    """True if the Python ``source`` defines ``name``: a function, a method, a class or a
    module-level name."""
    return re.search(rf"^\s*(?:def|class)\s+{name}\b|^{name}\s*[=:]", source, re.MULTILINE) is not None


def test_every_link_of_model_md_reaches_the_file_and_the_function_its_label_names():
    text = MODEL_DOC.read_text()
    links = list(MARKDOWN_LINK.finditer(text))
    code_links = [link for link in links if link["target"].startswith("../")]
    assert len(code_links) >= 40, "every equation links the function that computes it"
    problems = []
    for link in links:
        target = link["target"]
        if target.startswith(("#", "http://", "https://")):
            continue
        path = (MODEL_DOC.parent / target.split("#")[0]).resolve()
        if not path.exists():
            problems.append(f"{link.group(0)}: no {path.relative_to(REPOSITORY)}")
            continue
        label = link["label"].strip("`")
        if path.suffix == ".py" and label != path.name and re.fullmatch(r"[A-Za-z_]\w*\.[A-Za-z_]\w*", label):
            name = label.split(".")[1]
            if not defines(path.read_text(), name):
                problems.append(f"{link.group(0)}: {path.relative_to(REPOSITORY)} defines no {name}")
    assert not problems, "\n".join(problems)


@pytest.mark.parametrize("source, name, expected", [
    ("def kinematics(u, v):\n    pass\n", "kinematics", True),
    ("class PathPoint(tuple):\n", "PathPoint", True),
    ("PathPoint = namedtuple('PathPoint', 'x y')\n", "PathPoint", True),
    ("class A:\n    def advance_law(self, step):\n", "advance_law", True),
    ("    return kinematics(u, v)\n", "kinematics", False),
    ("def kinematics_constants(p):\n", "kinematics", False),
])
def test_defines_tells_a_definition_from_a_use(source, name, expected):
    assert defines(source, name) is expected


def model_sections():
    """{heading title: its text up to the next heading} of docs/model.md."""
    parts = re.split(r"^#{1,6}\s+(.+?)\s*$", MODEL_DOC.read_text(), flags=re.MULTILINE)
    return dict(zip(parts[1::2], parts[2::2]))


def stated_values(text):
    """{name: value} of every "a = b = 0.4" in ``text``: each name left of the number."""
    values = {}
    for match in re.finditer(r"((?:\b[A-Za-z_]\w* = )+)(-?\d+(?:\.\d+)?)\b", re.sub(r"\s+", " ", text)):
        for name in match.group(1).split(" = ")[:-1]:
            values[name] = float(match.group(2))
    return values


def test_stated_values_reads_chains_and_ignores_expressions():
    assert stated_values("gains k3 = k4 = 0.4 1/s, k7 =\n500 N m s/rad; q_bar = (k3 + k5) e") == {
        "k3": 0.4, "k4": 0.4, "k7": 500.0}


def test_the_values_model_md_quotes_are_the_defaults_of_parameters_py():
    """The vehicle's table, the SP and backstepping gains and every parameter quoted by name
    in docs/model.md, against auv_core.parameters (whose descriptions name the backstepping
    gains' symbols, "k_1: ...")."""
    from auv_core import parameters

    defaults = parameters.defaults(*parameters.ALL_TABLES)
    sections, text = model_sections(), MODEL_DOC.read_text()
    table = [line for line in sections["Kinetics"].splitlines() if line.startswith("| ")]
    names = [cell.strip() for cell in table[0].strip("|").split("|")]
    quoted = {name: float(cell.split()[0]) for name, cell in zip(names, table[1].strip("|").split("|"))}
    assert len(quoted) == 15 and all(value == getattr(defaults, name) for name, value in quoted.items()), quoted

    sp = stated_values(sections["Gains and region of validity"])
    sp_names = {p.name for p in parameters.SP_GAINS}
    assert sp_names <= set(sp), f"docs/model.md leaves out {sorted(sp_names - set(sp))}"
    assert {name: sp[name] for name in sp_names} == {name: getattr(defaults, name) for name in sp_names}

    symbols = {p.description.split(":")[0]: p.name for p in parameters.BACKSTEPPING_GAINS}
    backstepping = {symbols[name]: value for name, value in stated_values(sections["Backstepping baseline"]).items()
                    if name in symbols}
    assert set(backstepping) == set(symbols.values())
    assert backstepping == {name: getattr(defaults, name) for name in symbols.values()}

    by_name = {match[1]: float(match[2]) for match in re.finditer(r"`(\w+)`[, ]*\(?(-?\d+(?:\.\d+)?)", text)
               if hasattr(defaults, match[1])}
    assert len(by_name) >= 4 and by_name == {name: getattr(defaults, name) for name in by_name}


def test_the_readme_links_docs_model_md():
    readme = (REPOSITORY / "README.md").read_text()
    documentation = readme.split("## Documentation", 1)[1].split("\n## ", 1)[0]
    assert "](docs/model.md)" in documentation
