"""Write SSP 1.0 systems from FMUs: the SSD from the FMUs' model descriptions and a list of
connections, an SSV per parameter set and component, and the ``.ssp`` archive
(SystemStructure.ssd at the root, FMUs and .ssv files under ``resources/``).

What is written is meant to run unchanged in other engines, so it keeps to what they read:
- connectors are the FMUs' inputs and outputs, typed, with the FMU's unit, and every unit
  used is declared in the SSD's ``Units`` with its SI base-unit exponents;
- each component binds exactly one parameter set, the default (the first named), with
  unprefixed variable names (libcosim reads no system-level bindings). SSP 1.0 applies every
  binding of an element, a later one taking priority (ssd:ParameterBinding), and engines
  read several bindings differently (libcosim applies the first, OMSimulator all in turn),
  so one binding means the same vehicle everywhere. The other named sets are in the archive
  as unbound .ssv files, listed in the component's ``org.auv-cosim.parameter-sets``
  annotation: ``orchestrate run --parameter-set NAME`` applies the one named over the
  default; other engines run the default;
- the step size sits in DefaultExperiment twice, as SSP 1.0 has no attribute for it: in our
  own annotation and in the ``osp:FixedStepAlgorithm`` annotation libcosim reads; the system
  carries OMSimulator's ``oms:SimulationInformation`` (a fixed-step master), without which
  OMSimulator refuses to import the SSD;
- an Enumeration connector names its enumeration (``<ssc:Enumeration name=...>``, which SSP
  1.0 requires), declared with its items in the SSD's ``Enumerations``.

Everything is checked before anything is written: connector names, directions and types
against the FMUs, parameter names and types against the FMUs, and every document against
the SSP 1.0 schemas.
"""

import math
import re
from dataclasses import dataclass, field, replace
from pathlib import Path

from fmpy.model_description import read_model_description
from lxml import etree

from ..extraction import inspect_archive
from ..errors import OrchestrateError, did_you_mean, one_line
from ..fmi.values import checked_value
from ..fmi.variables import SSP_TYPES, check_single_writer, connection_problem, start_value_variable, variable_unit
from ..paths import path_component
from ..times import check_times
from ..unit_conversion import BASE_UNITS, unit_from_fmpy
from .pack import write_archive
from .schema import (ALTERNATIVE_SETS_ANNOTATION, EXPERIMENT_ANNOTATION, FMU_TYPE, NS,
                     PARAMETER_SET_TYPE, SSD_NAME, q, validate)

OSP_NAMESPACE = "http://opensimulationplatform.com/SSP/OSPAnnotations"
OSP_ANNOTATION = "com.opensimulationplatform"
OMS_NAMESPACE = "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"
OMS_ANNOTATION = "org.openmodelica"
SSD_SCHEMA = "SystemStructureDescription.xsd"
SSV_SCHEMA = "SystemStructureParameterValues.xsd"
#: The FMU variables that become SSD connectors.
CONNECTOR_KINDS = ("input", "output")
#: Element and parameter-set names become parts of archive member names (the .ssv files).
FILE_NAME_PART = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_-]*")


@dataclass
class SystemDescription:
    """A system to write: components (element name -> FMU file), connections
    ("element.connector" -> "element.connector"), parameter sets (set name -> element ->
    {variable: value}; the first set is the default) and the DefaultExperiment."""
    name: str
    components: dict
    connections: list
    parameter_sets: dict = field(default_factory=dict)
    start_time: float = 0.0
    stop_time: float = None
    step_size: float = None
    description: str = ""
    #: element -> SSP 1.0's implementation, "ModelExchange" or "CoSimulation" (absent: "any")
    implementations: dict = field(default_factory=dict)


# ------------------------------------------------------------------------------ archive
def write_ssp(system, target, may_replace=True, rule=""):
    """Write ``system`` as the archive ``target`` (never seen half-written, never over one
    of its FMUs: ``write_archive``); returns its path."""
    return write_archive(target, system_documents(system), may_replace=may_replace, rule=rule)


def write_folder(system, folder):
    """Write ``system`` unpacked: ``folder``/SystemStructure.ssd and ``folder``/resources."""
    folder = Path(folder)
    for name, content in system_documents(system).items():
        path = folder.joinpath(*name.split("/"))
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(content, Path):
            path.write_bytes(content.read_bytes())
        else:
            path.write_bytes(content)
    return folder


def system_documents(system):
    """{archive member name: bytes of an XML document, or the Path of an FMU}, all checked."""
    for what, names in (("component", system.components), ("parameter set", system.parameter_sets)):
        for name in names:
            if not FILE_NAME_PART.fullmatch(name):
                raise OrchestrateError(f"system '{system.name}': {what} name '{name}': use letters, "
                                       "digits, '_' and '-' (it becomes part of a file name)")
    for set_name, by_element in system.parameter_sets.items():
        for element in by_element:  # the .ssv's name, which a run writes to disk
            path_component(f"{set_name}.{element}.ssv", f"system '{system.name}': the parameter set file",
                           "use shorter component and parameter set names")
    check_single_writer(system.connections)  # as a run does: two connections into one input
    interfaces = read_interfaces(system.components)
    for element, implementation in system.implementations.items():  # SSP 1.0: an error if it is not there
        if element not in interfaces:
            raise OrchestrateError(f"system '{system.name}': implementation of '{element}', which is no component")
        if implementation not in interfaces[element].offered:
            raise OrchestrateError(f"component '{element}': implementation '{implementation}', but "
                                   f"{interfaces[element].fmu} offers {' and '.join(interfaces[element].offered)}")
    sources = {element: f"resources/{Path(fmu).name}" for element, fmu in system.components.items()}
    fmu_files = {}
    for element, source in sources.items():
        previous = fmu_files.get(source)
        if previous is not None and Path(previous).resolve() != Path(system.components[element]).resolve():
            raise OrchestrateError(f"system '{system.name}': two different FMUs are named {Path(source).name}")
        fmu_files[source] = Path(system.components[element])
    bindings = {element: [] for element in system.components}
    documents = {}
    for set_name, by_element in system.parameter_sets.items():
        for element, values in by_element.items():
            if element not in interfaces:
                raise OrchestrateError(f"parameter set '{set_name}': no component named '{element}' "
                                       f"in system '{system.name}'")
            source = f"resources/{set_name}.{element}.ssv"
            documents[source] = serialize(ssv_document(set_name, values, interfaces[element]), SSV_SCHEMA,
                                          f"{system.name}: {source}")
            bindings[element].append((set_name, source))
    ssd = ssd_document(system, interfaces, sources, bindings)
    return {SSD_NAME: serialize(ssd, SSD_SCHEMA, f"{system.name}: {SSD_NAME}"), **documents, **fmu_files}


def serialize(tree, schema_file, label):
    validate(tree, schema_file, label)
    return etree.tostring(tree, xml_declaration=True, encoding="UTF-8", pretty_print=True)


# ------------------------------------------------------------------------------ FMUs
@dataclass
class Interface:
    """What the SSD needs of one FMU: its variables by name and unit definitions."""
    element: str
    fmu: Path
    variables: dict
    units: dict
    fmi3: bool = False
    offered: tuple = ("CoSimulation",)   # its interfaces: "CoSimulation", "ModelExchange"


def read_interfaces(components):
    """{element: Interface} of ``components`` ({element: .fmu path}), each FMU file read once
    however many components share it (a fleet's hundreds of vehicles share two)."""
    read, interfaces = {}, {}
    for element, fmu in components.items():
        key = Path(fmu).resolve()
        if key not in read:
            read[key] = read_interface(fmu, element)
        interfaces[element] = replace(read[key], element=element)
    return interfaces


def read_interface(fmu, element):
    fmu = Path(fmu)
    if not fmu.is_file():
        raise OrchestrateError(f"component '{element}': FMU {fmu} does not exist")
    inspect_archive(fmu, label=f"component '{element}': {fmu}", kind="FMU")
    try:
        model_description = read_model_description(str(fmu))
    except Exception as error:  # fmpy raises plain Exceptions for unreadable FMUs
        raise OrchestrateError(f"component '{element}': {fmu} is not a readable FMU: "
                               f"{one_line(error)}") from None
    offered = tuple(name for name, kind in (("CoSimulation", model_description.coSimulation),
                                            ("ModelExchange", model_description.modelExchange)) if kind is not None)
    if not offered:
        raise OrchestrateError(f"component '{element}': {fmu} has neither a co-simulation nor a model exchange "
                               "interface")
    variables = {v.name: v for v in model_description.modelVariables}
    units = {u.name: unit_from_fmpy(u) for u in model_description.unitDefinitions}
    return Interface(element, fmu, variables, units, model_description.fmiVersion.startswith("3"), offered)


def connectors(interface):
    """The FMU's inputs and outputs, in model-description order."""
    return [v for v in interface.variables.values() if v.causality in CONNECTOR_KINDS]


# ------------------------------------------------------------------------------ SSD
def ssd_document(system, interfaces, sources, bindings):
    document = etree.Element(q("ssd", "SystemStructureDescription"), nsmap={
        "ssd": NS["ssd"], "ssc": NS["ssc"], "osp": OSP_NAMESPACE, "oms": OMS_NAMESPACE},
        version="1.0", name=system.name)
    if system.description:
        document.set("description", system.description)
    system_element = etree.SubElement(document, q("ssd", "System"), name=system.name)
    elements = etree.SubElement(system_element, q("ssd", "Elements"))
    used_units, used_enumerations, alternatives = {}, {}, []
    for element, interface in interfaces.items():
        component = etree.SubElement(elements, q("ssd", "Component"), name=element,
                                     type=FMU_TYPE, source=sources[element])
        if element in system.implementations:
            component.set("implementation", system.implementations[element])
        connectors_element = etree.SubElement(component, q("ssd", "Connectors"))
        for variable in connectors(interface):
            connector = etree.SubElement(connectors_element, q("ssd", "Connector"),
                                         name=variable.name, kind=variable.causality)
            type_element = etree.SubElement(connector, q("ssc", ssp_type(variable, element)))
            if variable.type == "Enumeration":
                enumeration = variable.declaredType
                type_element.set("name", enumeration.name)
                used_enumerations.setdefault(enumeration.name, enumeration)
            unit = variable_unit(variable)
            if unit and unit in interface.units:
                type_element.set("unit", unit)
                used_units.setdefault(unit, interface.units[unit])
        # the default set (the first named) is bound, the others are alternatives
        default_set = next(iter(system.parameter_sets), None)
        bound = [source for set_name, source in bindings[element] if set_name == default_set]
        alternatives += [(element, source) for set_name, source in bindings[element] if set_name != default_set]
        if bound:
            bindings_element = etree.SubElement(component, q("ssd", "ParameterBindings"))
            etree.SubElement(bindings_element, q("ssd", "ParameterBinding"),
                             type=PARAMETER_SET_TYPE, source=bound[0])
    connections = [checked_connection(system.name, interfaces, start, end)
                   for start, end in system.connections]
    if connections:
        connections_element = etree.SubElement(system_element, q("ssd", "Connections"))
        for (start_element, start_connector), (end_element, end_connector) in connections:
            etree.SubElement(connections_element, q("ssd", "Connection"),
                             startElement=start_element, startConnector=start_connector,
                             endElement=end_element, endConnector=end_connector)
    if system.step_size is not None:
        system_element.append(oms_simulation_information(system.step_size))
    if used_enumerations:
        enumerations = etree.SubElement(document, q("ssd", "Enumerations"))
        for enumeration in used_enumerations.values():
            enumeration_element = etree.SubElement(enumerations, q("ssc", "Enumeration"), name=enumeration.name)
            for item in enumeration.items:
                etree.SubElement(enumeration_element, q("ssc", "Item"), name=item.name, value=str(item.value))
    if used_units:
        units_element = etree.SubElement(document, q("ssd", "Units"))
        for unit in used_units.values():
            unit_element = etree.SubElement(units_element, q("ssc", "Unit"), name=unit.name)
            base = etree.SubElement(unit_element, q("ssc", "BaseUnit"))
            for key, exponent in zip(BASE_UNITS, unit.exponents):
                if exponent:
                    base.set(key, str(exponent))
            if unit.factor != 1.0:
                base.set("factor", repr(unit.factor))
            if unit.offset != 0.0:
                base.set("offset", repr(unit.offset))
    if system.start_time or system.stop_time is not None or system.step_size is not None or alternatives:
        document.append(default_experiment(system, alternatives))
    return etree.ElementTree(document)


def oms_simulation_information(step_size):
    """The system's annotation OMSimulator needs to import it: a fixed-step master."""
    annotations = etree.Element(q("ssd", "Annotations"))
    annotation = etree.SubElement(annotations, q("ssc", "Annotation"), type=OMS_ANNOTATION)
    oms = etree.SubElement(annotation, f"{{{OMS_NAMESPACE}}}Annotations")
    information = etree.SubElement(oms, f"{{{OMS_NAMESPACE}}}SimulationInformation")
    etree.SubElement(information, f"{{{OMS_NAMESPACE}}}FixedStepMaster", description="oms-ma",
                     stepSize=number_text(step_size), absoluteTolerance="0.0001",
                     relativeTolerance="0.0001")
    return annotations


def ssp_type(variable, element):
    type_name = SSP_TYPES.get(variable.type)
    if type_name is None:
        raise OrchestrateError(f"component '{element}': variable '{variable.name}' has type "
                               f"{variable.type}, which SSP 1.0 connectors cannot carry")
    return type_name


def checked_connection(system_name, interfaces, start, end):
    """((element, connector), (element, connector)) after checking both ends against the FMUs:
    they exist, and the connection is one SSP allows (``connection_problem``)."""
    text = f"system '{system_name}': connection {start} -> {end}"
    ends = []
    for endpoint in (start, end):
        element, _, connector = endpoint.partition(".")
        if element not in interfaces:
            raise OrchestrateError(f"{text}: no component named '{element}'" + did_you_mean(element, interfaces))
        variables = interfaces[element].variables
        variable = variables.get(connector)
        if variable is None or variable.causality not in CONNECTOR_KINDS:
            connectors = [name for name, v in variables.items() if v.causality in CONNECTOR_KINDS]
            raise OrchestrateError(f"{text}: component '{element}' has no input or output '{connector}'"
                                   + did_you_mean(connector, connectors))
        ends.append((element, connector, variable))
    (start_element, start_connector, source), (end_element, end_connector, target) = ends
    problem = connection_problem(start, source, end, target)
    if problem:
        raise OrchestrateError(f"{text}: {problem}")
    return (start_element, start_connector), (end_element, end_connector)


def default_experiment(system, alternatives=()):
    """The ssd:DefaultExperiment: its times (a start alone too: a run takes the stop and
    step from its options or the FMUs), each refused here as a run would refuse it, and in
    its Annotations the step size (ours, OSP's) and the unbound parameter sets
    ``alternatives`` ([(component, .ssv source)]) that ``--parameter-set`` chooses from.
    These are kept out of ``ssd:Component``, whose content OMSimulator's parser limits to
    Connectors, ElementGeometry and ParameterBindings; the annotations of the
    DefaultExperiment it imports."""
    for label, value in (("start time", system.start_time), ("stop time", system.stop_time),
                         ("step size", system.step_size)):
        if value is not None and not math.isfinite(value):
            raise OrchestrateError(f"system '{system.name}': {label} {value!r} is not a finite number")
    if system.step_size is not None and not system.step_size > 0:
        raise OrchestrateError(f"system '{system.name}': step size {system.step_size!r} must be > 0")
    if system.stop_time is not None and not system.stop_time > system.start_time:
        raise OrchestrateError(f"system '{system.name}': stop time {system.stop_time!r} must be after "
                               f"the start time {system.start_time!r}")
    if system.stop_time is not None and system.step_size is not None:
        try:  # the rules a run applies to these times: written only if the archive can run
            check_times(system.start_time, system.stop_time, system.step_size)
        except OrchestrateError as error:
            raise OrchestrateError(f"system '{system.name}': {error}") from None
    attributes = {"startTime": number_text(system.start_time)}
    if system.stop_time is not None:
        attributes["stopTime"] = number_text(system.stop_time)
    experiment = etree.Element(q("ssd", "DefaultExperiment"), **attributes)
    if system.step_size is not None:
        annotations = etree.SubElement(experiment, q("ssd", "Annotations"))
        ours = etree.SubElement(annotations, q("ssc", "Annotation"), type=EXPERIMENT_ANNOTATION)
        etree.SubElement(ours, "Experiment", stepSize=number_text(system.step_size))
        osp = etree.SubElement(annotations, q("ssc", "Annotation"), type=OSP_ANNOTATION)
        algorithm = etree.SubElement(osp, f"{{{OSP_NAMESPACE}}}Algorithm")
        etree.SubElement(algorithm, f"{{{OSP_NAMESPACE}}}FixedStepAlgorithm",
                         baseStepSize=number_text(system.step_size))
    if alternatives:
        annotations = experiment.find(q("ssd", "Annotations"))
        if annotations is None:
            annotations = etree.SubElement(experiment, q("ssd", "Annotations"))
        annotation = etree.SubElement(annotations, q("ssc", "Annotation"), type=ALTERNATIVE_SETS_ANNOTATION)
        listed = etree.SubElement(annotation, "ParameterSets")  # an Annotation holds one element
        for element, source in alternatives:
            etree.SubElement(listed, "ParameterSet", component=element, source=source)
    return experiment


def number_text(value):
    """The shortest text that reads back as the same double."""
    value = float(value)
    if not math.isfinite(value):
        raise OrchestrateError(f"{value} is not a finite number")
    return repr(value)


# ------------------------------------------------------------------------------ SSV
def ssv_document(set_name, values, interface):
    """One parameter set for one component; names are the FMU's variable names."""
    parameter_set = etree.Element(q("ssv", "ParameterSet"), nsmap={"ssv": NS["ssv"]},
                                  version="1.0", name=set_name)
    parameters = etree.SubElement(parameter_set, q("ssv", "Parameters"))
    for name, value in values.items():
        where = f"parameter set '{set_name}'"
        variable = start_value_variable(interface.variables, interface.element, name, where)
        parameter = etree.SubElement(parameters, q("ssv", "Parameter"), name=name)
        type_name = SSP_TYPES.get(variable.type)
        if type_name == "Enumeration":
            value = enumeration_item(variable, value, f"{where}: component '{interface.element}'")
        etree.SubElement(parameter, q("ssv", type_name),
                         value=value_text(value, type_name, f"{where}: component '{interface.element}'", name))
    return etree.ElementTree(parameter_set)


def value_text(value, type_name, where, name):
    if type_name == "Real" and isinstance(value, (int, float)) and not isinstance(value, bool):
        return number_text(value)
    if type_name == "Integer" and isinstance(value, int) and not isinstance(value, bool):
        return str(value)
    if type_name == "Boolean" and isinstance(value, bool):
        return "true" if value else "false"
    if type_name in ("String", "Enumeration") and isinstance(value, str):
        return value
    raise OrchestrateError(f"{where}: '{name}' is {type_name}; {value!r} is not a {type_name} value")


def enumeration_item(variable, value, where):
    """The item name of an Enumeration value (SSV gives an Enumeration by its item's name):
    ``value`` an item name or an item's integer value of the variable's type."""
    items = variable.declaredType.items
    for item in items:
        if value == item.name or (not isinstance(value, (str, bool)) and value == int(item.value)):
            return item.name
    raise OrchestrateError(f"{where}: '{variable.name}' = {value!r} is no item of enumeration "
                           f"'{variable.declaredType.name}' ({', '.join(f'{i.name} = {i.value}' for i in items)})")


def value_from_text(interface, name, text):
    """``text`` (from a command line) as a value of the FMU variable ``name``'s type; a String
    is the text as it is, blanks included, any other is read without its surrounding blanks."""
    variable = start_value_variable(interface.variables, interface.element, name, "--parameter")
    type_name = SSP_TYPES.get(variable.type)
    if type_name != "String":
        text = text.strip()
    try:
        if type_name == "Real":
            value = float(text)
        elif type_name == "Integer":
            value = int(text)
        elif type_name == "Enumeration":
            value = int(text) if text.lstrip("-").isdigit() else text
        elif type_name == "Boolean":
            value = {"true": True, "1": True, "false": False, "0": False}[text.lower()]
        else:
            value = text
    except (ValueError, KeyError):
        raise OrchestrateError(f"component '{interface.element}': '{name}' is {type_name}; "
                               f"'{text}' is not a {type_name} value") from None
    if isinstance(value, str):  # a String, or an Enumeration item's name (checked against the items later)
        return value
    # the rule a run applies to every value it sets: NaN, inf, 2^31 are refused, naming the parameter
    return checked_value(variable, value, f"--parameter {interface.element}.{name}", interface.fmi3)
