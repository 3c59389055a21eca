"""The modelDescription of a TableSlave: pythonfmu's own, completed with what it leaves out.

pythonfmu writes the variables' names, causalities, variabilities and start values; this
adds a GUID that is a hash of the FMU's sources (same sources, same GUID), the model's
description, the UnitDefinitions of the units used, each variable's unit and range, and a
ModelStructure that says which inputs each output depends on.
"""

import hashlib
import uuid
from pathlib import Path
from xml.etree.ElementTree import Element, SubElement

from .unit_definitions import UNITS


def completed(root, slave):
    """pythonfmu's modelDescription ``root`` of ``slave`` (a TableSlave), completed; returns it."""
    root.set("guid", source_guid(slave.resources))
    root.attrib.pop("generationDateAndTime", None)
    if getattr(type(slave), "description", None):
        root.set("description", type(slave).description)
    add_unit_definitions(root, slave.variables)
    complete_variables(root, slave.variables)
    write_model_structure(root, slave.variables)
    return root


def source_guid(resources):
    """A GUID that is a hash of the Python sources under ``resources`` (an FMU's resources
    folder; None: the current folder): same sources, same GUID."""
    digest = hashlib.sha256()
    folder = Path(resources or ".")
    for path in sorted(folder.rglob("*.py")):
        if "__pycache__" in path.parts:
            continue
        digest.update(path.relative_to(folder).as_posix().encode())
        digest.update(b"\0")
        digest.update(path.read_bytes())
    return "{" + str(uuid.UUID(bytes=digest.digest()[:16], version=5)) + "}"


def add_unit_definitions(root, variables):
    used = sorted({v.unit for v in variables if v.unit})
    if not used:
        return
    unit_definitions = Element("UnitDefinitions")
    for name in used:
        unit = SubElement(unit_definitions, "Unit", name=name)
        SubElement(unit, "BaseUnit", UNITS[name].base_unit_attributes())
    position = list(root).index(root.find("CoSimulation")) + 1
    root.insert(position, unit_definitions)


def complete_variables(root, variables):
    """Each ScalarVariable's unit and range; no start for a calculated parameter."""
    by_name = {v.name: v for v in variables}
    for element in root.find("ModelVariables"):
        variable = by_name[element.get("name")]
        type_element = element[0]
        if variable.causality == "calculatedParameter":
            type_element.attrib.pop("start", None)
        if variable.unit:
            type_element.set("unit", variable.unit)
        if variable.min is not None and variable.type_name == "Real":
            type_element.set("min", repr(float(variable.min)))
        if variable.max is not None and variable.type_name == "Real":
            type_element.set("max", repr(float(variable.max)))
        if variable.type_name == "Integer":
            if variable.min is not None:
                type_element.set("min", str(int(variable.min)))
            if variable.max is not None:
                type_element.set("max", str(int(variable.max)))


def write_model_structure(root, variables):
    """Outputs with the inputs each depends on (``Variable.depends_on``), and InitialUnknowns."""
    index = {v.name: i + 1 for i, v in enumerate(variables)}
    structure = root.find("ModelStructure")
    for child in list(structure):
        structure.remove(child)
    outputs = [v for v in variables if v.causality == "output"]
    if outputs:
        element = SubElement(structure, "Outputs")
        for variable in outputs:
            dependencies = " ".join(str(index[name]) for name in variable.depends_on)
            attributes = {"index": str(index[variable.name]), "dependencies": dependencies}
            if dependencies:
                attributes["dependenciesKind"] = " ".join("dependent" for _ in variable.depends_on)
            SubElement(element, "Unknown", attributes)
    initial_unknowns = [v for v in variables if v.causality in ("output", "calculatedParameter")]
    if initial_unknowns:
        element = SubElement(structure, "InitialUnknowns")
        # No dependencies attribute: in initialization an output may depend on any
        # parameter or input, which is what this (conservative, true) form says.
        for variable in initial_unknowns:
            SubElement(element, "Unknown", {"index": str(index[variable.name])})
