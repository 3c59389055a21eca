"""C sources of the package compiled at first use into shared libraries (and programs: the
isolation worker) of the build folder.

A library is built with the machine's C compiler (``$CC``, else cc, gcc or clang) into
``<build dir>/kernel/<stem>-<hash>.so`` (orchestrate.paths), the hash covering the source,
the flags and the compiler, so an edited source or another compiler builds afresh and a built
one is reused. Used by the stepping kernel (master/kernel) and the CSV formatter
(results/csv_format.c), which fall back to Python when there is no compiler, the run's last
words (master/last_words.c) and process isolation (master/isolation), which need one.
"""

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

from .errors import OrchestrateError
from .overwrite import check_target
from .paths import build_dir


def compiler():
    """The C compiler: $CC, else the first of cc, gcc, clang on PATH; None if there is none."""
    candidates = [os.environ["CC"]] if os.environ.get("CC") else ["cc", "gcc", "clang"]
    return next((shutil.which(name) for name in candidates if shutil.which(name)), None)


def library_path(source, flags, cc, depends=(), suffix=".so"):
    digest = hashlib.sha256(b"".join(Path(file).read_bytes() for file in (source, *depends))
                            + "\0".join((cc, *flags)).encode()).hexdigest()
    return build_dir() / "kernel" / f"{Path(source).stem}-{digest[:16]}{suffix}"


def build(source, flags, depends=(), suffix=".so", libraries=(), cc=None):
    """Compile ``source`` with ``flags`` unless its build for this source (and the headers
    ``depends``), flags and compiler exists; returns the library's path (``suffix``: "" or
    ".exe" for a program, whose ``flags`` then lack -shared; ``libraries``: the -l options,
    after the source). ``cc``: another compiler than ``compiler()`` (a cross compiler).
    Raises OSError / CalledProcessError when it cannot."""
    cc = cc or compiler()
    if cc is None:
        raise FileNotFoundError("no C compiler (set CC, or install cc, gcc or clang)")
    target = library_path(source, (*flags, *libraries), cc, depends, suffix)
    check_target(target)  # a folder or a device there is refused, never replaced
    if target.is_file():
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    # compile beside the target, then rename: a concurrent run never loads half a library
    with tempfile.TemporaryDirectory(dir=target.parent) as scratch:
        built = Path(scratch) / target.name
        subprocess.run([cc, *flags, str(source), "-o", str(built), *libraries], check=True,
                       capture_output=True, text=True, timeout=120)
        os.replace(built, target)
    return target


class Library:
    """A library loaded at first use: ``build()`` gives its path (compiling it if need be),
    ``declare(loaded)`` sets its functions' argument and result types. ``get()`` is the loaded
    library, or None when it cannot be had, ``unavailable_reason()`` then saying why."""

    def __init__(self, build, what, declare):
        self.build, self.what, self.declare = build, what, declare
        self.forget()

    def forget(self):
        """Build and load again at the next ``get`` (tests change the compiler)."""
        self._loaded = self._unavailable = None

    def get(self):
        if self._loaded is None and self._unavailable is None:
            try:
                loaded = ctypes.CDLL(str(self.build()))
            except subprocess.CalledProcessError as error:
                self._unavailable = (f"{next(Path(a).name for a in error.cmd if a.endswith('.c'))} did not compile: "
                                     f"{' '.join((error.stderr or '').split())[:300]}")
            except (OSError, subprocess.SubprocessError, OrchestrateError) as error:
                self._unavailable = f"no compiled {self.what}: {error}"
            else:
                self.declare(loaded)
                self._loaded = loaded
        return self._loaded

    def unavailable_reason(self):
        self.get()
        return self._unavailable
