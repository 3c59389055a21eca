"""The AUV systems as SSP packages: the one description of their structure and parameter
sets, from which ``orchestrate build`` writes build/ssp/auv_sp.ssp and auv_backstepping.ssp
(``orchestrate.ssp_write`` turns it into SystemStructure.ssd and .ssv files).

Every number comes from ``auv_core.parameters``; the parameter sets are the table's
defaults and declared changes to them.
"""

from auv_core.parameters import ALL_TABLES, DISTURBANCES, INITIAL_STATE, MODEL
from orchestrate.ssp_write import SystemDescription, read_interface

#: System name -> (controller FMU, description). The plant is AuvPlant in every variant.
VARIANTS = {
    "auv_sp": ("SpController",
               "Underactuated AUV, 3D helix following, singular-perturbation controller"),
    "auv_backstepping": ("BacksteppingController",
                         "Underactuated AUV, 3D helix following, backstepping controller"),
}
DEFAULT_SYSTEM = "auv_sp"
PLANT_FMU = "AuvPlant"

#: The plant's measured state, fed to the controller; the controller's torques, fed back.
MEASURED = ("x", "y", "z", "theta", "psi", "u", "v", "w", "q", "r")
TORQUES = ("tau_q", "tau_r")
CONNECTIONS = [(f"plant.{name}", f"controller.{name}") for name in MEASURED] + \
              [(f"controller.{name}", f"plant.{name}") for name in TORQUES]

#: The table parameter each measured output starts at (u is the constant surge speed).
INITIAL_OUTPUT = {name: f"{name}0" for name in MEASURED if name != "u"} | {"u": "surge_speed"}

#: The plant's hydrodynamic coefficients in the perturbed_model set: the true vehicle is
#: 20 % off the nominal model the controller uses (masses heavier, damping stronger, so
#: the plant is harder to turn than the controller believes).
HYDRODYNAMIC_COEFFICIENTS = ("m11", "m22", "m33", "m55", "m66", "Y_v", "Y_vv", "Z_w", "Z_ww",
                             "M_q", "M_qq", "N_r", "N_rr")
PERTURBATION_FACTOR = 1.2

#: Changes to the defaults, per set and component: {variable: value or function of default}.
#: The first set, ``paper`` (the paper's section 5), is the default of every engine.
PARAMETER_CHANGES = {
    "paper": {},
    "no_disturbance": {"plant": {"disturbance_enabled": False}},
    "perturbed_model": {"plant": {name: lambda default: PERTURBATION_FACTOR * default
                                  for name in HYDRODYNAMIC_COEFFICIENTS}},
}

DEFAULT_EXPERIMENT = {"start_time": 0.0, "stop_time": 600.0, "step_size": 0.01}
TABLE_DEFAULTS = {p.name: p.default for table in ALL_TABLES for p in table}

# the names above must be table parameters: a typo would silently bind nothing
assert set(HYDRODYNAMIC_COEFFICIENTS) <= {p.name for p in MODEL}
assert set(INITIAL_OUTPUT.values()) <= {p.name for p in INITIAL_STATE + MODEL}
assert "disturbance_enabled" in {p.name for p in DISTURBANCES}


def auv_system(name, fmus):
    """The SystemDescription of variant ``name``; ``fmus``: {model identifier: .fmu path}."""
    controller_fmu, description = VARIANTS[name]
    components = {"plant": fmus[PLANT_FMU], "controller": fmus[controller_fmu]}
    return SystemDescription(name=name, components=components, connections=CONNECTIONS,
                             parameter_sets=parameter_sets(components), description=description,
                             **DEFAULT_EXPERIMENT)


def parameter_sets(components):
    """Every set complete: each is the defaults of every table parameter the component's
    FMU has, with the set's changes; so an engine that applies one set, whichever, gets a
    whole configuration and never a mix of two."""
    defaults = {element: component_defaults(element, fmu) for element, fmu in components.items()}
    sets = {}
    for set_name, changes in PARAMETER_CHANGES.items():
        sets[set_name] = {}
        for element, values in defaults.items():
            values = dict(values)
            for variable, change in changes.get(element, {}).items():
                values[variable] = change(values[variable]) if callable(change) else change
            sets[set_name][element] = values
    return sets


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
