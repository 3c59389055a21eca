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
class NativeTwin:
    """The C files of a model's native FMU besides the shared FMI layer (fmi_common.c and a
    wrapper): file names, in fmu_src/c's ``models/<model>/`` and ``core/``."""
    model_sources: tuple   # the model file(s): FMI variables onto the core
    internal_header: str   # defines ModelInternal, the state not held in FMI variables
    core_sources: tuple    # the model-core files it uses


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

register(Model(
    "AuvPlant", PLANT, _PLANT_SCRIPTS / "AuvPlant.py",
    native=NativeTwin(("auv_plant_model.c",), "auv_plant_model.h", ("plant.c", "actuators.c", "integrator.c"))))

register(Model(
    "SpController", CONTROLLER, _CONTROLLER_SCRIPTS / "SpController.py", carries=(_PATH_CONTROLLER,),
    native=NativeTwin(("path_controller.c", "sp_law.c", "sp_controller_model.c"), "sp_controller_model.h",
                      ("plant.c", "guidance.c", "sp_controller.c")),
    # the ESO's integral torque: -tau_2 estimates the disturbance (docs/model.md#integral-eso)
    estimates={"q": ("tau_q2", -1.0), "r": ("tau_r2", -1.0)},
    system="auv_sp",
    description="Underactuated AUV, 3D helix following, singular-perturbation controller",
    label="singular-perturbation controller",
    reference_law=reference_laws.sp_law, gains=(SP_GAINS,)))

register(Model(
    "BacksteppingController", CONTROLLER, _CONTROLLER_SCRIPTS / "BacksteppingController.py",
    carries=(_PATH_CONTROLLER,),
    native=NativeTwin(("path_controller.c", "backstepping_model.c"), "backstepping_model.h",
                      ("plant.c", "guidance.c", "sp_controller.c", "backstepping.c")),
    estimates={"q": ("d_q_estimate", 1.0), "r": ("d_r_estimate", 1.0)},
    system="auv_backstepping",
    description="Underactuated AUV, 3D helix following, backstepping controller",
    label="backstepping controller",
    reference_law=reference_laws.backstepping_law, gains=(BACKSTEPPING_GAINS,)))

register(Model(
    "SpAntiWindupController", CONTROLLER, _CONTROLLER_SCRIPTS / "SpAntiWindupController.py",
    carries=(_PATH_CONTROLLER, _CONTROLLER_SCRIPTS / "SpController.py"),
    native=NativeTwin(("path_controller.c", "sp_law.c", "sp_anti_windup_model.c"), "sp_anti_windup_model.h",
                      ("plant.c", "guidance.c", "sp_controller.c", "actuators.c", "anti_windup.c")),
    estimates={"q": ("tau_q2", -1.0), "r": ("tau_r2", -1.0)},
    system="auv_sp_antiwindup",
    description="Underactuated AUV, 3D helix following, saturation-aware singular-perturbation controller",
    label="saturation-aware SP controller",
    gains=(SP_GAINS, SP_ANTI_WINDUP)))
