"""Package a Python FMU class (a pythonfmu ``Fmi2Slave``, usually an
``orchestrate.python_fmu.TableSlave`` subclass, in its own script) as an FMI 2.0 co-simulation
FMU: pythonfmu's builder, made atomic and told what the FMU carries.

The FMU carries the script, the glue (``orchestrate.python_fmu``, as
``resources/orchestrate/python_fmu/`` with no ``orchestrate/__init__.py``: see that package)
and ``project_files`` (modules and packages the script imports) under ``resources/``, next to
pythonfmu's own Python files, so it needs nothing but the Python 3 interpreter that built it,
with its standard library and whatever those files import. Its Linux binary loads that
interpreter's libpython where the host has no Python of its own (``pythonfmu_libpython``), so
hosts that are not Python load it too, and Python hosts keep theirs.
"""

import os
import shutil
import sys
from contextlib import contextmanager
from pathlib import Path

from .. import python_fmu
from ..overwrite import check_target
from ..scratch import scratch_folder
from .pythonfmu_libpython import link_libpython

#: What every Python FMU built here carries: the FMI glue and the exit guard.
GLUE_PACKAGE = Path(python_fmu.__file__).parent
#: Where the glue is inside an FMU's resources/: its import name as a path.
GLUE_PLACE = Path(*python_fmu.__name__.split("."))
#: The FMI capabilities python_fmu.TableSlave implements.
TABLE_SLAVE_CAPABILITIES = dict(canGetAndSetFMUstate=True, canSerializeFMUstate=True,
                                canHandleVariableCommunicationStepSize=True)


@contextmanager
def importable(paths):
    """``paths`` first on sys.path for the duration (pythonfmu imports the script to read
    its interface; what the script imports must be importable then)."""
    added = [str(p) for p in dict.fromkeys(paths) if str(p) not in sys.path]
    sys.path[:0] = added
    try:
        yield
    finally:
        for path in added:
            sys.path.remove(path)


@contextmanager
def imports_undone(folders):
    """Within: whatever is imported; afterwards sys.path as before (pythonfmu's builder puts
    the script's folder on it and leaves it there) and the modules imported from
    ``folders`` forgotten, unless this environment imports them from there anyway. Else a
    run of the FMU in this process imports the model from the sources it was built from,
    not from the FMU, and a rebuild with other code runs the old code."""
    before_path, before_modules = list(sys.path), set(sys.modules)
    try:
        yield
    finally:
        sys.path[:] = before_path
        environment = {os.path.abspath(entry or os.curdir) for entry in before_path}
        ours = {os.path.abspath(folder) for folder in folders} - environment
        for name in set(sys.modules) - before_modules:
            file = getattr(sys.modules[name], "__file__", None)
            if file and import_root(name, os.path.abspath(file)) in ours:
                del sys.modules[name]


def import_root(name, file):
    """The sys.path entry from which module ``name`` was imported as ``file``."""
    folder = os.path.dirname(file)
    if os.path.basename(file).startswith("__init__."):
        folder = os.path.dirname(folder)
    for _ in name.split(".")[1:]:
        folder = os.path.dirname(folder)
    return folder


def source_files(path):
    """``path``, or the files under the folder ``path`` (compiled bytecode left out)."""
    path = Path(path)
    if not path.is_dir():
        return [path]
    return sorted(f for f in path.rglob("*") if f.is_file() and "__pycache__" not in f.parts)


def carried_sources(script, project_files=()):
    """Every file a Python FMU of ``script`` is built from: the script, the glue and
    ``project_files`` (folders walked)."""
    return [file for path in (script, GLUE_PACKAGE, *project_files) for file in source_files(path)]


def staged_glue(folder):
    """The glue copied into ``folder`` at its place in an FMU (``folder``/orchestrate/python_fmu);
    returns the top folder to hand pythonfmu (``folder``/orchestrate, which it copies whole)."""
    shutil.copytree(GLUE_PACKAGE, folder / GLUE_PLACE, ignore=shutil.ignore_patterns("__pycache__"))
    return folder / GLUE_PLACE.parts[0]


def build_python_fmu(script, dest_dir, project_files=(), capabilities=TABLE_SLAVE_CAPABILITIES):
    """Write ``dest_dir``/<model identifier>.fmu from ``script``; returns its path.

    ``project_files``: files and folders the FMU carries besides the script and the glue
    (each importable from its parent folder while pythonfmu reads the script);
    ``capabilities``: pythonfmu's flags. The FMU is built in a scratch folder and moved, so
    a failed build leaves nothing."""
    from pythonfmu import FmuBuilder  # needed to build FMUs, not to run a master

    script = Path(script).resolve()
    dest_dir = Path(dest_dir)
    dest_dir.mkdir(parents=True, exist_ok=True)
    project_files = [Path(p) for p in project_files]
    folders = [script.parent, *(p.resolve().parent for p in project_files)]
    with imports_undone(folders), importable(folders), scratch_folder("build") as scratch:
        carried = [staged_glue(scratch / "glue"), *project_files]
        built = FmuBuilder.build_FMU(script, dest=scratch, project_files=carried, **capabilities)
        why = link_libpython(built, Path(built).stem)
        if why:
            print(f"note: {Path(built).name} loads only in Python hosts or with libpython preloaded: {why}",
                  file=sys.stderr)
        target = dest_dir / Path(built).name
        check_target(target)
        shutil.move(str(built), str(target))
    return target
