"""Compile the C test FMUs in this folder (``<Name>.c`` + ``<Name>.xml``) with the C compiler.

``Failing`` is FMI 2.0 (fmi2DoStep returns a chosen status from a chosen time on);
``Gain3`` is FMI 3.0 (y = k u); ``Texts`` is FMI 2.0, String variables (and terminate
requests: see Texts.c); ``Hostile`` is FMI 2.0 (its doStep calls exit(0), aborts, crashes
or spins, or takes 0.1 s of wall time from a chosen time on: see Hostile.c), ``Hostile3`` the
same in FMI 3.0. fmpy
loads every function of the FMI API when it opens an FMU, so the functions a C file does not define are generated as stubs that return
fmi2Error / fmi3Error: the test FMU implements only what a co-simulation master calls.
"""

import re
import tempfile
import zipfile
from pathlib import Path

import fmpy

HERE = Path(__file__).resolve().parent
FMI_VERSIONS = {"Failing": "2.0", "Gain3": "3.0", "Texts": "2.0", "Hostile": "2.0", "Hostile3": "3.0"}


def build_c_fmu(name, dest_dir, macros=(), description=None):
    """Build ``name`` (a key of FMI_VERSIONS) into ``dest_dir``/<name>.fmu, compiled with the
    preprocessor definitions ``macros`` ("NAME=VALUE"), its modelDescription.xml
    ``description`` (text) if given, else <name>.xml."""
    dest_dir = Path(dest_dir)
    dest_dir.mkdir(parents=True, exist_ok=True)
    source = HERE / f"{name}.c"
    with tempfile.TemporaryDirectory() as scratch:
        stubs = Path(scratch) / "stubs.c"
        stubs.write_text(missing_function_stubs(source.read_text(), FMI_VERSIONS[name]))
        sources = [source, stubs]
        platform = fmpy.platform_tuple if FMI_VERSIONS[name] == "3.0" else fmpy.platform
        library = build_library(sources, Path(scratch) / f"{name}.so", [HERE], macros)
        target = dest_dir / f"{name}.fmu"
        with zipfile.ZipFile(target, "w") as fmu:
            if description is None:
                fmu.write(HERE / f"{name}.xml", "modelDescription.xml")
            else:
                fmu.writestr("modelDescription.xml", description)
            fmu.write(library, f"binaries/{platform}/{name}.so")
    return target


def build_library(sources, library, include_dirs, macros=()):
    """Compile the C files ``sources`` (-O1, ``macros`` "NAME=VALUE" defined, fmpy's FMI headers
    and ``include_dirs`` searched: the folders of every header they include) into the shared
    library ``library``, as the native FMUs' binaries are: once per content of those files,
    the options and the compiler, a later build copying it from the build folder
    (orchestrate.fmi.platforms.reused_shared_library). A warning fails the build."""
    from orchestrate.fmi import platforms
    machine = platforms.PLATFORMS[platforms.machine_platform()]
    return platforms.reused_shared_library(machine, sources, library, ("-O1", *(f"-D{m}" for m in macros)), ("m",),
                                           [Path(fmpy.__file__).parent / "c-code", *include_dirs])


def missing_function_stubs(defined_in, fmi_version):
    """C stubs for the functions of FMI ``fmi_version`` ("2.0" or "3.0") that fmpy expects
    and ``defined_in`` does not define, each returning Error (3 in both versions). They take
    no declared parameters: on the C calling conventions in use a caller's arguments are then
    simply ignored."""
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave
    prefix, slave = {"2.0": ("fmi2", FMU2Slave), "3.0": ("fmi3", FMU3Slave)}[fmi_version]
    wanted = [name for name in dir(slave) if name.startswith(prefix)]
    defined = set(re.findall(rf"\b({prefix}\w+)\s*\(", defined_in))
    return "".join(f"int {name}() {{ return 3; /* {prefix}Error */ }}\n"
                   for name in wanted if name not in defined)


def build_failing_fmu(dest_dir):
    return build_c_fmu("Failing", dest_dir)
