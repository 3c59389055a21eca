"""Let a pythonfmu 0.7 FMU's Linux binary find libpython by itself where the host has none,
so that hosts that are not Python processes (C, JVM) load it without preloading libpython,
and Python hosts keep using their own interpreter.

pythonfmu's binary uses the interpreter's symbols (``_Py_NoneStruct``, ``Py_Initialize``...)
without naming the library that has them: in a Python host they are there already, anywhere
else the load fails with "undefined symbol: _Py_NoneStruct". ``link_libpython`` puts a small
forwarding library in its place (``pythonfmu_loader.c``, as ``binaries/linux64/<id>.so``,
exporting the same FMI 2.0 functions) and keeps pythonfmu's binary beside it as
``<id>.pythonfmu.so``. When the host loads the FMU, the forwarder looks for the Python C API
in the process; only where there is none it loads a libpython, then pythonfmu's binary: the
one ``ORCHESTRATE_LIBPYTHON`` names, if set (and then only that); else the building
interpreter's (this process's ``sysconfig`` LIBDIR and INSTSONAME: its absolute path,
recorded at build time, so a path of the build machine is in the FMU), whose packages the
FMU's Python code imports; else its soname, wherever the dynamic linker finds it. So the FMU
still runs in any Python host on any machine, and in a host that is not Python wherever a
libpython of that version with the FMU's packages is (else fmi2Instantiate logs why and
returns NULL).
When this cannot be done (no C compiler, an interpreter without a shared libpython, a binary
folder other than linux64) the FMU is left as pythonfmu made it and ``link_libpython`` says why.
"""

import shutil
import sysconfig
import zipfile
from pathlib import Path

import fmpy

from ..scratch import scratch_folder
from . import platforms as fmi_platforms

SOURCE = Path(__file__).with_name("pythonfmu_loader.c")
#: The name pythonfmu's own binary gets beside the forwarder.
REAL_SUFFIX = ".pythonfmu.so"
PYTHONFMU_FOLDER = "linux64"  # the only Linux binary pythonfmu 0.7 ships


def interpreter_library():
    """(LIBDIR, soname) of this interpreter's shared libpython, or None if it has none."""
    libdir, soname = sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("INSTSONAME")
    if not sysconfig.get_config_var("Py_ENABLE_SHARED") or not libdir or not soname:
        return None
    return (libdir, soname) if (Path(libdir) / soname).is_file() else None


def cannot_link(identifier):
    """Why this machine cannot link an FMU's binary to libpython, or None."""
    machine = fmi_platforms.machine_platform()
    if machine != "x86_64-linux":
        return f"pythonfmu's binaries are x86_64 Linux; this machine is {machine}"
    if interpreter_library() is None:
        return "this Python has no shared libpython (it was built without --enable-shared)"
    why = fmi_platforms.unavailable_platforms([machine]).get(machine)
    return f"no C compiler: {why}" if why else None


def link_libpython(fmu_path, identifier):
    """Rewrite the pythonfmu FMU ``fmu_path`` (model identifier ``identifier``) so that its
    Linux binary loads this interpreter's libpython itself where the host has no Python (see
    the module's doc). Returns None when done, else one line saying why it was not (the FMU
    is then unchanged)."""
    why = cannot_link(identifier)
    if why:
        return why
    member = f"binaries/{PYTHONFMU_FOLDER}/{identifier}.so"
    real_member = f"binaries/{PYTHONFMU_FOLDER}/{identifier}{REAL_SUFFIX}"
    libdir, soname = interpreter_library()
    machine = fmi_platforms.PLATFORMS[fmi_platforms.machine_platform()]
    fmu_path = Path(fmu_path)
    with scratch_folder("link-libpython") as scratch:
        with zipfile.ZipFile(fmu_path) as archive:
            if member not in archive.namelist():
                return f"{fmu_path.name} has no {member}"
        forwarder = scratch / f"{identifier}.so"
        defines = (f'-DREAL_LIBRARY="{identifier}{REAL_SUFFIX}"', f'-DPYTHON_LIBRARY="{Path(libdir) / soname}"',
                   f'-DPYTHON_SONAME="{soname}"')
        fmi_platforms.reused_shared_library(machine, [SOURCE], forwarder,
                                             ("-std=c99", "-O2", "-Wall", "-Wextra", "-fvisibility=hidden", *defines),
                                             ("dl",), [fmi_header_dir()])
        rewritten = scratch / fmu_path.name
        with zipfile.ZipFile(fmu_path) as source, zipfile.ZipFile(rewritten, "w", zipfile.ZIP_DEFLATED) as target:
            for info in source.infolist():
                if info.filename == member:  # pythonfmu's binary, renamed beside the forwarder
                    target.writestr(real_member, source.read(info))
                    target.write(forwarder, member)
                else:
                    target.writestr(info, source.read(info))
        shutil.move(str(rewritten), str(fmu_path))
    return None


def fmi_header_dir():
    """The FMI 2.0 headers (fmpy ships them)."""
    return Path(fmpy.__file__).parent / "c-code"
