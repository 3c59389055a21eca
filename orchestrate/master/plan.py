"""Check a ``System`` against its FMUs and work out how to couple them.

Everything that can be wrong with a system is found here, before any FMU is instantiated:
unknown connectors, kinds or types that do not match the FMU, units that do not convert,
parameter values for variables that do not exist or cannot be set, and algebraic loops.
The result (``Plan``) is what ``orchestrate.master`` runs.
"""

import math
import re
import tempfile
import zipfile
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

from fmpy.model_description import read_model_description

from ..errors import OrchestrateError, one_line, warn
from ..fmi.platforms import missing_binary
from ..fmi.values import checked_value, enumeration_number, parsed_value, within_declared_range
from ..fmi.variables import (MOVABLE_TYPES, REAL_TYPES, SSP_TYPES, check_single_writer, connection_problem,
                             start_value_variable, variable_unit)
from ..ssp.reader import read_parameter_file, select_parameter_sets
from ..results.table import resolve_name
from ..times import MAX_STEPS, check_times
from ..unit_conversion import checked_unit, conversion, unit_from_fmpy
from .inputs import input_table
from .model_exchange import CO_SIMULATION, INTERFACES, MODEL_EXCHANGE, ModelExchangePlan, checked_settings
from .isolation import windows_binary, windows_unavailable, without_wine
from .isolation.remote import remote_components, served_description
from .schemes import chosen
from .steps import Stage


@dataclass
class ComponentPlan:
    name: str
    fmu_path: object
    model_description: object
    variables: dict          # name -> fmpy ModelVariable
    units: dict              # name -> Unit, from the FMU's UnitDefinitions
    recorded: list           # the variables written to the results, in SSD connector order
    interface: str = CO_SIMULATION   # the FMU's interface the run uses: CO_SIMULATION or MODEL_EXCHANGE
    isolated: bool = False   # the SSD asks for a worker process of its own (master.isolation)
    windows_only: bool = False  # its only binary is Windows': it runs isolated, under Wine
    remote: object = None    # isolation.remote.Remote: served there (orchestrate serve), not run here
    served_description: bytes = None  # the modelDescription.xml its server sent when planned

    @property
    def fmi_version(self):
        return self.model_description.fmiVersion

    @property
    def model_exchange(self):
        """Whether the master integrates this component (Model Exchange) rather than step it."""
        return self.interface == MODEL_EXCHANGE

    @property
    def model_identifier(self):
        return self.kind.modelIdentifier

    @property
    def kind(self):
        """The modelDescription's element of the interface used (fmpy's CoSimulation or ModelExchange)."""
        description = self.model_description
        return description.modelExchange if self.model_exchange else description.coSimulation

    def unit_of(self, name):
        """The unit name of variable ``name`` (None if it has none)."""
        return variable_unit(self.variables[name])


@dataclass
class Link:
    """One connection, resolved: target = a * source + b (units and LinearTransformation)."""
    source_component: str
    source: object           # fmpy ModelVariable
    target_component: str
    target: object
    a: float
    b: float

    @property
    def source_name(self):
        return f"{self.source_component}.{self.source.name}"

    @property
    def target_name(self):
        return f"{self.target_component}.{self.target.name}"


@dataclass
class Plan:
    system: object
    components: dict         # name -> ComponentPlan, in SSD order
    links: list
    parameter_values: list   # (component, ModelVariable, value), in application order
    parameter_set: str
    start_time: float
    stop_time: float
    step_size: float
    scheme: object           # the coupling scheme (orchestrate.master.schemes)
    iterate_loops: bool
    loops: list = field(default_factory=list)   # each a list of "component.variable"
    initial_stages: list = field(default_factory=list)
    stages: list = field(default_factory=list)  # moved at each communication point
    order: list = field(default_factory=list)   # gauss-seidel: component names
    record_every: int = 1                        # a row every this many steps
    adaptive: object = None                      # AdaptiveStepping, for algorithm "adaptive"
    ssp: object = None                           # the archive or folder it came from, if known
    applied_sets: list = field(default_factory=list)  # names of the parameter sets applied, in order
    start_values: dict = field(default_factory=dict)  # {"component.variable": value} set after the sets
    parameter_files: list = field(default_factory=list)  # the .ssv files applied after the sets
    inputs: object = None                        # an inputs.InputTable set before each step
    model_exchange: object = None                # model_exchange.ModelExchangePlan, if components are ME

    def links_into(self, name):
        """The links whose target is component ``name`` (grouped once, for every component)."""
        if getattr(self, "_links_into", None) is None:
            self._links_into = {}
            for link in self.links:
                self._links_into.setdefault(link.target_component, []).append(link)
        return self._links_into.get(name, [])

    @property
    def algorithm(self):
        """The coupling scheme's name."""
        return self.scheme.name

    @property
    def steps(self):
        return self.scheme.step_count(self)

    @property
    def models(self):
        """{component: its FMU's model identifier} (what an application recognizes a system by)."""
        return {name: component.model_identifier for name, component in self.components.items()}


def make_plan(system, parameter_set=None, start_time=None, stop_time=None, step_size=None,
              algorithm="default", iterate_loops=False, order=None, output_interval=None,
              variables=None, tolerance=None, min_step=None, max_step=None, start_values=None,
              parameter_files=(), inputs=None, record_all=False, interface=None, relative_tolerance=None,
              integrator_max_step=None, remote=None, remote_token_file=None):
    """Check ``system`` against its FMUs and the options; the Plan to simulate.

    ``interface`` ("CoSimulation" or "ModelExchange"): the interface of the components whose
    SSD says implementation="any" (or of an FMU run alone); by default co-simulation where
    the FMU has it. The Model Exchange components are integrated together by CVODE
    (orchestrate.master.model_exchange) at ``relative_tolerance``, with steps of at most
    ``integrator_max_step``.

    ``remote`` (``--remote NAME=HOST:PORT`` items, or {name: "HOST:PORT"}) and the SSD's
    remote annotations name the components served elsewhere (orchestrate serve), presenting
    the token of their tokenFile or of ``remote_token_file``; their model descriptions are the
    servers' (isolation.remote.remote_components).

    ``inputs`` (a CSV file, or a structured array as fmpy's simulate_fmu takes): the inputs
    of a system of one FMU, set before each step (orchestrate.master.inputs).

    The start values are the parameter sets' (``parameter_set`` adds the one named), then
    those of each ``parameter_files`` (SSP parameter set files, .ssv, with "component.variable"
    names), then ``start_values`` ({"component.variable": value}; a value may be the text a
    command line gives), each later one winning; a bare variable name is taken where one
    component has it (the rule of results.table.resolve_name).

    ``output_interval`` (a multiple of the step, default: the step) and ``variables``
    ("component.variable" names) choose the rows and columns of the results; by default
    every input and output connector is recorded, but an input that a connection sets to
    its source's value unchanged (no unit conversion, no LinearTransformation) is the
    source's column already and is left out, unless ``record_all``. ``algorithm`` names the
    coupling scheme (orchestrate.master.schemes.SCHEMES), which says which of ``order``, ``iterate_loops``,
    ``output_interval``, ``tolerance``, ``min_step`` and ``max_step`` it takes and fills in
    its part of the plan; for "adaptive", ``step_size`` is the first step."""
    scheme_options = dict(order=order, iterate_loops=iterate_loops, output_interval=output_interval,
                          tolerance=tolerance, min_step=min_step, max_step=max_step)
    scheme = chosen(algorithm, scheme_options)
    described = {}
    remote = remote_components(system, remote, remote_token_file)
    components = {name: component_plan(component, described, interface, remote.get(name))
                  for name, component in system.components.items()}
    start_time, stop_time, step_size = experiment_times(system, components, start_time, stop_time, step_size,
                                                        whole_steps=scheme.own_loop is None)
    links = [resolve_link(system, components, connection) for connection in system.connections]
    check_single_writer((link.source_name, link.target_name) for link in links)
    applied_sets = select_parameter_sets(system, parameter_set) + \
        [read_parameter_file(path) for path in parameter_files or ()]
    parameter_values = resolve_parameters(system, components, applied_sets)
    start_values = resolve_start_values(components, start_values or {})
    parameter_values += [(component, variable, value) for component, variable, value in start_values.values()]
    if variables:
        select_recorded(components, variables)
    check_column_names(components)
    iterate_loops = iterate_loops or scheme.iterates_loops
    if inputs is not None and scheme.own_loop is not None:
        raise OrchestrateError(f"inputs from a table are set at the fixed-step schemes' points; the "
                               f"{scheme.name} scheme chooses its own steps")
    plan = Plan(system, components, links, parameter_values, parameter_set, start_time,
                stop_time, step_size, scheme, iterate_loops,
                record_every=record_every(output_interval, step_size),
                applied_sets=list(dict.fromkeys(s.name for s in applied_sets)),
                start_values={name: value for name, (_, _, value) in start_values.items()},
                parameter_files=[str(path) for path in parameter_files or ()],
                inputs=None if inputs is None else input_table(inputs, components))
    graph = feedthrough_graph(components, links)
    plan.model_exchange = plan_model_exchange(plan, graph, relative_tolerance, integrator_max_step)
    plan.loops = algebraic_loops(graph)
    plan.initial_stages = dependency_stages(graph, links, iterate_loops)
    scheme.plan(plan, scheme_options)
    if not variables and not record_all:
        leave_out_aliases(plan)
    return plan


# ------------------------------------------------------------------------------ times
def experiment_times(system, components, start_time, stop_time, step_size, whole_steps=True):
    """Start, stop and step: the option, else the SSD's DefaultExperiment, else the FMUs'."""
    defaults = [c.model_description.defaultExperiment for c in components.values()]
    defaults = [d for d in defaults if d is not None]

    def from_fmus(attribute, pick):
        values = [float(getattr(d, attribute)) for d in defaults if getattr(d, attribute) is not None]
        return pick(values) if values else None

    if start_time is None:
        start_time = system.start_time if system.start_time is not None else 0.0
    if stop_time is None:
        stop_time = system.stop_time if system.stop_time is not None else from_fmus("stopTime", max)
    if step_size is None:
        step_size = system.step_size if system.step_size is not None else from_fmus("stepSize", min)
    if stop_time is None:
        raise OrchestrateError("no stop time: give --stop-time (neither the SSD nor the FMUs have a default)")
    if step_size is None:
        raise OrchestrateError("no step size: give --step-size (neither the SSD nor the FMUs have a default)")
    check_times(start_time, stop_time, step_size, whole_steps)
    return float(start_time), float(stop_time), float(step_size)


def record_every(output_interval, step_size):
    if output_interval is None:
        return 1
    if not (math.isfinite(output_interval) and output_interval > 0):
        raise OrchestrateError(f"output interval {output_interval!r} must be a finite number > 0")
    if not output_interval / step_size <= MAX_STEPS:
        raise OrchestrateError(f"output interval {output_interval!r} is more than {MAX_STEPS} steps "
                               f"of {step_size!r}")
    every = round(output_interval / step_size)
    if every < 1 or abs(every * step_size - output_interval) > 1e-9 * output_interval:
        raise OrchestrateError(f"output interval {output_interval!r} is not a whole number of "
                               f"steps of {step_size!r}")
    return every


def split_name(name, components):
    """(component, variable) of the "component.variable" ``name``; (None, None) if it begins
    with no component of ``components`` ({name: ComponentPlan}). A component's name may
    hold dots (SSP allows it): of the splits at a dot that name a component, the one whose
    variable exists is meant, and two such are an error."""
    splits = [(name[:i], name[i + 1:]) for i, character in enumerate(name)
              if character == "." and name[:i] in components]
    if len(splits) > 1:
        splits = [s for s in splits if s[1] in getattr(components[s[0]], "variables", ())] or splits
    if len(splits) > 1:
        raise OrchestrateError(f"'{name}' is ambiguous: " + " or ".join(
            f"component '{c}' variable '{v}'" for c, v in splits))
    return splits[0] if splits else (None, None)


def select_recorded(components, names):
    """Record only ``names`` ("component.variable", or a variable name only one component
    has: the rule of results.table.resolve_name), in the order given."""
    chosen = {name: [] for name in components}
    named, every_name = {}, {}
    for name in expanded_patterns(components, names):
        component_name, variable_name = named_variable_of(name, components, every_name)
        component = components.get(component_name)
        variable = component.variables.get(variable_name) if component else None
        if variable is None:
            raise OrchestrateError(f"cannot record '{name}': no such component.variable "
                                   f"(components: {', '.join(components)})")
        if variable.type not in MOVABLE_TYPES:
            raise OrchestrateError(f"cannot record '{name}': only Real, Integer, Enumeration, Boolean and "
                                   f"String variables are recorded, it is {variable.type}")
        if (component_name, variable.name) in named:
            raise OrchestrateError(f"cannot record '{name}' twice ('{named[component_name, variable.name]}' "
                                   f"names it already): name each variable once in --variables")
        named[component_name, variable.name] = name
        chosen[component_name].append(variable)
    for component_name, component in components.items():
        component.recorded = chosen[component_name]


def expanded_patterns(components, names):
    """``names`` with each pattern (a name holding ``*``, any characters, or ``?``, one; a
    bracket is itself, as FMI names hold them) in place of the recordable "component.variable"
    names it matches, in the components' order. A variable an earlier name gave already is
    not given again; a pattern that matches nothing is an error."""
    given, expanded = set(), []
    for name in names:
        if "*" not in name and "?" not in name:
            given.add(name)
            expanded.append(name)
            continue
        pattern = re.compile("".join({"*": ".*", "?": "."}.get(c) or re.escape(c) for c in name) + r"\Z", re.S)
        matched = [full for component_name, component in components.items()
                   for variable_name, variable in component.variables.items()
                   if variable.type in MOVABLE_TYPES and pattern.match(full := f"{component_name}.{variable_name}")]
        if not matched:
            raise OrchestrateError(f"cannot record '{name}': the pattern matches no component.variable "
                                   f"(components: {', '.join(components)})")
        expanded.extend(full for full in matched if full not in given)
        given.update(matched)
    return expanded


def leave_out_aliases(plan):
    """Record each connected value once: the inputs that links set to their source's value
    unchanged are no columns of their own (the source's column is theirs). Not those of an
    iterated algebraic loop, which at a row hold the last iterate, within the tolerance of
    their source's value but not equal to it."""
    iterated = {id(link) for stage in plan.initial_stages + plan.stages if stage.loop for link in stage.links}
    aliases = {(link.target_component, link.target.name) for link in plan.links
               if (link.a, link.b) == (1.0, 0.0) and id(link) not in iterated}
    for name, component in plan.components.items():
        component.recorded = [v for v in component.recorded if (name, v.name) not in aliases]


def named_variable_of(name, components, names=None):
    """(component, variable) that ``name`` means: "component.variable", or a variable name
    only one component has (the rule of results.table.resolve_name); (None, None) if neither.
    ``names``: a dict that keeps the list of every "component.variable" from one call to the
    next, made at the first bare name."""
    component_name, variable_name = split_name(name, components)
    if component_name is None:
        names = {} if names is None else names
        if "qualified" not in names:
            names["qualified"] = [f"{c}.{v}" for c, plan in components.items() for v in plan.variables]
        full = resolve_name(name, names["qualified"], list(components))
        if full is not None:
            component_name, variable_name = split_name(full, components)
    return component_name, variable_name


def check_column_names(components):
    """Every recorded "component.variable" column is named once: a component "a.b" with a
    variable "x" and a component "a" with a variable "b.x" would both be "a.b.x"."""
    seen = {}
    for name, component in components.items():
        for variable in component.recorded:
            column = f"{name}.{variable.name}"
            if column in seen:
                raise OrchestrateError(f"the results would have two columns '{column}': component "
                                       f"'{seen[column]}' and component '{name}' (rename one, or choose "
                                       f"--variables)")
            seen[column] = name


# ------------------------------------------------------------------------------ FMUs
def component_plan(component, described=None, interface=None, remote=None):
    """The ComponentPlan of ``component`` after checking its connectors against its FMU;
    ``described`` ({FMU path: what read_fmu gave}) lets components of one FMU share one
    reading of it (a system of a thousand copies reads its FMU once). ``interface``: the
    one chosen for a component whose SSD leaves it open (make_plan says). ``remote``
    (isolation.remote.Remote): the component is served there, in co-simulation, and its FMU
    is what the server describes (the same as the SSP's archive, if it has one)."""
    where = f"component '{component.name}' ({component.source})"
    described = {} if described is None else described
    served, windows_only = None, False
    if remote is not None:
        model_description, variables, fmu_units, served = read_served(component, remote)
        if interface_of(component, model_description, CO_SIMULATION, where) != CO_SIMULATION:
            raise OrchestrateError(f"{where}: a served component runs in co-simulation, not {MODEL_EXCHANGE}")
        chosen_interface = CO_SIMULATION
    else:
        if component.fmu_path not in described:
            described[component.fmu_path] = read_fmu(component.fmu_path, where)
        model_description, variables, fmu_units, members = described[component.fmu_path]
        chosen_interface = interface_of(component, model_description, interface, where)
        kind = model_description.modelExchange if chosen_interface == MODEL_EXCHANGE \
            else model_description.coSimulation
        missing = missing_binary(members, kind.modelIdentifier, model_description.fmiVersion)
        if missing:  # an FMU with a Windows binary runs isolated under Wine, where Wine is
            windows_only = windows_binary(members, kind.modelIdentifier, model_description.fmiVersion) is not None
            why_not = windows_unavailable() if windows_only else None
            if not windows_only or why_not:
                raise OrchestrateError(f"{where}: " + (without_wine(missing, why_not) if why_not else missing))
    for connector in component.connectors.values():
        variable = variables.get(connector.name)
        if variable is None:
            raise OrchestrateError(f"{where}: connector '{connector.name}' is not a variable of the FMU")
        if connector.kind != variable.causality and connector.kind != "inout":
            raise OrchestrateError(f"{where}: connector '{connector.name}' has kind '{connector.kind}' "
                                   f"but the FMU variable is '{variable.causality}'")
        fmu_type = SSP_TYPES.get(variable.type, variable.type)
        if connector.type_name is not None and connector.type_name != fmu_type:
            raise OrchestrateError(f"{where}: connector '{connector.name}' is {connector.type_name} "
                                   f"but the FMU variable is {variable.type}")
        fmu_unit = variable_unit(variable)
        if connector.unit and fmu_unit and connector.unit != fmu_unit:
            raise OrchestrateError(f"{where}: connector '{connector.name}' declares unit "
                                   f"'{connector.unit}' but the FMU variable has '{fmu_unit}'")
    recorded = [variables[c.name] for c in component.connectors.values()
                if c.kind in ("input", "output", "inout") and variables[c.name].type in MOVABLE_TYPES]
    return ComponentPlan(component.name, component.fmu_path, model_description, variables,
                         fmu_units, recorded, chosen_interface,
                         component.isolated or windows_only or remote is not None, windows_only, remote, served)


def interface_of(component, model_description, interface, where):
    """CO_SIMULATION or MODEL_EXCHANGE for ``component``: what its SSD's implementation names
    (SSP 1.0: "it is an error if the specified type of FMU implementation is not present"),
    else ``interface`` (the run's choice), else co-simulation where the FMU has it."""
    offered = [name for name, kind in ((CO_SIMULATION, model_description.coSimulation),
                                       (MODEL_EXCHANGE, model_description.modelExchange)) if kind is not None]
    implementation = getattr(component, "implementation", "any") or "any"
    if implementation not in ("any",) + INTERFACES:
        raise OrchestrateError(f"{where}: implementation '{implementation}' is none of any, "
                               f"{', '.join(INTERFACES)} (SSP 1.0)")
    if interface is not None and interface not in INTERFACES:
        raise OrchestrateError(f"interface '{interface}' is none of {', '.join(INTERFACES)}")
    wanted = implementation if implementation != "any" else interface
    if wanted is None:
        return offered[0]
    if wanted not in offered:
        asked = f"its implementation=\"{wanted}\"" if implementation != "any" else f"--interface {wanted}"
        raise OrchestrateError(f"{where}: {asked}, but the FMU offers {' and '.join(offered)} only")
    return wanted


def read_served(component, remote):
    """(model description, {name: variable}, {name: Unit}, the modelDescription.xml) of the
    FMU served at ``remote`` for ``component``, checked as read_fmu checks an archive's, and
    against the SSP's archive when there is one (its GUID or instantiationToken)."""
    where = f"remote component '{component.name}' at {remote.address}"
    xml = served_description(component.name, remote)
    with tempfile.TemporaryDirectory(prefix="served-") as folder:
        path = Path(folder) / "modelDescription.xml"
        path.write_bytes(xml)
        try:
            model_description = read_model_description(str(path))
        except Exception as error:  # fmpy raises plain Exceptions for every kind of bad description
            raise OrchestrateError(f"{where}: the server's modelDescription.xml is not readable: "
                                   f"{one_line(error)}") from None
    if model_description.fmiVersion not in ("2.0", "3.0") or model_description.coSimulation is None:
        raise OrchestrateError(f"{where}: the served FMU is not FMI 2.0 or 3.0 co-simulation")
    if component.fmu_path is not None:
        archive = read_model_description(str(component.fmu_path), validate=False)
        if archive.guid != model_description.guid:
            raise OrchestrateError(f"{where}: the server serves another FMU than the SSP's {component.source} "
                                   f"(its {'instantiationToken' if archive.fmiVersion == '3.0' else 'GUID'} "
                                   f"is {model_description.guid}, the archive's {archive.guid})")
    variables = {v.name: v for v in model_description.modelVariables}
    fmu_units = {u.name: checked_unit(unit_from_fmpy(u), f"{where}: UnitDefinitions")
                 for u in model_description.unitDefinitions}
    return model_description, variables, fmu_units, xml


def read_fmu(fmu_path, where):
    """(model description, {name: variable}, {name: Unit}, the archive's member names) of the
    FMU at ``fmu_path``, checked: FMI 2.0 or 3.0, co-simulation or model exchange."""
    try:
        model_description = read_model_description(str(fmu_path))
    except Exception as error:  # fmpy raises plain Exceptions for every kind of bad FMU
        raise OrchestrateError(f"{where}: not a readable FMU: {one_line(error)}") from None
    if model_description.fmiVersion not in ("2.0", "3.0"):
        raise OrchestrateError(f"{where}: FMI {model_description.fmiVersion} is not supported (2.0 or 3.0)")
    if model_description.coSimulation is None and model_description.modelExchange is None:
        raise OrchestrateError(f"{where}: the FMU supports neither co-simulation nor model exchange")
    with zipfile.ZipFile(fmu_path) as archive:  # checked when the system was opened
        members = archive.namelist()
    variables = {v.name: v for v in model_description.modelVariables}
    fmu_units = {u.name: checked_unit(unit_from_fmpy(u), f"{where}: UnitDefinitions")
                 for u in model_description.unitDefinitions}
    return model_description, variables, fmu_units, members


# ------------------------------------------------------------------------------ connections
def resolve_link(system, components, connection):
    text = f"connection {connection.start} -> {connection.end}"
    source_component = components[connection.start_element]
    target_component = components[connection.end_element]
    source = source_component.variables[connection.start_connector]
    target = target_component.variables[connection.end_connector]
    problem = connection_problem(connection.start, source, connection.end, target, MOVABLE_TYPES,
                                 (source_component.fmi_version, target_component.fmi_version))
    if problem:
        raise OrchestrateError(f"{text}: {problem}")
    a, b = 1.0, 0.0
    if source.type not in REAL_TYPES:
        # SSP 1.0: LinearTransformation is for Real connections; others move their value as is
        if (connection.factor, connection.offset) != (1.0, 0.0):
            raise OrchestrateError(f"{text}: a LinearTransformation applies to Real connections only, "
                                   f"this one is {SSP_TYPES[source.type]}")
        return Link(connection.start_element, source, connection.end_element, target, 1.0, 0.0)
    if not connection.suppress_unit_conversion:
        a, b = unit_conversion(system, components, connection, text)
    # SSP: the unit conversion comes first, the LinearTransformation acts in the target unit
    a, b = connection.factor * a, connection.factor * b + connection.offset
    if not (math.isfinite(a) and math.isfinite(b)):
        raise OrchestrateError(f"{text}: its unit conversion and transformation give target = "
                               f"{a!r} x source + {b!r}, not finite numbers")
    return Link(connection.start_element, source, connection.end_element, target, a, b)


def unit_conversion(system, components, connection, text):
    source_unit = connector_unit(system, components, connection.start_element, connection.start_connector)
    target_unit = connector_unit(system, components, connection.end_element, connection.end_connector)
    if source_unit is None or target_unit is None or source_unit == target_unit:
        return 1.0, 0.0
    source, target = (find_unit(system, components[element], name, text) for element, name in
                      ((connection.start_element, source_unit), (connection.end_element, target_unit)))
    result = conversion(source, target)
    if result is None:
        raise OrchestrateError(f"{text}: unit '{source.name}' ({source.dimension()}) "
                               f"cannot be converted to '{target.name}' ({target.dimension()})")
    return result


def connector_unit(system, components, element, connector_name):
    """The unit name of a connector: its SSD unit, else the FMU variable's."""
    connector = system.components[element].connectors[connector_name]
    return connector.unit or variable_unit(components[element].variables[connector_name])


def find_unit(system, component, name, text):
    """The definition of unit ``name``: the SSD's Units, else the FMU's UnitDefinitions."""
    unit = system.units.get(name) or component.units.get(name)
    if unit is None:
        raise OrchestrateError(f"{text}: unit '{name}' is defined neither in the SSD's Units nor "
                               f"in the UnitDefinitions of component '{component.name}'")
    return unit


# ------------------------------------------------------------------------------ parameters
def resolve_parameters(system, components, parameter_sets):
    """(component, variable, value) of every value of ``parameter_sets``, in the order they
    apply. A variable that two bindings set is the later binding's, as SSP 1.0 says
    (ssd:ParameterBinding: "parameter values in ParameterBinding sources appearing at a
    succeeding position in the element order taking priority over prior sources"), with a
    warning naming both; a set chosen by name (``--parameter-set``) replaces the bindings'
    values silently, which is what it is chosen for."""
    values, bound = [], {}
    chosen = [id(s) for s in system.alternative_sets or []]
    for parameter_set in parameter_sets:
        for parameter in parameter_set.values:
            component_name, variable_name = split_parameter_name(parameter_set, parameter.name, components)
            component = components[component_name]
            where = f"parameter '{parameter.name}' in {parameter_set.origin}"
            variable = start_value_variable(component.variables, component_name, variable_name, where)
            value = checked_value(variable, parameter_value(system, component, variable, parameter, where),
                                  where, component.fmi_version == "3.0")
            if parameter_set.from_user:  # the FMUs' own sets are the FMUs' authors' to keep in range
                value = within_declared_range(variable, value, where)
            values.append((component_name, variable, value))
            if id(parameter_set) in chosen or parameter_set.from_user:  # chosen to replace what is bound
                continue
            key = (component_name, variable.name)
            if key in bound:
                earlier, earlier_value = bound[key]
                warn(f"'{component_name}.{variable.name}' is bound twice: {earlier_value!r} in {earlier}, then "
                     f"{value!r} in {parameter_set.origin}; the later binding applies (SSP 1.0)")
            bound[key] = (parameter_set.origin, value)
    return values






def resolve_start_values(components, start_values):
    """{"component.variable": (component, fmpy ModelVariable, value)} of ``start_values`` ({name: value
    or its text}), each checked: the variable exists and can take a start value, the value
    is of its type and within its type's range and the FMU's declared min and max."""
    resolved, every_name = {}, {}
    for name, given in start_values.items():
        where = f"start value {name}={given}"
        component_name, variable_name = named_variable_of(name, components, every_name)
        if component_name is None:
            raise OrchestrateError(f"{where}: no component.variable of that name (components: "
                                   f"{', '.join(components)})")
        component = components[component_name]
        variable = start_value_variable(component.variables, component_name, variable_name, where)
        value = given
        if isinstance(given, str) and variable.type != "String":
            value = parsed_value(variable, given, where)
        elif variable.type == "Enumeration":
            value = enumeration_number(variable, given, where)
        value = checked_value(variable, value, where, component.fmi_version == "3.0")
        resolved[f"{component_name}.{variable_name}"] = (component_name, variable,
                                                         within_declared_range(variable, value, where))
    return resolved


def split_parameter_name(parameter_set, name, components):
    if parameter_set.element is not None:
        return parameter_set.element, name
    component_name, variable_name = named_variable_of(name, components) if parameter_set.from_user \
        else split_name(name, components)
    if component_name is None:
        raise OrchestrateError(f"parameter '{name}' in {parameter_set.origin}: a system-level name must be "
                               f"'component.variable' with a component of {', '.join(components)}")
    return component_name, variable_name


def parameter_value(system, component, variable, parameter, where):
    fmu_type = SSP_TYPES.get(variable.type, variable.type)
    if fmu_type != parameter.type_name:
        raise OrchestrateError(f"{where}: a {parameter.type_name} value for the {variable.type} variable '{variable.name}'")
    if fmu_type == "Enumeration":
        return enumeration_number(variable, parameter.value, where)
    if fmu_type != "Real" or not parameter.unit:
        return parameter.value
    fmu_unit_name = variable_unit(variable)
    if not fmu_unit_name or fmu_unit_name == parameter.unit:
        return parameter.value
    where_units = f"{where}: unit conversion"
    source = find_unit(system, component, parameter.unit, where_units)
    target = find_unit(system, component, fmu_unit_name, where_units)
    result = conversion(source, target)
    if result is None:
        raise OrchestrateError(f"{where}: unit '{parameter.unit}' cannot be converted to '{fmu_unit_name}'")
    return result[0] * parameter.value + result[1]


# ------------------------------------------------------------------------------ model exchange
def plan_model_exchange(plan, graph, relative_tolerance, max_step):
    """The ModelExchangePlan of the plan's ME components (None without any): the links among
    them in dependency order, an algebraic loop among them refused, the scheme asked whether
    it takes them, CVODE's settings checked."""
    names = [name for name, component in plan.components.items() if component.model_exchange]
    if not names:
        for value, option in ((relative_tolerance, "--relative-tolerance"), (max_step, "--integrator-max-step")):
            if value is not None:
                raise OrchestrateError(f"{option} is for Model Exchange components, which CVODE integrates; "
                                       f"the system has none (each FMU of it steps itself in co-simulation)")
        return None
    co_simulation = [name for name in plan.components if name not in names]
    refusal = plan.scheme.model_exchange_refusal(bool(co_simulation))
    if refusal:
        raise OrchestrateError(f"--algorithm {plan.scheme.name} cannot apply: {refusal} (Model Exchange "
                               f"components: {', '.join(names)})")
    inside = set(names)
    links = [link for link in plan.links if link.source_component in inside and link.target_component in inside]
    me_graph = feedthrough_graph({name: plan.components[name] for name in names}, links)
    loops = algebraic_loops(me_graph)
    if loops:
        raise OrchestrateError("algebraic loop among the Model Exchange components: "
                               + "; ".join(" -> ".join(loop + loop[:1]) for loop in loops)
                               + " (their outputs must follow from their states and inputs in some order)")
    tolerance, step = checked_settings(relative_tolerance, max_step, plan.step_size)
    fed = any(link.target_component in inside and link.source_component not in inside for link in plan.links)
    return ModelExchangePlan(names, dependency_stages(me_graph, links, False), fed, tolerance, step)


# ------------------------------------------------------------------------------ coupling
def feedthrough_graph(components, links):
    """Edges between "component.variable" nodes: each connection (output -> input) and each
    declared direct feedthrough inside an FMU (input -> output)."""
    graph = {}
    connected_inputs = {}
    for link in links:
        graph.setdefault(link.source_name, []).append(link.target_name)
        connected_inputs.setdefault(link.target_component, set()).add(link.target.name)
    for name, component in components.items():
        inputs = connected_inputs.get(name, set())
        if not inputs:
            continue
        every_input = [v.name for v in component.variables.values() if v.causality == "input"]
        for unknown in component.model_description.outputs:
            output = unknown.variable
            if unknown.dependencies is None:  # absent attribute: depends on every input
                dependencies = every_input
            else:
                dependencies = [v.name for v in unknown.dependencies if v.causality == "input"]
            for input_name in dependencies:
                if input_name in inputs:
                    graph.setdefault(f"{name}.{input_name}", []).append(f"{name}.{output.name}")
    return graph


def strongly_connected(graph):
    """Tarjan's strongly connected components, iterative; returns (components, index of
    each node's component)."""
    nodes = list(dict.fromkeys(list(graph) + [n for targets in graph.values() for n in targets]))
    index, low, on_stack, stack, result = {}, {}, set(), [], []
    for root in nodes:
        if root in index:
            continue
        work = [(root, iter(graph.get(root, ())))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, successors = work[-1]
            advanced = False
            for successor in successors:
                if successor not in index:
                    index[successor] = low[successor] = len(index)
                    stack.append(successor)
                    on_stack.add(successor)
                    work.append((successor, iter(graph.get(successor, ()))))
                    advanced = True
                    break
                if successor in on_stack:
                    low[node] = min(low[node], index[successor])
            if advanced:
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                members = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    members.append(member)
                    if member == node:
                        break
                result.append(members[::-1])
    membership = {node: i for i, members in enumerate(result) for node in members}
    return result, membership


def algebraic_loops(graph):
    """Each feedthrough cycle as its variables in cycle order."""
    loops = []
    for members in strongly_connected(graph)[0]:
        if len(members) > 1:
            loops.append(cycle_through(graph, members))
    return loops


def cycle_through(graph, members):
    """One shortest cycle through the first member of a strongly connected set (for the
    message and the iteration order): breadth first, each node remembering its parent."""
    inside = set(members)
    start = members[0]
    parents = {start: None}
    frontier = deque([start])
    while frontier:
        node = frontier.popleft()
        for successor in graph.get(node, ()):
            if successor == start:
                cycle = []
                while node is not None:
                    cycle.append(node)
                    node = parents[node]
                return cycle[::-1]
            if successor in inside and successor not in parents:
                parents[successor] = node
                frontier.append(successor)
    return members


def dependency_stages(graph, links, iterate_loops):
    """Stages in dependency order: links whose sources no other link feeds come first, an
    algebraic loop becomes one iterated stage, and links of the same depth are batched.

    A link's depth is the longest chain of feedthrough behind its source; a source that
    depends on a target of a link always sits deeper than that link's source, so moving
    all links of one depth together never reads a value before it is set."""
    sccs, membership = strongly_connected(graph)
    depth = {}
    # Tarjan returns components in reverse topological order.
    for i in reversed(range(len(sccs))):
        depth.setdefault(i, 0)
        for node in sccs[i]:
            for successor in graph.get(node, ()):
                j = membership[successor]
                if j != i:
                    depth[j] = max(depth.get(j, 0), depth[i] + 1)
    stages = {}
    for link in links:
        i, j = membership[link.source_name], membership[link.target_name]
        key = (depth[i], 0 if i == j else 1, i if i == j else -1)
        stages.setdefault(key, []).append(link)
    result = []
    for key in sorted(stages):
        is_loop = key[1] == 0
        loop = cycle_through(graph, sccs[key[2]]) if is_loop and iterate_loops else None
        result.append(Stage(stages[key], loop))
    return result
