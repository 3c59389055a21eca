"""Build the native (C99) FMUs of the project, FMI 2.0 and FMI 3.0, into the build folder's ``fmu/``.

Entry points: ``build_native_fmus(dest_dir, fmi_versions=(2, 3), names=None) -> {name: path}``
with names like ``AuvPlant_native`` (FMI 2.0) and ``AuvPlant_fmi3`` (FMI 3.0), for every
model of the registry that has a C twin (``registry.Model.native``), and
``build_native_ssps()`` for the SSP variants of the AUV systems that use them
(<build>/ssp/auv_sp_native.ssp, auv_sp_fmi3.ssp, auv_backstepping_native.ssp, ...).

Nothing about a model's interface is written twice. The Python FMU class (its ``variables``
tuple, completed by ``orchestrate.python_fmu``'s ``to_xml``) is the one source of:

- the modelDescription of the native twin: the Python FMU's own modelDescription with the
  native model identifier, a fixed instantiation token and ``needsExecutionTool="false"``,
  and the Model Exchange interface the registry declares (``registry.ContinuousState``): the
  states that are not outputs and the derivatives as local variables after the Python FMU's,
  the ModelStructure's Derivatives, the state dependencies of the Outputs and InitialUnknowns
  with their dependencies; for FMI 3.0 the same variables translated to FMI 3.0 elements
  (plus the independent variable ``time``, which FMI 3.0 requires and FMI 2.0 does not have);
- ``model_variables.h`` / ``model_variables.c``: the C struct of all variable values, the
  variable table (value reference = row, type, causality, variability, range) and the start
  values, which ``fmu_src/c/fmi/fmi_common.c`` works from;
- ``parameters.h``: one C struct per parameter table of ``auv_core.parameters``.

The generated files and the FMI headers of fmpy are written into the FMU's ``sources/`` next
to the model core's C files, so the FMU can be compiled again elsewhere: the files to compile
are listed in ``sources/buildDescription.xml`` with the compiler options and the libraries
(FMI 3.0; FMI 2.0.4 allows the same file in an FMI 2.0 FMU, which also lists them in
``SourceFiles``).

One archive per model and FMI version carries a binary for every platform of
``orchestrate.fmi.platforms`` whose compiler is installed (x86_64 Linux and Windows, and for
FMI 3.0 aarch64 Linux, for which FMI 2.0 has no standard folder); one instantiation token
serves them all.
"""

import copy
import hashlib
import re
import shutil
import tempfile
import uuid
import zipfile
from pathlib import Path
from xml.etree.ElementTree import Element, SubElement, indent, tostring

import fmpy
from auv_core import parameters
from orchestrate.python_fmu import Variable
from orchestrate.python_fmu.unit_definitions import UNITS
from orchestrate import paths
from orchestrate.fmi import platforms as fmi_platforms
from orchestrate.fmi.platforms import CompileError
from orchestrate.fmi.pythonfmu_build import carried_sources
from orchestrate.overwrite import check_target

from . import registry
from .build import CORE_FILES
from .ssp.auv_systems import INTERFACE_VARIANTS
from .systems import DESCRIPTION_SOURCES, needed_models, write_auv_ssp

C_SOURCES = registry.package_folder("auv_cosim.c")
FMI_VERSIONS = (2, 3)
SUFFIX = registry.NATIVE_SUFFIX
#: The compiler options of every platform (buildDescription.xml lists them); the platform's
#: own shared-library options are in orchestrate.fmi.platforms.
COMPILER_FLAGS = ("-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-O2",
                  # the same rounding as Python: no fused multiply-add, no fast-math
                  "-ffp-contract=off", "-fvisibility=hidden")
LIBRARIES = ("m",)
#: The FMI side every model shares, besides the FMI version's wrapper.
FMI_LAYER_SOURCES = ("fmi_common.c", "fmu_state.c")
FMI_HEADERS = {2: ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
               3: ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")}
C_TYPES = {"Real": "double", "Integer": "int32_t", "Boolean": "bool"}
FMI3_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}


class NativeBuildError(CompileError):
    """The C compiler failed or warned, or a model is not buildable. One line; the
    compiler's full output is in ``diagnostics``."""


def hand_written_c_files():
    """{file name: path} of the hand-written C files of fmu_src/c (``core/``, ``fmi/``,
    ``models/<model>/``). An FMU's ``sources/`` holds them side by side (the generated files
    and the FMI headers beside them), so a name is there once and the includes name files alone."""
    found = {}
    for path in sorted(C_SOURCES.rglob("*.[ch]")):
        if path.name in found:
            raise NativeBuildError(f"{path.relative_to(C_SOURCES)} and {found[path.name].relative_to(C_SOURCES)}: "
                                   "two C files of one name; an FMU's sources/ holds them side by side")
        found[path.name] = path
    return found


# ------------------------------------------------------------------ the Python FMU as data
def python_model_description(fmu_class):
    """The FMI 2.0 modelDescription the Python FMU carries (an ElementTree Element)."""
    instance = fmu_class(instance_name="native_build", resources=str(C_SOURCES))
    return instance.to_xml()


def parameter_tables():
    """{table name: table} of ``auv_core.parameters``, e.g. {'MODEL': (Parameter, ...)}."""
    names = {id(value): key for key, value in vars(parameters).items() if isinstance(value, tuple)}
    return parameters, {names[id(table)]: table for table in parameters.ALL_TABLES}


def _struct_name(table_name):
    return "".join(part.capitalize() for part in table_name.split("_")) + "Parameters"


def _type_name(value):
    if isinstance(value, bool):
        return "Boolean"
    return "Integer" if isinstance(value, int) else "Real"


def _c_literal(value):
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    return repr(float(value))


# ------------------------------------------------------------------ generated C
def parameters_header():
    """parameters.h: a struct per parameter table, fields in table order, and the constants."""
    parameters, tables = parameter_tables()
    lines = ["/* Generated by auv_cosim/native_build.py from fmu_src/auv_core/parameters.py:",
             " * one struct per parameter table, the fields in the table's units. Do not edit. */",
             "#ifndef AUV_PARAMETERS_H", "#define AUV_PARAMETERS_H", "",
             "#include <stdbool.h>", "#include <stdint.h>", ""]
    for key, value in vars(parameters).items():
        if key.isupper() and type(value) is int:
            lines.append(f"#define {key} {value}")
    for table_name, table in tables.items():
        lines += ["", "typedef struct {"]
        for p in table:
            unit = f" ({p.unit})" if p.unit else ""
            lines.append(f"    {C_TYPES[_type_name(p.default)]} {p.name}; /* {p.description}{unit} */")
        lines.append(f"}} {_struct_name(table_name)};")
    lines += ["", "#endif", ""]
    return "\n".join(lines)


# ------------------------------------------------------------------ Model Exchange
def derivative_name(state):
    return f"der({state})"


def _c_member(name):
    """The C member of a variable: der(x) is der_x."""
    return re.sub(r"^der\((.*)\)$", r"der_\1", name)


#: The unit of a derivative, by the unit of its state.
_PER_SECOND = {"m": "m/s", "m/s": "m/s2", "rad": "rad/s", "rad/s": "rad/s2", "N.m": "N.m/s"}


def continuous_states(name):
    return registry.MODELS[name].native.continuous_states


def event_indicators(name):
    return registry.MODELS[name].native.event_indicators


def model_exchange_variables(name, fmu_class):
    """The variables Model Exchange adds after the Python FMU's: the states that are not its
    outputs (locals, starting at 0), the event indicators, then the derivative of each state,
    in state order."""
    states = continuous_states(name)
    own = {variable.name: variable for variable in fmu_class.variables}
    added = [Variable(state.name, "local", 0.0, unit=state.unit, description=state.description)
             for state in states if state.name not in own]
    added += [Variable(indicator.name, "local", 1.0, unit="1", description=indicator.description)
              for indicator in event_indicators(name)]
    units = {variable.name: variable.unit for variable in (*fmu_class.variables, *added)}
    added += [Variable(derivative_name(state.name), "local", 0.0, unit=_PER_SECOND[units[state.name]],
                       description=f"time derivative of {state.name}") for state in states]
    return tuple(added)


def table_variables(name, fmu_class):
    """Every variable of the native FMU, by value reference: the Python FMU's, then Model Exchange's."""
    return (*fmu_class.variables, *model_exchange_variables(name, fmu_class))


def _field_paths(fmu_class, variables=None):
    """{variable name: C member path in ModelValues}, and the tables the FMU embeds whole."""
    _, tables = parameter_tables()
    owner = {p.name: table_name for table_name, table in tables.items() for p in table}
    paths, embedded = {}, {}
    for variable in variables or fmu_class.variables:
        table_name = owner.get(variable.name) if variable.causality == "parameter" else None
        if table_name is None:
            paths[variable.name] = _c_member(variable.name)
        else:
            embedded[table_name] = tables[table_name]
            paths[variable.name] = f"{table_name.lower()}.{variable.name}"
    return paths, embedded


def variables_header(name, fmu_class, identifier, token, independent_reference=None):
    """model_variables.h: ModelValues (every variable's value), the table's declarations;
    ``independent_reference``: the value reference of the independent variable ``time`` (FMI 3.0,
    where the modelDescription declares it; FMI 2.0 has none)."""
    variables = table_variables(name, fmu_class)
    paths, embedded = _field_paths(fmu_class, variables)
    model = registry.MODELS[name].native
    lines = [f"/* Generated by auv_cosim/native_build.py from {name}.variables and its registry entry's",
             " * continuous states: the values of every FMI variable of the FMU, its variable table",
             " * and its Model Exchange states. Do not edit. */",
             "#ifndef AUV_MODEL_VARIABLES_H", "#define AUV_MODEL_VARIABLES_H", "",
             '#include "parameters.h"', '#include "variable_table.h"', "",
             f'#define MODEL_IDENTIFIER "{identifier}"',
             f'#define MODEL_INSTANTIATION_TOKEN "{token}"',
             f"#define MODEL_VARIABLE_COUNT {len(variables)}u",
             *([f"#define MODEL_TIME_REFERENCE {independent_reference}u"] if independent_reference is not None else []),
             f"#define MODEL_STATE_COUNT {len(continuous_states(name))}u",
             f"#define MODEL_EVENT_INDICATOR_COUNT {len(event_indicators(name))}u",
             "",
             "typedef struct {"]
    for table_name in embedded:
        lines.append(f"    {_struct_name(table_name)} {table_name.lower()};")
    for variable in variables:
        if "." not in paths[variable.name]:
            lines.append(f"    {C_TYPES[variable.type_name]} {paths[variable.name]}; /* {variable.causality}"
                         f"{', ' + variable.unit if variable.unit else ''}: {variable.description} */")
    lines += ["} ModelValues;", "",
              "extern const VariableInfo MODEL_VARIABLES[MODEL_VARIABLE_COUNT];",
              "extern const ModelValues MODEL_START_VALUES;",
              "/* by state, in the order of the Derivatives: the value reference of der(state), its",
              " * name, its nominal value */",
              "extern const unsigned MODEL_DERIVATIVE_REFERENCES[MODEL_STATE_COUNT];",
              "extern const char *const MODEL_STATE_NAMES[MODEL_STATE_COUNT];",
              "extern const double MODEL_STATE_NOMINALS[MODEL_STATE_COUNT];", "",
              f'#include "{model.internal_header}"', "", "#endif", ""]
    return "\n".join(lines)


def variables_source(name, fmu_class):
    """model_variables.c: the variable table (value reference = row) and the start values."""
    variables = table_variables(name, fmu_class)
    paths, embedded = _field_paths(fmu_class, variables)
    lines = [f"/* Generated by auv_cosim/native_build.py from {name}.variables. Do not edit. */",
             "#include <stddef.h>", "", '#include "model_variables.h"', "",
             "const VariableInfo MODEL_VARIABLES[MODEL_VARIABLE_COUNT] = {"]
    for variable in variables:
        causality = {"parameter": "PARAMETER", "calculatedParameter": "CALCULATED_PARAMETER",
                     "input": "INPUT", "output": "OUTPUT", "local": "LOCAL"}[variable.causality]
        lines.append(
            f'    {{"{variable.name}", TYPE_{variable.type_name.upper()}, CAUSALITY_{causality}, '
            f"VARIABILITY_{variable.resolved_variability.upper()}, "
            f"offsetof(ModelValues, {paths[variable.name]}), "
            f"{str(variable.min is not None).lower()}, {str(bool(variable.exclusive_min)).lower()}, "
            f"{str(variable.max is not None).lower()}, "
            f"{repr(float(variable.min)) if variable.min is not None else '0.0'}, "
            f"{repr(float(variable.max)) if variable.max is not None else '0.0'}}},")
    lines += ["};", "", "const ModelValues MODEL_START_VALUES = {"]
    for table_name, table in embedded.items():
        fields = ", ".join(f".{p.name} = {_c_literal(p.default)}" for p in table)
        lines.append(f"    .{table_name.lower()} = {{{fields}}},")
    for variable in variables:
        if "." not in paths[variable.name]:
            start = 0.0 if variable.start is None else variable.start
            lines.append(f"    .{paths[variable.name]} = {_c_literal(start)},")
    lines += ["};", ""]
    states = continuous_states(name)
    reference = {variable.name: i for i, variable in enumerate(variables)}
    lines += ["const unsigned MODEL_DERIVATIVE_REFERENCES[MODEL_STATE_COUNT] = {"
              + ", ".join(f"{reference[derivative_name(state.name)]}u" for state in states) + "};",
              "const char *const MODEL_STATE_NAMES[MODEL_STATE_COUNT] = {"
              + ", ".join(f'"{state.name}"' for state in states) + "};",
              "const double MODEL_STATE_NOMINALS[MODEL_STATE_COUNT] = {"
              + ", ".join(repr(float(state.nominal)) for state in states) + "};", ""]
    return "\n".join(lines)


def _dependency_attributes(indices):
    indices = sorted(set(indices))
    attributes = {"dependencies": " ".join(map(str, indices))}
    if indices:
        attributes["dependenciesKind"] = " ".join("dependent" for _ in indices)
    return attributes


def with_model_exchange(python_description, name, fmu_class):
    """The Python FMU's FMI 2.0 modelDescription with the Model Exchange interface of the
    registry's continuous states: the variables of ``model_exchange_variables`` (a derivative
    names its state by index), the units they use, and a ModelStructure whose Outputs add the
    states each depends on, whose Derivatives give each derivative's states and inputs, and
    whose InitialUnknowns give their dependencies in initialization mode: the inputs, the
    start parameters of the states (a state's value there is its start) and, but for a state
    itself, every parameter (conservative: which parameters a law reads is not declared)."""
    root = copy.deepcopy(python_description)
    states = continuous_states(name)
    variables = table_variables(name, fmu_class)
    index = {variable.name: i + 1 for i, variable in enumerate(variables)}
    by_name = {variable.name: variable for variable in variables}
    scalars = root.find("ModelVariables")
    next_reference = max(int(e.get("valueReference")) for e in scalars) + 1
    for offset, variable in enumerate(model_exchange_variables(name, fmu_class)):
        element = SubElement(scalars, "ScalarVariable", name=variable.name, valueReference=str(next_reference + offset),
                             description=variable.description, causality="local", variability="continuous")
        real = SubElement(element, "Real", unit=variable.unit)
        if variable.name.startswith("der("):
            real.set("derivative", str(index[variable.name[4:-1]]))
    _define_units(root, {variable.unit for variable in model_exchange_variables(name, fmu_class)})
    root.set("numberOfEventIndicators", str(len(event_indicators(name))))

    def continuous_dependencies(state):
        inputs = () if state.derivative_inputs_of is None else by_name[state.derivative_inputs_of].depends_on
        return [index[n] for n in (*state.derivative_depends_on, *inputs)]

    drivers = {}  # output name: the states it depends on
    for state in states:
        for output in {state.name, *state.drives}:
            if by_name[output].causality == "output":
                drivers.setdefault(output, []).append(index[state.name])
    starts = {index[state.name]: [index[n] for n in state.start_from] for state in states}
    parameters = [i for i, variable in enumerate(variables, start=1) if variable.causality == "parameter"]

    def initial_dependencies(indices):
        known = []
        for i in indices:
            known += starts.get(i, [i])
        return known + parameters

    structure = root.find("ModelStructure")
    outputs = structure.find("Outputs")
    output_dependencies = {}
    for unknown in outputs:
        output = variables[int(unknown.get("index")) - 1].name
        dependencies = [int(i) for i in unknown.get("dependencies", "").split()] + drivers.get(output, [])
        output_dependencies[output] = dependencies
        for key in ("dependencies", "dependenciesKind"):
            unknown.attrib.pop(key, None)
        unknown.attrib.update(_dependency_attributes(dependencies))
    derivatives = Element("Derivatives")
    derivative_dependencies = {}
    for state in states:
        derivative_dependencies[derivative_name(state.name)] = continuous_dependencies(state)
        SubElement(derivatives, "Unknown", index=str(index[derivative_name(state.name)]),
                   **_dependency_attributes(continuous_dependencies(state)))
    initial = Element("InitialUnknowns")
    unknowns = {}
    for variable in variables:
        if variable.causality == "output":
            unknowns[variable.name] = initial_dependencies(output_dependencies[variable.name])
        elif variable.causality == "calculatedParameter":
            unknowns[variable.name] = parameters
    for state in states:
        unknowns[state.name] = starts[index[state.name]]
        unknowns[derivative_name(state.name)] = initial_dependencies(derivative_dependencies[derivative_name(state.name)])
    for variable_name in sorted(unknowns, key=index.get):
        SubElement(initial, "Unknown", index=str(index[variable_name]), **_dependency_attributes(unknowns[variable_name]))
    for child in list(structure):
        structure.remove(child)
    structure.extend([outputs, derivatives, initial])
    return root


def _fmi3_event_indicators(name, fmu_class, structure, references):
    """FMI 3.0's EventIndicator elements (FMI 2.0 has only their number)."""
    variables = table_variables(name, fmu_class)
    index = {variable.name: str(i + 1) for i, variable in enumerate(variables)}
    by_name = {variable.name: variable for variable in variables}
    for indicator in event_indicators(name):
        dependencies = sorted(int(references[index[n]]) for n in by_name[indicator.inputs_of].depends_on)
        SubElement(structure, "EventIndicator", valueReference=references[index[indicator.name]],
                   **_dependency_attributes(dependencies))


# ------------------------------------------------------------------ modelDescription
def instantiation_token(name, fmi_version, python_description):
    """A fixed token: a hash of the C sources and of the Python twin's interface."""
    digest = hashlib.sha256(f"{name} FMI {fmi_version}\0".encode())
    for name, path in sorted(hand_written_c_files().items()):
        digest.update(name.encode() + b"\0" + path.read_bytes())
    interface = Element(python_description.tag, dict(python_description.attrib, guid=""))
    interface.extend(list(python_description))
    digest.update(tostring(interface))
    return "{" + str(uuid.UUID(bytes=digest.digest()[:16], version=5)) + "}"


def _common_attributes(identifier, state_flag):
    return {"modelIdentifier": identifier, "needsExecutionTool": "false",
            "canBeInstantiatedOnlyOncePerProcess": "false",
            f"canGetAndSet{state_flag}": "true", f"canSerialize{state_flag}": "true"}


def _co_simulation_attributes(identifier, state_flag):
    return dict(_common_attributes(identifier, state_flag), canHandleVariableCommunicationStepSize="true")


def _model_exchange_attributes(name, identifier, fmi_version):
    needs_step = registry.MODELS[name].native.needs_completed_integrator_step
    if fmi_version == 2:
        return dict(_common_attributes(identifier, "FMUstate"), canNotUseMemoryManagementFunctions="true",
                    completedIntegratorStepNotNeeded=str(not needs_step).lower())
    return dict(_common_attributes(identifier, "FMUState"), needsCompletedIntegratorStep=str(needs_step).lower())


def fmi2_model_description(name, description, identifier, token, source_files):
    """The Python twin's modelDescription with Model Exchange (``with_model_exchange``), the
    native identity, both interfaces and the sources listed."""
    python_description = description
    root = Element(python_description.tag, dict(python_description.attrib))
    root.set("guid", token)
    root.set("generationTool", "auv_cosim.native_build (C99)")
    for child in python_description:
        if child.tag == "CoSimulation":
            attributes = dict(child.attrib, **_co_simulation_attributes(identifier, "FMUstate"))
            attributes.setdefault("canNotUseMemoryManagementFunctions", "true")
            model_exchange = SubElement(root, "ModelExchange", _model_exchange_attributes(name, identifier, 2))
            co_simulation = SubElement(root, "CoSimulation", attributes)
            for interface in (model_exchange, co_simulation):
                files = SubElement(interface, "SourceFiles")
                for source in source_files:
                    SubElement(files, "File", name=source)
        else:
            root.append(child)
    return root


def time_reference(python_description):
    """The value reference of the FMI 3.0 twin's ``time``: the one after the last variable's
    of ``python_description`` (completed by ``with_model_exchange``)."""
    return max(int(e.get("valueReference")) for e in python_description.find("ModelVariables")) + 1


def fmi3_model_description(name, fmu_class, description, identifier, token):
    """The same interfaces in FMI 3.0 terms: Float64/Int32/Boolean, value-reference based
    ModelStructure, instantiationToken; plus the independent variable ``time``."""
    source = description
    root = Element("fmiModelDescription", {
        "fmiVersion": "3.0", "modelName": source.get("modelName"), "instantiationToken": token,
        "description": source.get("description", ""), "generationTool": "auv_cosim.native_build (C99)",
        "variableNamingConvention": "structured"})
    SubElement(root, "ModelExchange", _model_exchange_attributes(name, identifier, 3))
    SubElement(root, "CoSimulation", _co_simulation_attributes(identifier, "FMUState"))
    for tag in ("UnitDefinitions", "LogCategories", "DefaultExperiment"):
        if source.find(tag) is not None:
            root.append(copy.deepcopy(source.find(tag)))
    _define_units(root, {"s"})
    variables = SubElement(root, "ModelVariables")
    scalars = list(source.find("ModelVariables"))
    references = {str(i + 1): element.get("valueReference") for i, element in enumerate(scalars)}
    SubElement(variables, "Float64", name="time", valueReference=str(time_reference(source)), causality="independent",
               variability="continuous", description="simulation time", unit="s")
    for element in scalars:
        type_element = element[0]
        attributes = {key: element.get(key) for key in ("name", "valueReference", "description", "causality",
                                                         "variability", "initial") if element.get(key)}
        attributes.update(type_element.attrib)
        if "derivative" in attributes:
            attributes["derivative"] = references[attributes["derivative"]]
        SubElement(variables, FMI3_TYPES[type_element.tag], attributes)
    structure = SubElement(root, "ModelStructure")
    for fmi2_list, fmi3_element in (("Outputs", "Output"), ("Derivatives", "ContinuousStateDerivative"),
                                    ("InitialUnknowns", "InitialUnknown")):
        for unknown in source.find(f"ModelStructure/{fmi2_list}") or ():
            attributes = {"valueReference": references[unknown.get("index")]}
            if unknown.get("dependencies") is not None:
                attributes["dependencies"] = " ".join(references[i] for i in unknown.get("dependencies").split())
            if unknown.get("dependenciesKind"):
                attributes["dependenciesKind"] = unknown.get("dependenciesKind")
            SubElement(structure, fmi3_element, attributes)
    _fmi3_event_indicators(name, fmu_class, structure, references)
    return root


def _define_units(root, names):
    """The UnitDefinitions of ``names`` that no variable of the FMU uses yet (FMI 3.0's
    ``time`` in s, the derivatives' units)."""
    units = root.find("UnitDefinitions")
    if units is None:
        units = Element("UnitDefinitions")
        root.insert(list(root).index(root.find("CoSimulation")) + 1, units)
    for name in sorted(set(names) - {unit.get("name") for unit in units}):
        unit = SubElement(units, "Unit", name=name)
        SubElement(unit, "BaseUnit", UNITS[name].base_unit_attributes())
    units[:] = sorted(units, key=lambda element: element.get("name"))


def build_description(identifier, source_files):
    """sources/buildDescription.xml of an FMI 3.0 FMU."""
    root = Element("fmiBuildDescription", fmiVersion="3.0")
    configuration = SubElement(root, "BuildConfiguration", modelIdentifier=identifier)
    file_set = SubElement(configuration, "SourceFileSet", language="C99", compilerOptions=" ".join(COMPILER_FLAGS))
    for source in source_files:
        SubElement(file_set, "SourceFile", name=source)
    for library in LIBRARIES:
        SubElement(configuration, "Library", name=library)
    return root


def _xml_bytes(root):
    indent(root, space="\t")
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + tostring(root, encoding="utf-8") + b"\n"


# ------------------------------------------------------------------ compile and pack
def included_files(file_names):
    """``file_names`` and the fmu_src/c headers they include, transitively (the generated and
    FMI headers are not in fmu_src/c and are added apart)."""
    sources = hand_written_c_files()
    found, pending = [], list(file_names)
    while pending:
        name = pending.pop()
        if name in found or name not in sources:
            continue
        found.append(name)
        pending += re.findall(r'^#include "([^"]+)"', sources[name].read_text(), re.MULTILINE)
    return sorted(found)


def fmi_header_dir():
    return Path(fmpy.__file__).parent / "c-code"


def compiler():
    """The C compiler of this machine's own platform (CC, else cc)."""
    return fmi_platforms.PLATFORMS[fmi_platforms.machine_platform()].compiler()


def target_platforms(fmi_version, platforms=None):
    """The platforms an FMI ``fmi_version`` FMU gets binaries for: those of ``platforms``
    (names; default all) whose compiler works here and that have a folder in that version."""
    return [p for p in fmi_platforms.available_platforms(platforms) if p.folder(fmi_version) is not None]


def build_native_fmu(name, fmi_version, dest_dir=None, platforms=None):
    """Build the native FMU of the Python FMU ``name`` for FMI ``fmi_version`` (2 or 3), with
    binaries for ``platforms`` (platform tuples; default every one whose compiler is
    installed, see ``target_platforms``); returns the path of ``<name>_native.fmu`` (FMI 2.0)
    or ``<name>_fmi3.fmu`` (FMI 3.0)."""
    if fmi_version not in FMI_VERSIONS:
        raise NativeBuildError(f"FMI version {fmi_version!r}: expected one of {FMI_VERSIONS}")
    targets = target_platforms(fmi_version, platforms)
    if not targets:
        why = fmi_platforms.unavailable_platforms(platforms)
        raise NativeBuildError(f"{name}: no platform to build FMI {fmi_version} binaries for"
                               + (f" ({'; '.join(f'{k}: {v}' for k, v in why.items())})" if why else ""))
    model = registry.MODELS[name].native
    if model is None:
        raise NativeBuildError(f"{name} has no native twin (its registry entry declares no C files)")
    hand_written_files = hand_written_c_files()
    missing = [f for f in (*model.model_sources, *model.core_sources) if f not in hand_written_files]
    if missing:
        raise NativeBuildError(f"{name}: C sources missing in {C_SOURCES}: {', '.join(missing)}")
    identifier = name + SUFFIX[fmi_version]
    fmu_class = registry.MODELS[name].python_class()
    python_description = with_model_exchange(python_model_description(fmu_class), name, fmu_class)
    token = instantiation_token(name, fmi_version, python_description)
    c_files = (*model.core_sources, *model.model_sources, *FMI_LAYER_SOURCES, f"fmi{fmi_version}_wrapper.c",
               "model_variables.c")
    dest_dir = Path(dest_dir or paths.fmu_dir())
    dest_dir.mkdir(parents=True, exist_ok=True)
    target = dest_dir / f"{identifier}.fmu"
    check_target(target)  # before compiling: a device or a folder there is refused
    with tempfile.TemporaryDirectory(prefix="native_build_") as scratch:
        root = Path(scratch) / identifier
        sources = root / "sources"
        sources.mkdir(parents=True)
        hand_written = (*model.core_sources, *model.model_sources, *FMI_LAYER_SOURCES, f"fmi{fmi_version}_wrapper.c",
                        model.internal_header, "variable_table.h")
        for file_name in included_files(hand_written):
            shutil.copy(hand_written_files[file_name], sources / file_name)
        for header in FMI_HEADERS[fmi_version]:
            shutil.copy(fmi_header_dir() / header, sources / header)
        (sources / "parameters.h").write_text(parameters_header())
        independent = time_reference(python_description) if fmi_version == 3 else None
        (sources / "model_variables.h").write_text(variables_header(name, fmu_class, identifier, token, independent))
        (sources / "model_variables.c").write_text(variables_source(name, fmu_class))
        if fmi_version == 2:
            description = fmi2_model_description(name, python_description, identifier, token, c_files)
        else:
            description = fmi3_model_description(name, fmu_class, python_description, identifier, token)
        (sources / "buildDescription.xml").write_bytes(_xml_bytes(build_description(identifier, c_files)))
        (root / "modelDescription.xml").write_bytes(_xml_bytes(description))
        for platform in targets:
            binaries = root / "binaries" / platform.folder(fmi_version)
            binaries.mkdir(parents=True)
            try:
                fmi_platforms.reused_shared_library(
                    platform, [sources / f for f in c_files], binaries / f"{identifier}{platform.library_suffix}",
                    COMPILER_FLAGS, LIBRARIES, [sources])
            except CompileError as error:
                raise NativeBuildError(f"{platform.name}: {error}", error.diagnostics) from None
        partial = dest_dir / f".{identifier}.fmu.partial"
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as archive:
            for path in sorted(root.rglob("*")):
                if path.is_file():
                    archive.write(path, path.relative_to(root).as_posix())
        check_target(target)
        partial.replace(target)
    return target


def native_fmu_is_up_to_date(name, fmi_version, dest_dir=None):
    """Whether the native FMU of the model ``name`` for FMI ``fmi_version`` in ``dest_dir``
    (default: the build folder's fmu/) is newer than everything it is made from: the C files,
    the Python FMU class its modelDescription is generated from (and what that imports), the
    parameters and this module. An edit or a pull since it was built means build it again
    (cheap where the C files did not change: the binaries come from the compile cache)."""
    model = registry.MODELS[name]
    fmu = Path(dest_dir or paths.fmu_dir()) / f"{name}{SUFFIX[fmi_version]}.fmu"
    made_from = [*hand_written_c_files().values(), *DESCRIPTION_SOURCES, Path(__file__),
                 *carried_sources(model.script, [*CORE_FILES, *model.carries])]
    return paths.is_up_to_date(fmu, made_from)


def platform_notes():
    """One line per platform the native FMUs are built without, and why."""
    return [f"note: the native FMUs carry no {platform} binaries: {why}"
            for platform, why in fmi_platforms.unavailable_platforms().items()]


def native_models():
    """The registry's models that have a C twin."""
    return [name for name, model in registry.MODELS.items() if model.native is not None]


def build_native_fmus(dest_dir=None, fmi_versions=FMI_VERSIONS, names=None, platforms=None):
    """Build the native FMUs (every model with a C twin, or ``names``) for each FMI version,
    with binaries for ``platforms`` (default: all that can be built here); returns
    {FMU name: path}, e.g. {'AuvPlant_native': ..., 'AuvPlant_fmi3': ...}."""
    names = native_models() if names is None else list(names)
    built = {}
    for name in names:
        for version in fmi_versions:
            path = build_native_fmu(name, version, dest_dir, platforms)
            built[path.stem] = path
    return built


def build_native_ssps(fmu_dir=None, ssp_dir=None, fmi_versions=FMI_VERSIONS, rebuild=False):
    """Write ``<system><suffix>.ssp`` (e.g. auv_sp_native.ssp, auv_sp_fmi3.ssp) for every AUV
    system whose models all have a C twin, with the native FMUs in place of the Python ones:
    the same structure, connections and parameter sets; and its Model Exchange variants
    (auv_sp_native_me.ssp, auv_sp_native_me_plant.ssp: auv_systems.INTERFACE_VARIANTS). Native FMUs missing from ``fmu_dir``
    or older than what they are made from are built (all of them if ``rebuild``); an archive is written again when missing, older
    than its FMUs or the files it is written from, or on ``rebuild`` (as ``build_auv_ssps``:
    a run of a native system by name no longer packs its FMUs into six archives first).
    Returns {archive name: path}."""
    fmu_dir, ssp_dir = Path(fmu_dir or paths.fmu_dir()), Path(ssp_dir or paths.ssp_dir())
    built, written = set(), {}
    for version in fmi_versions:
        for system in registry.systems():
            models = needed_models(system)
            if any(registry.MODELS[model].native is None for model in models):
                continue
            fmus = {}
            for model in models:
                path = fmu_dir / f"{model}{SUFFIX[version]}.fmu"
                if (rebuild or not native_fmu_is_up_to_date(model, version, fmu_dir)) and path not in built:
                    path = build_native_fmu(model, version, fmu_dir)
                    built.add(path)
                fmus[model] = path
            for variant, implementations in INTERFACE_VARIANTS.items():
                target = ssp_dir / f"{system}{SUFFIX[version]}{variant}.ssp"
                if rebuild or not paths.is_up_to_date(target, [*DESCRIPTION_SOURCES, *fmus.values()]):
                    write_auv_ssp(system, fmus, target, implementations)
                written[target.stem] = target
    return written
