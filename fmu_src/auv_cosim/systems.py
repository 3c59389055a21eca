"""The AUV systems as SSP archives: each controller of the registry with the plant, wired
and parameterized as ``ssp/auv_systems.py`` (plain data) says, written by the generic SSP
writer. ``build_auv_ssps`` writes them into the build folder's ``ssp/``, building first the
FMUs they need."""

from pathlib import Path

import auv_core.parameters
from auv_cosim.ssp import auv_systems
from auv_cosim.ssp.auv_systems import (CONNECTIONS, DEFAULT_EXPERIMENT, INITIAL_OUTPUT, MEASURED,
                                       PARAMETER_CHANGES, TABLE_DEFAULTS)
from orchestrate import paths
from orchestrate.errors import OrchestrateError
from orchestrate.ssp import writer
from orchestrate.ssp.writer import SystemDescription, read_interface, write_ssp

from . import registry
from .build import build_python_fmus, model_fmu_is_up_to_date

#: What the archives are written from, besides the FMUs: a newer one means rewrite.
DESCRIPTION_SOURCES = (Path(auv_systems.__file__), Path(auv_core.parameters.__file__),
                       Path(__file__), Path(registry.__file__), Path(writer.__file__))


def auv_system(name, fmus, implementations=None):
    """The SystemDescription of the AUV system ``name`` (its controller's ``system``);
    ``fmus``: {model name: .fmu path} (a native twin's path for a native system);
    ``implementations``: {element: the interface it uses} (auv_systems.INTERFACE_VARIANTS)."""
    controller = registry.systems()[name]
    components = {"plant": fmus[registry.plant().name], "controller": fmus[controller.name]}
    return SystemDescription(name=name, components=components, connections=CONNECTIONS,
                             parameter_sets=parameter_sets(components),
                             description=controller.description, implementations=dict(implementations or {}),
                             **DEFAULT_EXPERIMENT)


def needed_models(name):
    return [registry.plant().name, registry.systems()[name].name]


def parameter_sets(components):
    """Every set complete: each is the defaults of every table parameter the component's
    FMU has, with the set's changes; so an engine that applies one set, whichever, gets a
    whole configuration and never a mix of two."""
    defaults = {element: component_defaults(element, fmu) for element, fmu in components.items()}
    sets = {}
    for set_name, changes in PARAMETER_CHANGES.items():
        if not applies(changes, defaults):
            continue
        sets[set_name] = {}
        for element, values in defaults.items():
            values = dict(values)
            for variable, change in changes.get(element, {}).items():
                values[variable] = change(values[variable]) if callable(change) else change
            sets[set_name][element] = values
    return sets


def applies(changes, defaults):
    """Whether every variable a set changes is a parameter of its component: a set of one
    controller's gains (``matched_convergence``) belongs to that controller's system only."""
    return all(element in defaults and set(values) <= set(defaults[element]) for element, values in changes.items())


def component_defaults(element, fmu):
    """The table defaults of the FMU's parameters, and for the controller its inputs'
    start values: the plant's initial outputs. An engine that reads the controller's
    outputs before it has set the inputs (Ecos does, after applying a named set) then sees
    the vehicle where it starts, not at the origin, which lies on the helix axis where the
    path is undefined and the controller would refuse to step."""
    variables = read_interface(fmu, element).variables
    values = {name: TABLE_DEFAULTS[name] for name, v in variables.items()
              if v.causality == "parameter" and name in TABLE_DEFAULTS}
    if element == "controller":
        values |= {name: TABLE_DEFAULTS[INITIAL_OUTPUT[name]] for name in MEASURED}
    return values


def write_auv_ssp(name, fmus, target, implementations=None):
    """Write the AUV system ``name`` to ``target``; ``fmus``: {model name: .fmu path};
    ``implementations`` as auv_system takes them."""
    return write_ssp(auv_system(name, fmus, implementations), target)


def build_auv_ssps(names=None, rebuild=False, fmu_dir=None, ssp_dir=None):
    """Write <ssp_dir>/<name>.ssp for the AUV systems ``names`` (default: all), building
    first the Python FMUs they need (all of them if ``rebuild``, else those missing or older
    than their sources); an archive is written again when missing, older than its sources,
    or on ``rebuild``. {name: path}"""
    fmu_dir, ssp_dir = Path(fmu_dir or paths.fmu_dir()), Path(ssp_dir or paths.ssp_dir())
    known = registry.systems()
    names = list(known) if names is None else list(names)
    unknown = [name for name in names if name not in known]
    if unknown:
        raise OrchestrateError(f"no AUV system named {', '.join(unknown)} (known: {', '.join(known)})")
    needed = list(dict.fromkeys(model for name in names for model in needed_models(name)))
    missing = needed if rebuild else [m for m in needed
                                      if not model_fmu_is_up_to_date(registry.MODELS[m], fmu_dir)]
    if missing:
        build_python_fmus(fmu_dir, names=missing)
    fmus = {model: fmu_dir / f"{model}.fmu" for model in needed}
    written = {}
    for name in names:
        target = ssp_dir / f"{name}.ssp"
        sources = [*DESCRIPTION_SOURCES, *(fmus[model] for model in needed_models(name))]
        if rebuild or not paths.is_up_to_date(target, sources):
            write_auv_ssp(name, fmus, target)
        written[name] = target
    return written


def default_system(rebuild=False):
    """The default AUV system's archive, built first if missing or stale."""
    return build_auv_ssps([auv_systems.DEFAULT_SYSTEM], rebuild=rebuild)[auv_systems.DEFAULT_SYSTEM]
