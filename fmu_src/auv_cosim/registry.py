"""Every model of the application, declared once: its Python FMU (script and class), its C
twin if it has one, which of its outputs estimate the disturbances (for the figures and the
metrics), the AUV system it makes with the plant, and its law for the monolithic reference.

The build, the native build, the SSP systems, the reference, the figures, the metrics, the
tests and the benchmarks all read this table. A controller is added with one ``register``
call and its FMU class; without a C twin (``native=None``) it gets a Python FMU only.
"""

import importlib.util
from dataclasses import dataclass, field
from importlib.resources import files
from pathlib import Path

from auv_core.parameters import BACKSTEPPING_GAINS, SP_ANTI_WINDUP, SP_GAINS
from orchestrate.fmi.pythonfmu_build import importable

from . import reference_laws

PLANT, CONTROLLER = "plant", "controller"
#: Suffixes of the native twins' model identifiers, by FMI version.
NATIVE_SUFFIX = {2: "_native", 3: "_fmi3"}


def package_folder(package):
    """The folder of one of the application's packages (installed, or in the checkout)."""
    return Path(str(files(package)))


@dataclass(frozen=True)
class ContinuousState:
    """A continuous state of a native FMU's Model Exchange interface, in the order the model
    file's ``model_get_states`` gives them. ``name``: an output of the FMU, or a local variable
    of its own (then with ``unit`` and ``description``); ``nominal``: its magnitude, in its
    unit (what a solver scales the absolute tolerance by). Its derivative depends on the states
    and inputs ``derivative_depends_on`` names and, with ``derivative_inputs_of``, on the inputs
    that output feeds through; the outputs ``drives`` names depend on it (an output state on
    itself); it starts from the parameters ``start_from`` names (none: from 0)."""
    name: str
    nominal: float
    derivative_depends_on: tuple = ()
    derivative_inputs_of: str = None
    drives: tuple = ()
    start_from: tuple = ()
    unit: str = ""
    description: str = ""


@dataclass(frozen=True)
class EventIndicator:
    """An event indicator of a native FMU's Model Exchange interface: a local variable
    ``name`` (unit 1) whose sign change is an event; it depends on the inputs the output
    ``inputs_of`` feeds through."""
    name: str
    description: str
    inputs_of: str


@dataclass(frozen=True)
class NativeTwin:
    """The C files of a model's native FMU besides the shared FMI layer (fmi_common.c and a
    wrapper): file names, in fmu_src/c's ``models/<model>/`` and ``core/``; and its Model
    Exchange interface: the continuous states, and whether it follows the solver's accepted
    steps (fmi2CompletedIntegratorStep / fmi3CompletedIntegratorStep)."""
    model_sources: tuple   # the model file(s): FMI variables onto the core
    internal_header: str   # defines ModelInternal, the state not held in FMI variables
    core_sources: tuple    # the model-core files it uses
    continuous_states: tuple = ()
    event_indicators: tuple = ()
    needs_completed_integrator_step: bool = False


@dataclass(frozen=True)
class Model:
    """One model. ``name`` is its Python FMU's model identifier and the class in ``script``;
    ``carries``: project files the script imports besides the core (auv_core, orchestrate.python_fmu);
    ``estimates``: {axis: (output, sign)}, sign x output estimates the disturbance d_axis;
    ``system``, ``description``: the AUV system of a controller with the plant; ``label``:
    what figures and reports call it (its name if empty);
    ``reference_law``: reference_laws-style maker; ``gains``: its gain tables."""
    name: str
    role: str
    script: Path
    carries: tuple = ()
    native: NativeTwin = None
    estimates: dict = field(default_factory=dict)
    system: str = None
    description: str = ""
    label: str = ""
    reference_law: object = None
    gains: tuple = ()

    def python_class(self):
        """The FMU class, imported from its script (as pythonfmu does: the script's folder
        and what it carries importable)."""
        module_name = f"_auv_cosim_model_{self.name}"
        with importable([self.script.parent, *(Path(p).parent for p in self.carries)]):
            spec = importlib.util.spec_from_file_location(module_name, self.script)
            module = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(module)
        return getattr(module, self.name)

    def identifiers(self):
        """The model identifiers of its FMUs: the Python one and the native twins'."""
        return [self.name] + ([self.name + s for s in NATIVE_SUFFIX.values()] if self.native else [])


MODELS = {}


def register(model):
    """Declare a model; its name must be new."""
    if model.name in MODELS:
        raise ValueError(f"a model named {model.name} is registered already")
    if model.role not in (PLANT, CONTROLLER):
        raise ValueError(f"model {model.name}: role must be '{PLANT}' or '{CONTROLLER}'")
    MODELS[model.name] = model
    return model


def unregister(name):
    MODELS.pop(name)


def plant():
    return next(model for model in MODELS.values() if model.role == PLANT)


def controllers():
    return [model for model in MODELS.values() if model.role == CONTROLLER]


def model_of(identifier):
    """The model whose Python FMU or native twin has this model identifier, or None."""
    return next((model for model in MODELS.values() if identifier in model.identifiers()), None)


def systems():
    """{AUV system name: its controller model}."""
    return {model.system: model for model in controllers() if model.system}


# ------------------------------------------------------------------ the project's models
_PLANT_SCRIPTS = package_folder("auv_cosim.plant_fmu")
_CONTROLLER_SCRIPTS = package_folder("auv_cosim.controller_fmu")
_PATH_CONTROLLER = _CONTROLLER_SCRIPTS / "path_controller.py"

#: The plant's states, eqs. [1], [2] (docs/model.md#kinematics): each derivative's states and
#: inputs; nominals: the path's size for positions (m), a radian for angles, 0.1 m/s and
#: 0.1 rad/s for the velocities and rates (their size in a turn of the helix).
_PLANT_STATES = (
    ContinuousState("x", 10.0, ("theta", "psi", "v", "w"), start_from=("x0",)),
    ContinuousState("y", 10.0, ("theta", "psi", "v", "w"), start_from=("y0",)),
    ContinuousState("z", 10.0, ("theta", "w"), start_from=("z0",)),
    ContinuousState("theta", 1.0, ("q",), start_from=("theta0",)),
    ContinuousState("psi", 1.0, ("theta", "r"), start_from=("psi0",)),
    ContinuousState("v", 0.1, ("v", "r"), start_from=("v0",)),
    ContinuousState("w", 0.1, ("w", "q"), start_from=("w0",)),
    # the damping error f d55 q of d_q depends on q
    ContinuousState("q", 0.1, ("theta", "w", "q", "tau_q"), drives=("d_q",), start_from=("q0",)),
    ContinuousState("r", 0.1, ("v", "r", "tau_r"), drives=("d_r",), start_from=("r0",)),
)

register(Model(
    "AuvPlant", PLANT, _PLANT_SCRIPTS / "AuvPlant.py",
    native=NativeTwin(("auv_plant_model.c",), "auv_plant_model.h", ("plant.c", "actuators.c", "integrator.c"),
                      continuous_states=_PLANT_STATES)))

#: The SP law's ESO states xi_q, xi_r [12] (docs/model.md#integral-eso): their rates are [2]
#: under tau_1, which reads what the torque reads; nominal: lambda times a torque of 3 N m.
_ESO_STATES = (
    ContinuousState("xi_q", 0.01, derivative_inputs_of="tau_q", drives=("tau_q", "tau_q2"), unit="rad/s",
                    description="ESO state of the pitch channel [12]: tau_q2 = (xi_q - (q - q(t0))) / lambda_q"),
    ContinuousState("xi_r", 0.01, derivative_inputs_of="tau_r", drives=("tau_r", "tau_r2"), unit="rad/s",
                    description="ESO state of the yaw channel [12]: tau_r2 = (xi_r - (r - r(t0))) / lambda_r"),
)
#: The controllers' one switching: the wrapped yaw error's jump (guidance.yaw_error_wrap_indicator).
_YAW_ERROR_WRAP = (EventIndicator("yaw_error_wrap", "cos((psi - psi_p) / 2): its sign changes where the wrapped "
                                  "yaw error psi_e jumps by 2 pi", inputs_of="psi_e"),)
#: The backstepping law's disturbance estimates: their rates read the rate error, which reads
#: what the torque reads (r_d reads no q: tau_r reads q only through r_d's rate).
_BACKSTEPPING_ESTIMATES = (
    ContinuousState("d_q_estimate", 1.0, derivative_inputs_of="tau_q", drives=("tau_q",)),
    ContinuousState("d_r_estimate", 1.0, ("x", "y", "theta", "psi", "u", "v", "w", "r"), drives=("tau_r",)),
)
#: The saturation-aware estimates' rates read the law's command (back-calculation), so their own
#: state and what the torque reads; they drive the law's command too.
_ANTI_WINDUP_ESTIMATES = tuple(
    ContinuousState(state.name, state.nominal, (state.name,), "tau_" + axis, (*state.drives, state.drives[0] + "_law"))
    for state, axis in zip(_BACKSTEPPING_ESTIMATES, "qr"))
#: The saturation-aware ESO's rates read the limited command, so their own state too.
_ANTI_WINDUP_ESO_STATES = tuple(
    ContinuousState(state.name, state.nominal, (state.name,), state.derivative_inputs_of,
                    (*state.drives, state.drives[0] + "_law"), unit=state.unit, description=state.description)
    for state in _ESO_STATES)

register(Model(
    "SpController", CONTROLLER, _CONTROLLER_SCRIPTS / "SpController.py", carries=(_PATH_CONTROLLER,),
    native=NativeTwin(("path_controller.c", "sp_law.c", "sp_controller_model.c"), "sp_controller_model.h",
                      ("plant.c", "guidance.c", "sp_controller.c"), continuous_states=_ESO_STATES,
                      event_indicators=_YAW_ERROR_WRAP, needs_completed_integrator_step=True),
    # the ESO's integral torque: -tau_2 estimates the disturbance (docs/model.md#integral-eso)
    estimates={"q": ("tau_q2", -1.0), "r": ("tau_r2", -1.0)},
    system="auv_sp",
    description="Underactuated AUV, 3D helix following, singular-perturbation controller",
    label="singular-perturbation controller",
    reference_law=reference_laws.sp_law, gains=(SP_GAINS,)))

register(Model(
    "BacksteppingController", CONTROLLER, _CONTROLLER_SCRIPTS / "BacksteppingController.py",
    carries=(_PATH_CONTROLLER,),
    native=NativeTwin(("path_controller.c", "backstepping_law.c", "backstepping_model.c"), "backstepping_model.h",
                      ("plant.c", "guidance.c", "sp_controller.c", "backstepping.c"),
                      continuous_states=_BACKSTEPPING_ESTIMATES, event_indicators=_YAW_ERROR_WRAP,
                      needs_completed_integrator_step=True),
    estimates={"q": ("d_q_estimate", 1.0), "r": ("d_r_estimate", 1.0)},
    system="auv_backstepping",
    description="Underactuated AUV, 3D helix following, backstepping controller",
    label="backstepping controller",
    reference_law=reference_laws.backstepping_law, gains=(BACKSTEPPING_GAINS,)))

register(Model(
    "SpAntiWindupController", CONTROLLER, _CONTROLLER_SCRIPTS / "SpAntiWindupController.py",
    carries=(_PATH_CONTROLLER, _CONTROLLER_SCRIPTS / "SpController.py"),
    native=NativeTwin(("path_controller.c", "sp_law.c", "actuator_model.c", "sp_anti_windup_model.c"),
                      "sp_anti_windup_model.h",
                      ("plant.c", "guidance.c", "sp_controller.c", "actuators.c", "anti_windup.c"),
                      continuous_states=_ANTI_WINDUP_ESO_STATES, event_indicators=_YAW_ERROR_WRAP,
                      needs_completed_integrator_step=True),
    estimates={"q": ("tau_q2", -1.0), "r": ("tau_r2", -1.0)},
    system="auv_sp_antiwindup",
    description="Underactuated AUV, 3D helix following, saturation-aware singular-perturbation controller",
    label="saturation-aware SP controller",
    gains=(SP_GAINS, SP_ANTI_WINDUP)))

register(Model(
    "BacksteppingAntiWindupController", CONTROLLER, _CONTROLLER_SCRIPTS / "BacksteppingAntiWindupController.py",
    carries=(_PATH_CONTROLLER, _CONTROLLER_SCRIPTS / "BacksteppingController.py"),
    native=NativeTwin(("path_controller.c", "backstepping_law.c", "actuator_model.c", "backstepping_anti_windup_model.c"),
                      "backstepping_anti_windup_model.h",
                      ("plant.c", "guidance.c", "sp_controller.c", "backstepping.c", "actuators.c", "anti_windup.c"),
                      continuous_states=_ANTI_WINDUP_ESTIMATES, event_indicators=_YAW_ERROR_WRAP,
                      needs_completed_integrator_step=True),
    estimates={"q": ("d_q_estimate", 1.0), "r": ("d_r_estimate", 1.0)},
    system="auv_backstepping_antiwindup",
    description="Underactuated AUV, 3D helix following, saturation-aware backstepping controller",
    label="saturation-aware backstepping controller",
    gains=(BACKSTEPPING_GAINS, SP_ANTI_WINDUP)))
