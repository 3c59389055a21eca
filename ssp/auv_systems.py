"""The AUV systems as data: their structure (connections), parameter sets and default
experiment, from which ``auv_cosim.systems`` writes the SSP archives (auv_sp.ssp,
auv_backstepping.ssp, ...). Plain data: nothing here writes a file.

Every number comes from ``auv_core.parameters``; the parameter sets are the table's
defaults and declared changes to them.
"""

from auv_core.parameters import (ALL_TABLES, BACKSTEPPING_GAINS, BACKSTEPPING_MATCHED_CONVERGENCE, DISTURBANCES,
                                 INITIAL_STATE, MODEL)

#: The system ``orchestrate run`` runs when given none. Each controller of the registry
#: (auv_cosim.registry) names the system it makes with the plant: auv_sp, auv_backstepping.
DEFAULT_SYSTEM = "auv_sp"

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
#: The first set, ``paper`` (the paper's section 5 where it fixes a value, docs/model.md#choices
#: where the project does), is the default of every engine.
PARAMETER_CHANGES = {
    "paper": {},
    "no_disturbance": {"plant": {"disturbance_enabled": False}},
    "perturbed_model": {"plant": {name: lambda default: PERTURBATION_FACTOR * default
                                  for name in HYDRODYNAMIC_COEFFICIENTS}},
    # fin-sized actuators: the limits' values and their sources are in auv_core.parameters
    "saturated": {"plant": {"torque_limit_enabled": True, "rate_limit_enabled": True}},
    # the backstepping baseline's first, hand tuning (its reason in auv_core.parameters); a set
    # that changes a variable a system's components lack is not written into that system
    "matched_convergence": {"controller": dict(BACKSTEPPING_MATCHED_CONVERGENCE)},
}

#: The interface variants of each native system, by the suffix of their archive's name
#: (auv_sp_native_me.ssp, ...): the components the master integrates as Model Exchange (one
#: ODE) rather than steps. "_me": the whole loop one ODE, no communication-step delay; "_me_plant":
#: the plant integrated, the controller sampled at the communication step, as a Simulink model
#: places a discrete controller around an FMU Import block of the plant.
INTERFACE_VARIANTS = {"": {},
                      "_me": {"plant": "ModelExchange", "controller": "ModelExchange"},
                      "_me_plant": {"plant": "ModelExchange", "controller": "CoSimulation"}}

DEFAULT_EXPERIMENT = {"start_time": 0.0, "stop_time": 600.0, "step_size": 0.01}
TABLE_DEFAULTS = {p.name: p.default for table in ALL_TABLES for p in table}

# the names above must be table parameters: a typo would silently bind nothing
assert set(HYDRODYNAMIC_COEFFICIENTS) <= {p.name for p in MODEL}
assert set(INITIAL_OUTPUT.values()) <= {p.name for p in INITIAL_STATE + MODEL}
assert "disturbance_enabled" in {p.name for p in DISTURBANCES}
assert set(BACKSTEPPING_MATCHED_CONVERGENCE) == {p.name for p in BACKSTEPPING_GAINS}
