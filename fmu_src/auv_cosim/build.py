"""Build the application's Python FMUs (pythonfmu) into the build folder's ``fmu/``.

Each FMU carries what its script imports: the model core ``auv_core`` and the FMI glue
``orchestrate.python_fmu`` (with the exit guard) are copied under ``resources/``, next to
pythonfmu's own Python files (and the model's own ``carries``), so the FMU needs nothing but
a Python 3 interpreter with the standard library.
"""

from pathlib import Path

import auv_core
from orchestrate import paths
from orchestrate.fmi.pythonfmu_build import build_python_fmu, carried_sources

from . import registry

#: What every Python FMU of the application carries under resources/, besides the glue.
CORE_FILES = (Path(auv_core.__file__).parent,)


def build_model_fmu(model, dest_dir=None):
    """The Python FMU of ``model`` (a registry.Model) in ``dest_dir`` (default: the build
    folder's fmu/); returns its path."""
    return build_python_fmu(model.script, dest_dir or paths.fmu_dir(), [*CORE_FILES, *model.carries])


def model_fmu_is_up_to_date(model, dest_dir=None):
    """Whether ``model``'s Python FMU in ``dest_dir`` is newer than its script, the core and
    what it carries."""
    fmu = Path(dest_dir or paths.fmu_dir()) / f"{model.name}.fmu"
    return paths.is_up_to_date(fmu, carried_sources(model.script, [*CORE_FILES, *model.carries]))


def build_python_fmus(dest_dir=None, names=None):
    """Build the Python FMUs of every registered model (or of ``names``); {name: path}."""
    names = list(registry.MODELS) if names is None else list(names)
    unknown = [name for name in names if name not in registry.MODELS]
    if unknown:
        raise KeyError(f"no model named {', '.join(unknown)} (registered: {', '.join(registry.MODELS)})")
    return {name: build_model_fmu(registry.MODELS[name], dest_dir) for name in names}
