"""Where built things go: FMUs, SSP archives, the compiled stepping kernel.

In a source checkout (this package beside a ``pyproject.toml``), ``build/`` in the checkout
(git ignores it); for an installed package, the user's cache folder: ``$XDG_CACHE_HOME`` or
``~/.cache`` on Linux, ``~/Library/Caches`` on macOS, ``%LOCALAPPDATA%`` on Windows, each
``/orchestrate``. The environment variable ``ORCHESTRATE_BUILD_DIR`` (set by ``orchestrate
--build-dir``, inherited by the processes a run starts) chooses another folder.
"""

import os
import re
import sys
from contextlib import contextmanager
from pathlib import Path

from .errors import OrchestrateError

BUILD_DIR_VARIABLE = "ORCHESTRATE_BUILD_DIR"
REFERENCE_FMUS_VARIABLE = "ORCHESTRATE_REFERENCE_FMUS"
CHECKOUT = Path(__file__).resolve().parent.parent


def is_up_to_date(target, sources):
    """Whether the built file ``target`` exists and no file of ``sources`` is newer (an edit
    or a pull since it was built means build it again)."""
    target = Path(target)
    if not target.is_file():
        return False
    built = target.stat().st_mtime
    return all(Path(source).stat().st_mtime <= built for source in sources)


def reference_fmus_dir():
    """Where the Modelica Association's Reference FMUs (the corpus the compliance tests and
    benchmarks/compliance_corpus.py check, with fmi2/ and fmi3/ folders) are: the folder
    ``ORCHESTRATE_REFERENCE_FMUS`` names, else ``../shared/reference-fmus`` beside the
    checkout. Not shipped: they are others' binaries."""
    chosen = os.environ.get(REFERENCE_FMUS_VARIABLE)
    return Path(chosen).expanduser().resolve() if chosen else CHECKOUT.parent / "shared" / "reference-fmus"


def source_checkout():
    """The checkout this package runs from (an editable install), or None when installed."""
    return CHECKOUT if (CHECKOUT / "pyproject.toml").is_file() and (CHECKOUT / ".git").exists() else None


def user_cache_dir():
    if sys.platform == "win32":
        base = Path(os.environ.get("LOCALAPPDATA") or Path.home() / "AppData" / "Local")
    elif sys.platform == "darwin":
        base = Path.home() / "Library" / "Caches"
    else:
        base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "orchestrate"


def build_dir():
    """The build folder (see the module docstring); not created here."""
    chosen = os.environ.get(BUILD_DIR_VARIABLE)
    if chosen:
        return Path(chosen).expanduser().resolve()
    checkout = source_checkout()
    return checkout / "build" if checkout is not None else user_cache_dir()


def set_build_dir(path):
    """Use ``path`` as the build folder from now on, in this process and those it starts."""
    os.environ[BUILD_DIR_VARIABLE] = str(Path(path).expanduser().resolve())


@contextmanager
def build_dir_kept():
    """Within: set_build_dir as wanted; afterwards the build folder as before. A command's
    --build-dir holds for that command (and the processes it starts), not for what a caller
    of ``orchestrate.cli.main`` in the same process runs next."""
    before = os.environ.get(BUILD_DIR_VARIABLE)
    try:
        yield
    finally:
        if before is None:
            os.environ.pop(BUILD_DIR_VARIABLE, None)
        else:
            os.environ[BUILD_DIR_VARIABLE] = before


def fmu_dir():
    return build_dir() / "fmu"


def ssp_dir():
    return build_dir() / "ssp"


#: What a name may not hold to be one folder or file name on any of the usual systems.
UNSAFE_IN_NAMES = re.compile(r'[/\\:\x00-\x1f\x7f]')


def path_component(name, what, instead):
    """``name`` (from an archive, a study, an SSD) if it is a single, ordinary file or
    folder name; otherwise an OrchestrateError saying ``what`` it is and what to give
    ``instead``. The one rule for every name that becomes part of a path."""
    text = "" if name is None else str(name)
    if text in ("", ".", "..") or UNSAFE_IN_NAMES.search(text) or len(text.encode("utf-8")) > 255:
        raise OrchestrateError(f"{what} {text!r} cannot be a folder name (one path component of at most "
                               f"255 bytes, without '/', '\\', ':' or control characters, not '.' or '..'): "
                               f"{instead}")
    return text
