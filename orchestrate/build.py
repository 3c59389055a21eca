"""Build the project's FMUs (pythonfmu) into ``build/fmu``.

The FMU carries what its script imports: the model core ``auv_core``, the FMI glue
``fmi_wrapper`` and ``pythonfmu_exit_guard`` are copied under ``resources/``, next to
pythonfmu's own Python files, so the FMU needs nothing but a Python 3 interpreter with the
standard library.
"""

import os
import shutil
import sys
import tempfile
from pathlib import Path

REPOSITORY = Path(__file__).resolve().parent.parent
FMU_SOURCES = REPOSITORY / "fmu_src"
BUILD_DIR = Path(os.environ.get("ORCHESTRATE_BUILD_DIR", REPOSITORY / "build"))
FMU_DIR = BUILD_DIR / "fmu"

_CONTROLLER_BASE = (REPOSITORY / "controller_fmu" / "path_controller.py",)

#: The project's FMUs: model identifier -> (script, the project files it needs besides the core).
PROJECT_FMUS = {
    "AuvPlant": (REPOSITORY / "plant_fmu" / "AuvPlant.py", ()),
    "SpController": (REPOSITORY / "controller_fmu" / "SpController.py", _CONTROLLER_BASE),
    "BacksteppingController": (REPOSITORY / "controller_fmu" / "BacksteppingController.py",
                               _CONTROLLER_BASE),
}

# packages and modules every Python FMU carries under resources/
CORE_SOURCES = ("auv_core", "fmi_wrapper", "pythonfmu_exit_guard.py")


def build_python_fmu(script, dest_dir, extra_project_files=()):
    """Package ``script`` (one TableSlave subclass) as an FMI 2.0 co-simulation FMU.

    Returns the path of the ``.fmu`` written to ``dest_dir``.
    """
    from pythonfmu import FmuBuilder

    script = Path(script).resolve()
    dest_dir = Path(dest_dir)
    dest_dir.mkdir(parents=True, exist_ok=True)
    project_files = [FMU_SOURCES / name for name in CORE_SOURCES]
    project_files += [Path(p) for p in extra_project_files]
    # pythonfmu imports the script to read its interface; the core must be importable then.
    import_paths = [str(FMU_SOURCES)] + [str(Path(p).resolve().parent) for p in extra_project_files]
    added = [p for p in dict.fromkeys(import_paths) if p not in sys.path]
    sys.path[:0] = added
    try:
        with tempfile.TemporaryDirectory(prefix="orchestrate_build_") as scratch:
            # pythonfmu writes <modelIdentifier>.fmu; build into scratch, then move, so a
            # failed build never leaves a half-written FMU in dest_dir.
            built = FmuBuilder.build_FMU(
                script, dest=scratch, project_files=project_files,
                canGetAndSetFMUstate=True, canSerializeFMUstate=True,
                canHandleVariableCommunicationStepSize=True)
            target = dest_dir / Path(built).name
            shutil.move(str(built), str(target))
    finally:
        for path in added:
            sys.path.remove(path)
    return target


def build_project_fmus(dest_dir=FMU_DIR, names=None):
    """Build the project's FMUs (all of them, or ``names``); returns {name: path}."""
    names = list(PROJECT_FMUS) if names is None else list(names)
    return {name: build_python_fmu(PROJECT_FMUS[name][0], dest_dir, PROJECT_FMUS[name][1])
            for name in names}
