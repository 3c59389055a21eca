"""Read an SSP system: an ``.ssp`` archive or a folder holding ``SystemStructure.ssd``.

The reader trusts nothing it is given: the archive and every FMU it names are checked by
``orchestrate.extraction`` (entries may not leave the extraction folder, sizes are limited, one
budget for the SSP and the FMUs inside it), XML may not carry a DTD or entities, and the SSD
and SSV files must pass the SSP 1.0 schemas shipped with fmpy. No name from the SSD becomes
a path: the archive goes to a scratch folder of ``orchestrate.scratch``. What it returns is plain data (``System``); checking the system against
the FMUs' model descriptions is ``orchestrate.master.plan``'s job.
"""

import math
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

from fmpy.model_description import read_model_description
from lxml import etree

from ..extraction import ExtractionBudget, extract_archive, inspect_archive
from ..errors import OrchestrateError, one_line
from ..scratch import scratch_folder
from ..unit_conversion import BASE_UNITS, Unit, checked_unit
from .schema import (ALTERNATIVE_SETS_ANNOTATION, EXPERIMENT_ANNOTATION, FMU_TYPE, ISOLATION_ANNOTATION, NS, REMOTE_ANNOTATION,
                     PARAMETER_SET_TYPE, SSD_NAME, parse_xml, q, validate)

VALUE_TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration", "Binary")


@dataclass
class Connector:
    name: str
    kind: str
    type_name: str = None  # None: the SSD leaves it to the FMU
    unit: str = None


@dataclass
class ParameterValue:
    name: str          # as written in the parameter set (prefix removed)
    type_name: str
    value: object
    unit: str = None


@dataclass
class ParameterSet:
    name: str
    origin: str        # the .ssv file, or "inline" and where
    element: str       # None: bound at system level (names are "component.variable")
    values: list
    from_user: bool = False  # a file given to a run (--parameter-file), not the system's own


@dataclass
class Component:
    name: str
    source: str
    fmu_path: Path
    connectors: dict   # name -> Connector, in SSD order
    #: SSP 1.0's ssd:Component implementation: "any", "ModelExchange" or "CoSimulation"
    implementation: str = "any"
    isolated: bool = False  # our annotation asks for a worker process of its own (ISOLATION_ANNOTATION)
    remote: tuple = None    # (address, token file or None): served there (REMOTE_ANNOTATION)


@dataclass
class Connection:
    start_element: str
    start_connector: str
    end_element: str
    end_connector: str
    factor: float = 1.0
    offset: float = 0.0
    suppress_unit_conversion: bool = False

    @property
    def start(self):
        return f"{self.start_element}.{self.start_connector}"

    @property
    def end(self):
        return f"{self.end_element}.{self.end_connector}"


@dataclass
class System:
    name: str
    ssd_path: Path
    components: dict                 # name -> Component, in SSD order
    connections: list
    units: dict                      # name -> Unit declared in the SSD
    parameter_sets: list             # every binding, in the order SSP applies them
    alternative_sets: list = None    # unbound sets a component lists (--parameter-set)
    start_time: float = None
    stop_time: float = None
    step_size: float = None
    description: str = ""

    def parameter_set_names(self):
        """The names ``--parameter-set`` accepts: the bound sets', then the alternatives'."""
        return list(dict.fromkeys(s.name for s in self.parameter_sets + (self.alternative_sets or [])))


# ------------------------------------------------------------------------------ opening
@contextmanager
def open_system(path):
    """Yield the ``System`` at ``path`` (archive or folder); an archive is extracted to a
    scratch folder that lives as long as the context. The archive and the FMUs the SSD names
    share one extraction budget (orchestrate.extraction): an FMU that would expand past the
    limits is refused here, before anything runs."""
    path = Path(path)
    if not path.exists():
        raise OrchestrateError(f"{path}: no such SSP archive or folder")
    budget = ExtractionBudget()
    if path.is_file() and path.suffix.lower() == ".fmu":
        inspect_archive(path, budget, kind="FMU")
        yield single_fmu_system(path)
        return
    if path.is_dir():
        yield inspected(read_ssd(path / SSD_NAME, path), budget, f"{path}/")
        return
    with scratch_folder("ssp") as scratch:
        extract_archive(path, scratch, budget, kind="SSP archive")
        yield inspected(read_ssd(scratch / SSD_NAME, scratch, label=path), budget, f"{path}!")


def single_fmu_system(path):
    """The system of one FMU, as ``fmpy simulate`` runs it: a component named by its model
    identifier, every input and output a connector (so recorded), no connections, the
    FMU's own default experiment and start values."""
    try:
        md = read_model_description(str(path), validate=False)
    except Exception as error:  # fmpy raises plain Exceptions for bad FMUs
        raise OrchestrateError(f"{path}: not a readable FMU: {one_line(error)}") from None
    interface = md.coSimulation or md.modelExchange
    if interface is None:
        raise OrchestrateError(f"{path}: the FMU declares neither co-simulation nor model exchange")
    name = interface.modelIdentifier
    connectors = {v.name: Connector(v.name, v.causality) for v in md.modelVariables
                  if v.causality in ("input", "output")}
    return System(name=name, ssd_path=None, components={name: Component(name, path.name, path, connectors)},
                  connections=[], units={}, parameter_sets=[], alternative_sets=[],
                  description=f"the FMU {path.name} alone (its inputs and outputs recorded)")


def inspected(system, budget, where):
    """``system`` after checking each FMU file it names (once per file) against ``budget``."""
    seen = set()
    for component in system.components.values():
        if component.fmu_path is not None and component.fmu_path not in seen:
            seen.add(component.fmu_path)
            inspect_archive(component.fmu_path, budget, f"{where}{component.source}", kind="FMU")
    return system


# ------------------------------------------------------------------------------ SSD
def read_ssd(ssd_path, root, label=None):
    """Read and check one SSD; ``root`` is the folder relative sources resolve in."""
    label = Path(label or ssd_path)
    where = f"{label}" if ssd_path.name == label.name else f"{label}!{ssd_path.name}"
    if not ssd_path.is_file():
        raise OrchestrateError(f"{label}: no {SSD_NAME} found")
    tree = parse_xml(ssd_path, where)
    validate(tree, "SystemStructureDescription.xsd", where)
    document = tree.getroot()
    system_element = document.find(q("ssd", "System"))
    units = read_units(document.find(q("ssd", "Units")), where)

    components = {}
    for element in system_element.iterfind(f"{q('ssd', 'Elements')}/*"):
        component = read_component(element, root, where)
        if component.name in components:
            raise OrchestrateError(f"{where}: two elements are named '{component.name}'")
        components[component.name] = component

    connections = [read_connection(element, components, where)
                   for element in system_element.iterfind(f"{q('ssd', 'Connections')}/{q('ssd', 'Connection')}")]

    # components first: SSP gives bindings on a higher level precedence over lower ones
    parameter_sets, alternative_sets = [], []
    for element in system_element.iterfind(f"{q('ssd', 'Elements')}/{q('ssd', 'Component')}"):
        parameter_sets += read_bindings(element, element.get("name"), root, where, components)
        alternative_sets += read_alternatives(element, root, where, components, element.get("name"))
    parameter_sets += read_bindings(system_element, None, root, where, components)
    alternative_sets += read_alternatives(document.find(q("ssd", "DefaultExperiment")), root, where, components)
    system = System(name=document.get("name"), ssd_path=ssd_path, components=components,
                    connections=connections, units=units, parameter_sets=parameter_sets,
                    alternative_sets=alternative_sets, description=document.get("description") or "")
    read_default_experiment(document.find(q("ssd", "DefaultExperiment")), system, where)
    return system


def read_units(units_element, where):
    units = {}
    if units_element is None:
        return units
    for element in units_element.iterfind(q("ssc", "Unit")):
        base = element.find(q("ssc", "BaseUnit"))
        exponents = tuple(int(base.get(key, "0")) for key in BASE_UNITS)
        unit = Unit(element.get("name"), exponents, float(base.get("factor", "1")), float(base.get("offset", "0")))
        units[unit.name] = checked_unit(unit, f"{where}: Units")
    return units


def read_component(element, root, where):
    name = element.get("name")
    if element.tag != q("ssd", "Component"):
        raise OrchestrateError(f"{where}: element '{name}' is a {etree.QName(element).localname}; "
                               "only FMU components are supported")
    kind = element.get("type", FMU_TYPE)
    if kind != FMU_TYPE:
        raise OrchestrateError(f"{where}: component '{name}' has type '{kind}'; only FMUs "
                               f"({FMU_TYPE}) are supported")
    source = element.get("source")
    fmu_path = resolve_source(root, source, where, f"component '{name}'")
    remote = remote_asked(element, where)
    if remote and not fmu_path.is_file():  # the server sends its modelDescription.xml
        fmu_path = None
    elif not fmu_path.is_file():
        raise OrchestrateError(f"{where}: component '{name}': source '{source}' not found")
    connectors = {}
    for connector_element in element.iterfind(f"{q('ssd', 'Connectors')}/{q('ssd', 'Connector')}"):
        connector = read_connector(connector_element)
        if connector.name in connectors:
            raise OrchestrateError(f"{where}: component '{name}' has two connectors named '{connector.name}'")
        connectors[connector.name] = connector
    return Component(name, source, fmu_path, connectors, element.get("implementation", "any"),
                     isolation_asked(element, where), remote)


def annotations_of(element, annotation_type):
    """The children of ``element``'s annotations of type ``annotation_type``."""
    for annotation in element.iterfind(f"{q('ssd', 'Annotations')}/{q('ssc', 'Annotation')}"):
        if annotation.get("type") == annotation_type:
            yield from annotation


def remote_asked(element, where):
    """(address, token file or None) where a component's annotation says it is served:
    ``<ssc:Annotation type="org.auv-cosim.remote"><Remote address="HOST:PORT"
    tokenFile="..."/></ssc:Annotation>``; None without one."""
    for child in annotations_of(element, REMOTE_ANNOTATION):
        if etree.QName(child).localname == "Remote":
            address = child.get("address")
            if not address:
                raise OrchestrateError(f"{where}: component '{element.get('name')}': {REMOTE_ANNOTATION} "
                                       f"annotation: <Remote> has no address (HOST:PORT)")
            return address, child.get("tokenFile")
    return None


def isolation_asked(element, where):
    """Whether a component's annotations ask to run it isolated:
    ``<ssc:Annotation type="org.auv-cosim.isolation"><Isolation process="own"/></ssc:Annotation>``
    (process="shared": in the master's process, the default)."""
    for annotation in element.iterfind(f"{q('ssd', 'Annotations')}/{q('ssc', 'Annotation')}"):
        if annotation.get("type") != ISOLATION_ANNOTATION:
            continue
        for child in annotation:
            if etree.QName(child).localname == "Isolation":
                process = child.get("process", "own")
                if process not in ("own", "shared"):
                    raise OrchestrateError(f"{where}: component '{element.get('name')}': {ISOLATION_ANNOTATION} "
                                           f"annotation: process '{process}' is neither 'own' nor 'shared'")
                return process == "own"
    return False


def resolve_source(root, source, where, what):
    relative = PurePosixPath(source)
    if "://" in source or relative.is_absolute() or ".." in relative.parts:
        raise OrchestrateError(f"{where}: {what}: source '{source}' must be a path inside the SSP")
    return Path(root).joinpath(*relative.parts)


def read_connector(element):
    type_name = unit = None
    for child in element:
        local = etree.QName(child).localname
        if child.tag.startswith(f"{{{NS['ssc']}}}") and local in VALUE_TYPES:
            type_name = local
            unit = child.get("unit")
    return Connector(element.get("name"), element.get("kind"), type_name, unit)


def read_connection(element, components, where):
    start_element, end_element = element.get("startElement"), element.get("endElement")
    start_connector, end_connector = element.get("startConnector"), element.get("endConnector")
    text = f"{start_element}.{start_connector} -> {end_element}.{end_connector}"
    for element_name, connector_name in ((start_element, start_connector), (end_element, end_connector)):
        if element_name is None:
            raise OrchestrateError(f"{where}: connection {text}: connections to system "
                                   "connectors are not supported")
        if element_name not in components:
            raise OrchestrateError(f"{where}: connection {text}: no element named '{element_name}'")
        if connector_name not in components[element_name].connectors:
            raise OrchestrateError(f"{where}: connection {text}: element '{element_name}' has no "
                                   f"connector '{connector_name}'")
    connection = Connection(start_element, start_connector, end_element, end_connector,
                            suppress_unit_conversion=element.get("suppressUnitConversion") in ("true", "1"))
    transformation = element.find(q("ssc", "LinearTransformation"))
    for other in ("BooleanMappingTransformation", "IntegerMappingTransformation",
                  "EnumerationMappingTransformation"):
        if element.find(q("ssc", other)) is not None:
            raise OrchestrateError(f"{where}: connection {text}: {other} is not supported "
                                   "(only LinearTransformation)")
    if transformation is not None:
        connection.factor = float(transformation.get("factor", "1"))
        connection.offset = float(transformation.get("offset", "0"))
    return connection


def read_default_experiment(element, system, where):
    if element is None:
        return
    for attribute, key in (("startTime", "start_time"), ("stopTime", "stop_time")):
        if element.get(attribute) is not None:
            setattr(system, key, float(element.get(attribute)))
    for annotation in element.iterfind(f"{q('ssd', 'Annotations')}/{q('ssc', 'Annotation')}"):
        if annotation.get("type") != EXPERIMENT_ANNOTATION:
            continue
        for child in annotation:
            if child.get("stepSize") is not None:
                try:
                    system.step_size = float(child.get("stepSize"))
                except ValueError:
                    raise OrchestrateError(f"{where}: DefaultExperiment annotation: stepSize "
                                           f"'{child.get('stepSize')}' is not a number") from None


# ------------------------------------------------------------------------------ parameters
def read_bindings(owner, element_name, root, where, components):
    """The parameter sets bound to ``owner`` (the system, or one component)."""
    sets = []
    for binding in owner.iterfind(f"{q('ssd', 'ParameterBindings')}/{q('ssd', 'ParameterBinding')}"):
        kind = binding.get("type", PARAMETER_SET_TYPE)
        owner_text = f"component '{element_name}'" if element_name else "system"
        if kind != PARAMETER_SET_TYPE:
            raise OrchestrateError(f"{where}: {owner_text}: parameter binding of type '{kind}' "
                                   f"is not supported (only {PARAMETER_SET_TYPE})")
        if binding.find(q("ssd", "ParameterMapping")) is not None:
            raise OrchestrateError(f"{where}: {owner_text}: ParameterMapping is not supported")
        prefix = binding.get("prefix", "")
        source = binding.get("source")
        inline = binding.find(q("ssd", "ParameterValues"))
        if source:
            parameter_set = read_ssv(root, source, where, f"{owner_text}: parameter binding")
            origin = source
        elif inline is not None and inline.find(q("ssv", "ParameterSet")) is not None:
            parameter_set = inline.find(q("ssv", "ParameterSet"))
            origin = f"inline in {where}"
            # the SSD schema (XSD 1.0) lets inline content through unchecked
            validate(etree.ElementTree(parameter_set), "SystemStructureParameterValues.xsd", origin)
        else:
            raise OrchestrateError(f"{where}: {owner_text}: parameter binding has neither a source "
                                   "nor inline ssv:ParameterSet")
        sets.append(parameter_set_of(parameter_set, prefix, origin, element_name))
    return sets


def read_ssv(root, source, where, what):
    """The ssv:ParameterSet element of the .ssv file ``source``, checked against the schema."""
    path = resolve_source(root, source, where, what)
    ssv_label = f"{where} -> {source}"
    if not path.is_file():
        raise OrchestrateError(f"{where}: {what} source '{source}' not found")
    return checked_ssv(path, ssv_label)


def checked_ssv(path, label):
    """The ssv:ParameterSet root of the .ssv file ``path``, after the schema's check."""
    parameter_set = parse_xml(path, label).getroot()
    validate(parameter_set, "SystemStructureParameterValues.xsd", label)
    return parameter_set


def read_parameter_file(path):
    """The ParameterSet of an SSP parameter set file (.ssv) given to a run, checked against
    the schema; its names are "component.variable" (or a variable only one component has)."""
    path = Path(path)
    if not path.is_file():
        raise OrchestrateError(f"parameter file {path}: no such file")
    read = parameter_set_of(checked_ssv(path, f"parameter file {path}"), "", f"parameter file {path}", None)
    read.from_user = True
    return read


def parameter_set_of(parameter_set, prefix, origin, element_name):
    """A ParameterSet of an ssv:ParameterSet element. One that sets a parameter twice is
    refused: SSP orders only bindings (the later one wins), not the values of one set, so
    which of the two applies would be the reader's whim."""
    values, lines = [], {}
    for element in parameter_set.iterfind(f"{q('ssv', 'Parameters')}/{q('ssv', 'Parameter')}"):
        value = read_parameter(element, prefix, f"{origin}")
        if value.name in lines:
            first = next(v for v in values if v.name == value.name)
            raise OrchestrateError(f"{origin}: parameter set '{parameter_set.get('name')}' sets '{value.name}' "
                                   f"twice ({first.value!r} on line {lines[value.name]}, {value.value!r} on "
                                   f"line {element.sourceline}): set each parameter once")
        lines[value.name] = element.sourceline
        values.append(value)
    return ParameterSet(parameter_set.get("name"), origin, element_name, values)


def read_alternatives(owner, root, where, components, element_name=None):
    """The unbound parameter sets our annotation lists (SSP applies only bindings; these are
    applied by name on request, see select_parameter_sets): on the DefaultExperiment, each
    entry naming its component, or (archives written before) on the component
    ``element_name`` itself."""
    sets = []
    if owner is None:
        return sets
    for annotation in owner.iterfind(f"{q('ssd', 'Annotations')}/{q('ssc', 'Annotation')}"):
        if annotation.get("type") != ALTERNATIVE_SETS_ANNOTATION:
            continue
        for listed in annotation.iterfind("ParameterSets/ParameterSet"):
            component, source = element_name or listed.get("component"), listed.get("source")
            if component not in components or source is None:
                raise OrchestrateError(f"{where}: {ALTERNATIVE_SETS_ANNOTATION} entry without a source or a "
                                       f"component of the system (component {component!r}, source {source!r})")
            parameter_set = read_ssv(root, source, where, f"component '{component}': parameter set")
            sets.append(parameter_set_of(parameter_set, "", source, component))
    return sets


def read_parameter(element, prefix, origin):
    name = element.get("name")
    if prefix and name.startswith(prefix):
        name = name[len(prefix):]
    value_element = next(child for child in element
                         if etree.QName(child).localname in VALUE_TYPES)
    type_name = etree.QName(value_element).localname
    text = value_element.get("value")
    if type_name == "Real":
        value = float(text)
        if not math.isfinite(value):
            raise OrchestrateError(f"{origin}: parameter '{name}' = {text} is not finite")
    elif type_name == "Integer":
        value = int(text)
    elif type_name == "Boolean":
        value = text in ("true", "1")
    elif type_name in ("String", "Enumeration"):
        value = text  # an Enumeration by its item's name (the FMU's type maps it to a number)
    else:
        raise OrchestrateError(f"{origin}: parameter '{name}': {type_name} values are not supported")
    return ParameterValue(name, type_name, value, value_element.get("unit"))


def select_parameter_sets(system, name):
    """The parameter sets to apply, in order, as SSP 1.0 says (ssd:ParameterBinding, in
    SystemStructureDescription.xsd: "More than one ParameterBinding can be supplied, in which
    case all of the parameters found will be used ..., with parameter values in
    ParameterBinding sources appearing at a succeeding position in the element order taking
    priority over prior sources at the same hierarchy level"; "bindings at a system level
    take precedence over bindings at a sub-system or component level"): every binding of
    every component in element order, then the system's, applied one after the other.

    ``name`` also applies the unbound set of that name each component lists
    (``org.auv-cosim.parameter-sets``, what our writer puts beside the one bound default),
    right after that component's bindings, so it takes priority over them and the system's
    bindings still over it. A ``name`` that neither a binding nor an alternative has is an
    error; naming a bound set changes nothing (it applies anyway)."""
    if name is not None and name not in system.parameter_set_names():
        available = ", ".join(system.parameter_set_names()) or "none"
        raise OrchestrateError(f"parameter set '{name}' does not exist in system "
                               f"'{system.name}' (available: {available})")
    chosen = [s for s in (system.alternative_sets or []) if name is not None and s.name == name]
    ordered = []
    for element in list(system.components) + [None]:
        ordered += [s for s in system.parameter_sets if s.element == element]
        ordered += [s for s in chosen if s.element == element]
    return ordered
