"""Markdown tables of an FMU's interface, read from its modelDescription: the inputs, the
outputs and the parameters with type, unit, start value, range and description, and the
binary platforms the archive carries. For documents that must not type them by hand
(docs/drop-in.md). Any FMI 2.0 / 3.0 FMU."""

import zipfile

from fmpy import read_model_description

from .platforms import carried_platforms, carries_c_sources
from .variables import variable_unit

SECTIONS = (("input", "Inputs"), ("output", "Outputs"), ("parameter", "Parameters"),
            ("calculatedParameter", "Calculated parameters"))


def cell(text):
    return str(text).replace("|", "\\|").replace("\n", " ")


def value_range(variable):
    low, high = variable.min, variable.max
    if low is None and high is None:
        return ""
    return f"[{low if low is not None else '-inf'}, {high if high is not None else 'inf'}]"


def interface_tables(fmu_path, heading_level=4):
    """The markdown of the FMU's variables, one table per causality it has."""
    md = read_model_description(str(fmu_path))
    parts = []
    for causality, title in SECTIONS:
        variables = [v for v in md.modelVariables if v.causality == causality]
        if not variables:
            continue
        rows = ["| name | type | unit | start | range | description |", "|---|---|---|---|---|---|"]
        for v in variables:
            start, unit = "" if v.start is None else v.start, variable_unit(v) or ""
            rows.append(f"| `{v.name}` | {v.type} | {cell(unit)} | {cell(start)} | {value_range(v)} | "
                        f"{cell(v.description or '')} |")
        parts.append(f"{'#' * heading_level} {title} ({len(variables)})\n\n" + "\n".join(rows))
    return "\n\n".join(parts)


def platforms_table(fmus):
    """A table: for each FMU (name -> path), its FMI version and the binary folders it carries."""
    rows = ["| FMU | FMI | binaries (platform folders) | C sources |", "|---|---|---|---|"]
    for name, path in fmus.items():
        md = read_model_description(str(path))
        with zipfile.ZipFile(path) as archive:
            names = archive.namelist()
        folders = carried_platforms(names, md.coSimulation.modelIdentifier)
        sources = "yes" if carries_c_sources(names) else "no"
        rows.append(f"| `{name}.fmu` | {md.fmiVersion} | {', '.join(folders)} | {sources} |")
    return "\n".join(rows)
