"""Behaviour checks of the variables: every one readable, exact starts kept, NaN inputs
refused, outputs depending on the inputs they declare and no others."""

import ctypes
import math

from fmpy.fmi1 import FMICallException

from ..errors import listed
from ..fmi import log
from ..fmi.driver import FATAL, REFUSED, status_name
from ..fmi.termination import TerminateRequested
from ..fmi.variables import REAL_TYPES
from . import proxied
from .declare import Finding, Questionable, behaviour_check, passed, skipped, warned
from .driver import Driver, instantiated, start_values
from .runs import PROBE_AFTER_STEPS, Experiment, perturbed, run, same_value
from .static import TYPES_WITHOUT_START

@behaviour_check(
    "readable variables",
    fmi2="FMI 2.0.3 §2.1.7 fmi2Get{Real,Integer,Boolean,String}, allowed for every variable after "
         "initialization (§4.2.4), the independent variable included (§2.2.7: its value can be "
         "inquired with fmi2GetReal); a refusal fails, a time that is not the communication point "
         "is a warning",
    fmi3="FMI 3.0 'Getting and Setting Variable Values' fmi3Get{VariableType}, the independent "
         "variable included; a refusal fails, a time that is not the communication point is a "
         "warning",
    fails="the getter of its type refuses a declared scalar variable after initialization or after "
          "the first step",
    warns="the independent variable reads a time other than the communication point",
    skips="the FMU declares no variable a scalar getter reads")
def readable_variables(unzip_dir, md):
    """Every declared variable can be read with the getter of its type, right after
    initialization and after the first step (both standards allow any variable to be read
    there), the independent variable included: FMI 2.0 and 3.0 say its "actual value can be
    inquired with fmi2GetReal / fmi3Get{VariableType}", and that value is the current
    communication point. A refusal names the variable, its value reference and the call."""
    experiment = Experiment(md)
    driver = instantiated(unzip_dir, md, "readable_variables")
    # the getter of every type (the driver's accessors), String and Binary included, which
    # no other check reads; clocks are read only in event mode, so not here
    readers = driver.accessors
    readable, not_read, not_forwarded = [], {}, {}
    for variable in md.modelVariables:
        if getattr(variable, "dimensions", None):
            not_read.setdefault("arrays", []).append(variable.name)
        elif variable.type in proxied.not_forwarded_types(unzip_dir):
            not_forwarded.setdefault(variable.type, []).append(variable.name)
        elif getattr(variable, "clocks", None) or variable.type not in readers:
            not_read.setdefault("clocks and clocked variables" if variable.type == "Clock" or
                                getattr(variable, "clocks", None) else f"type {variable.type}",
                                []).append(variable.name)
        else:
            readable.append(variable)
    if not readable:
        return skipped("the FMU declares no variable a scalar getter reads")
    driver.initialize(experiment.start, experiment.stop)
    problems, lagging = read_each(driver, readable, readers, "after exitInitializationMode", experiment.start)
    ended = None
    try:
        driver.require_step(experiment.start, experiment.step)
    except TerminateRequested as request:  # legal: the reads before it are judged
        ended = f"{request} (legal): no reads after the first doStep"
    else:
        refused, late = read_each(driver, readable, readers, "after the first doStep", experiment.time(1))
        problems, lagging = problems + refused, lagging + late
    driver.free()
    info = [f"not read ({kind}, which need calls this check does not make): {', '.join(names)}"
            for kind, names in not_read.items()] + \
        [f"not read (type {kind}, whose getter the isolation proxy does not forward): {', '.join(names)}"
         for kind, names in not_forwarded.items()] + ([ended] if ended else [])
    if problems or lagging:
        problems += lagging
        shown = listed(problems)
        message = (f"{len(problems)} read{'s' if len(problems) > 1 else ''} of declared variables "
                   f"refused or wrong: {shown}")
        if len(problems) > len(lagging):
            raise Finding(message, info)
        # read, but not the communication point: no "shall" equates the two (an FMU whose
        # fixed solver step is longer than the communication step may report its own time)
        raise Questionable(f"the independent variable read {len(lagging)} time{'s' if len(lagging) > 1 else ''} "
                           f"away from the communication point: {shown}", info)
    return passed(f"all {len(readable)} declared variables read after initialization and after a step",
                  info)


def read_each(driver, variables, readers, moment, time):
    """Read each variable alone with the getter of its type: (the refusals, the reads of the
    independent variable that are not the communication point), as sentences."""
    problems, lagging = [], []
    logged_messages = log.LOGS.setdefault(driver.name, [])
    for variable in variables:
        function = f"{driver.prefix}Get{readers[variable.type]}"
        where = (f"'{variable.name}' (value reference {variable.valueReference}, {variable.causality}): "
                 f"{function} {moment} at t = {time:g} s")
        logged = len(logged_messages)
        try:
            (value,) = getattr(driver.fmu, "get" + readers[variable.type])([variable.valueReference])
        except FMICallException as error:
            said = [text for level, text in logged_messages[logged:] if level >= REFUSED]
            problems.append(f"{where} returned {status_name(error.status)}"
                            + (f": {' '.join(said[-1].split())[:200]}" if said else ""))
            continue
        if variable.causality == "independent" and not (
                isinstance(value, float) and math.isclose(value, time, rel_tol=1e-12, abs_tol=1e-12)):
            lagging.append(f"{where} read {value!r}, not the current communication point")
    return problems, lagging


@behaviour_check(
    "NaN inputs",
    fmi2="no clause: FMI 2.0.3 does not require an FMU to refuse NaN, so NaN accepted is a warning;"
         " fmi2Fatal for it is one too (§2.1.3: the instance is lost)",
    fmi3="no clause: FMI 3.0 does not require an FMU to refuse NaN; a warning",
    warns="a NaN on a Real input is accepted by the set call and the next doStep, or answered with "
          "fatal",
    skips="the FMU has no Real inputs, or asks to terminate before the probe point")
def nan_inputs(unzip_dir, md):
    """A NaN on each Real input is refused at the set call or at the next doStep."""
    experiment = Experiment(md)
    probe = Driver(unzip_dir, md, "probe")
    real_inputs = [v for v in probe.input_variables if v.type in REAL_TYPES]
    if not real_inputs:
        return skipped("the FMU has no Real inputs")
    outcomes = {}
    for variable in real_inputs:
        driver = instantiated(unzip_dir, md, f"nan_{variable.name}")
        run(driver, experiment, PROBE_AFTER_STEPS)
        if driver.terminated_at is not None:
            return skipped(f"the FMU asked to terminate before t = {experiment.time(PROBE_AFTER_STEPS):g} s")
        time = experiment.time(PROBE_AFTER_STEPS)
        where = f"{driver.prefix}Set{driver.accessors[variable.type]}"
        status = driver.set_value(variable, math.nan)
        if status < REFUSED:
            where, status = "the next doStep", driver.step(time, experiment.step)
        if status < REFUSED:
            raise Questionable(f"input '{variable.name}' = NaN at t = {time:g} s was accepted silently: "
                          f"the set call and the next doStep returned ok")
        if status == FATAL:
            raise Questionable(f"input '{variable.name}' = NaN at t = {time:g} s was answered with status "
                          f"fatal at {where}: expected discard or error (the instance stays usable)")
        outcomes.setdefault(f"refused at {where} with {status_name(status)}", []).append(variable.name)
        driver.free()
    return passed(f"NaN refused on all {len(real_inputs)} Real inputs",
                  [f"{outcome}: {', '.join(names)}" for outcome, names in outcomes.items()])


@behaviour_check(
    "dependencies",
    fmi2="FMI 2.0.3 §2.2.8 Outputs dependencies: an output depends on no input it does not list (a "
         "listed one that does not show is a warning)",
    fmi3="FMI 3.0 'Model Structure' Output dependencies: an output depends on no input it does not "
         "list",
    fails="an output changes with an input it declares no dependency on, at the start values or "
          "with the Real inputs moved off them",
    warns="a declared dependency shows neither at the start values nor with the Real inputs moved "
          "off them",
    skips="the FMU has no inputs or no outputs, or asks to terminate before the probe point")
def dependencies(unzip_dir, md):
    """Perturb each input at a communication point and see which outputs change before the
    next step; a change the Outputs dependencies do not declare is a finding. A declared
    dependency that does not show with the inputs at their start values is probed again with
    every Real input moved off its start value (``off_start_point``): start values are often
    a point of symmetry (zero angles and side speeds, a vehicle on a radius of its path),
    where a partial derivative vanishes that does not vanish anywhere near it."""
    experiment = Experiment(md)
    driver = Driver(unzip_dir, md, "dependencies")
    if not driver.input_variables or not driver.output_variables:
        return skipped("the FMU has no inputs" if not driver.input_variables else "the FMU has no outputs")
    declared = declared_dependencies(md)
    driver.instantiate()
    run(driver, experiment, PROBE_AFTER_STEPS)
    if driver.terminated_at is not None:
        return skipped(f"the FMU asked to terminate before t = {experiment.time(PROBE_AFTER_STEPS):g} s")
    time = experiment.time(PROBE_AFTER_STEPS)
    starts = start_values(driver.input_variables)
    undeclared, hidden = compare_dependencies(declared, observed_changes(driver, starts))
    shown_off_start = []
    if hidden and not undeclared:
        moved = off_start_point(starts)
        set_inputs(driver, moved, "off its start value")
        undeclared, still_hidden = compare_dependencies(declared, observed_changes(driver, moved))
        set_inputs(driver, starts, "back to its start value")
        shown_off_start = [pair for pair in hidden if pair not in still_hidden]
        hidden = [pair for pair in hidden if pair in still_hidden]
        where = f"at t = {time:g} s, with the Real inputs moved off their start values"
    else:
        where = f"at t = {time:g} s"
    driver.free()
    info = [f"'{output}' declares a dependency on '{input_name}' that did not show {where} "
            f"(it may be inactive there)" for output, input_name in hidden]
    if shown_off_start:
        info.append(f"{len(shown_off_start)} declared dependenc{'ies' if len(shown_off_start) > 1 else 'y'} "
                    f"showed only with the Real inputs moved off their start values: "
                    + ", ".join(f"'{output}' on '{input_name}'" for output, input_name in shown_off_start))
    if undeclared:
        raise Finding(f"{where}, outputs change with inputs they declare no dependency on "
                      f"(a master would order them wrongly): {'; '.join(undeclared)}", info)
    if hidden:
        return warned(f"every output change observed at t = {time:g} s is declared, but "
                      f"{len(hidden)} declared dependenc{'ies' if len(hidden) > 1 else 'y'} did not show", info)
    return passed(f"every output change observed at t = {time:g} s is declared", info)


def observed_changes(driver, point):
    """{input: names of the outputs that change when it alone moves by 1e-3 either way}, the
    inputs being at ``point`` ({variable: value}) and set back to it after each move."""
    baseline = driver.read_outputs()
    changes = {}
    for variable, value in point.items():
        changed = set()
        for scale in (1e-3, -1e-3):
            moved = perturbed(variable, value, scale)
            if moved is None:
                continue
            driver.require(driver.set_value(variable, moved), f"setting input '{variable.name}' = {moved!r}")
            changed |= {o.name for o, a, b in zip(driver.output_variables, baseline, driver.read_outputs())
                        if not same_value(a, b)}
            driver.require(driver.set_value(variable, value), f"setting input '{variable.name}' back")
        changes[variable] = changed
    return changes


def compare_dependencies(declared, changes):
    """(the changes no dependency declares, as sentences; the declared (output, input) pairs
    that did not change), ``declared`` as ``declared_dependencies`` gives it."""
    undeclared, hidden = [], []
    for variable, changed in changes.items():
        for output, depends in declared.items():
            if depends is None:
                continue  # no dependency list: the output may depend on every input
            if output in changed and variable.name not in depends:
                undeclared.append(f"'{output}' changes with input '{variable.name}'")
            elif output not in changed and variable.name in depends:
                hidden.append((output, variable.name))
    return undeclared, hidden


def off_start_point(starts):
    """The start values with each Real input moved by 1 % to 2 % of its size (at least 0.01),
    a different amount for each, inside its range: a point of no symmetry near the start."""
    point = dict(starts)
    reals = [variable for variable in starts if variable.type in REAL_TYPES]
    for position, variable in enumerate(reals):
        moved = perturbed(variable, starts[variable], 0.01 * (1 + position / len(reals)))
        if moved is not None:
            point[variable] = moved
    return point


def set_inputs(driver, point, what):
    for variable, value in point.items():
        driver.require(driver.set_value(variable, value), f"setting input '{variable.name}' {what} ({value!r})")


def declared_dependencies(md):
    """{output name: set of input names it declares, or None for "depends on every known"}."""
    declared = {}
    for unknown in md.outputs:
        if unknown.dependencies is None:
            declared[unknown.variable.name] = None
        else:
            declared[unknown.variable.name] = {v.name for v in unknown.dependencies}
    return declared


@behaviour_check(
    "start values kept",
    fmi2="FMI 2.0.3 §2.2.7 start with initial = exact: the value the variable has until it is set; "
         "read in initialization mode, where §4.2.4 allows fmi2Get{Real,Integer,Boolean,String}",
    fmi3="FMI 3.0 'Definition of Model Variables' start with initial = exact; read in "
         "Initialization Mode (fmi3Get{VariableType} allowed there)",
    fails="in initialization mode, nothing set, a variable with an exact start reports another "
          "value, or its getter refuses",
    skips="no variable has an exact start value")
def start_values_kept(unzip_dir, md):
    """Every variable whose start is exact (initial = "exact", the default of parameters,
    constants and FMI 3.0 inputs) reports that start when it is first readable: in
    initialization mode, nothing set (fmi2/fmi3Get* are allowed there; the Instantiated
    state allows no get). One get call per variable, so a refusal names its variable."""
    experiment = Experiment(md)
    fmi3 = md.fmiVersion.startswith("3")
    exact = [v for v in md.modelVariables if v.initial == "exact" and v.start is not None
             and v.type not in TYPES_WITHOUT_START]
    if not exact:
        return skipped("no variable has an exact start value")
    unread = [v.name for v in exact if v.type in proxied.not_forwarded_types(unzip_dir)]
    exact = [v for v in exact if v.name not in unread]
    if not exact:
        return skipped(f"the isolation proxy does not forward the getter of the only variables with an exact "
                       f"start ({', '.join(unread)})")
    driver = instantiated(unzip_dir, md, "start_values")
    driver.require(driver.enter_initialization(experiment.start, experiment.stop),
                   "entering initialization mode")
    differences, refused = [], []
    for variable in exact:
        declared = declared_start(variable, fmi3)
        getter = getattr(driver.fmu, "get" + driver.accessors[variable.type])
        arguments = ([variable.valueReference], len(declared)) if fmi3 else ([variable.valueReference],)
        values = driver.call(getter, *arguments)
        label = f"'{variable.name}' (value reference {variable.valueReference})"
        if values is None:
            refused.append(f"{label}: {driver.prefix}Get{driver.accessors[variable.type]} returned "
                           f"{status_name(driver.statuses[-1])}{driver.last_message()}")
            continue
        reported = [reported_value(variable, value) for value in values]
        if reported != declared:
            shown = (lambda values: values[0] if len(values) == 1 else values)
            differences.append(f"{label}: declared start {shown(declared)!r}, reported {shown(reported)!r}")
    driver.free()
    info = [f"not read (the isolation proxy does not forward their getter): {', '.join(unread)}"] if unread else []
    if refused or differences:
        raise Finding("in initialization mode, nothing set: " + listed(refused + differences), info)
    return passed(f"all {len(exact)} variables with an exact start report it in initialization mode", info)


def declared_start(variable, fmi3):
    """The declared start as the getter returns it: a list (FMI 3.0 arrays have several)."""
    text = variable.start
    if variable.type == "String":
        return [text]
    if variable.type == "Binary":
        return [bytes.fromhex(text) if isinstance(text, str) else bytes(text)]
    tokens = text.split() if isinstance(text, str) else [text]
    if variable.type == "Boolean":
        return [token in (True, "true", "1", 1) for token in tokens]
    if variable.type == "Float32":
        return [float(ctypes.c_float(float(token)).value) for token in tokens]
    if variable.type in REAL_TYPES:
        return [float(token) for token in tokens]
    return [int(token) for token in tokens]


def reported_value(variable, value):
    if variable.type == "String":
        return value.decode("utf-8") if isinstance(value, bytes) else value
    if variable.type == "Boolean":
        return bool(value)
    if variable.type in REAL_TYPES:
        return float(value)
    if variable.type == "Binary":
        return bytes(value)
    return int(value)
