"""The Python FMUs' Linux binary (orchestrate/fmi/pythonfmu_loader.c): a forwarder that uses
the host's own Python when the host is a Python process, whichever Python it is, and loads the
libpython of the Python that built the FMU only in a host that has none. So a Python FMU runs
in another interpreter than the one that built it, and on a machine without that interpreter
it still runs in any Python host, while a host that is not Python is told why it cannot."""

import ctypes
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from auv_cosim import registry
from auv_cosim.build import build_model_fmu
from orchestrate.fmi import pythonfmu_libpython
from orchestrate.fmi.driver import FmuDriver
from orchestrate.fmi.platforms import PLATFORMS, compile_executable, machine_platform

TESTS = Path(__file__).resolve().parent
#: The building interpreter's libpython (LIBDIR, soname), taken before a fixture fakes it.
RECORDED = pythonfmu_libpython.interpreter_library()
BUILDING_PYTHON = sys.base_prefix
#: A Python that is not this one: Debian's, its libpython linked into the executable.
OTHER_PYTHON = Path("/usr/bin/python3")

#: Instantiates the plant FMU unpacked in argv[1] through ctypes, steps it 100 x 0.01 s with no
#: torque and prints its x, in any Python 3 (no package beyond the standard library).
STEP_THE_PLANT = textwrap.dedent("""
    import ctypes, sys
    from pathlib import Path
    from xml.etree import ElementTree
    folder = Path(sys.argv[1])
    root = ElementTree.parse(folder / "modelDescription.xml").getroot()
    identifier = root.find("CoSimulation").get("modelIdentifier")
    references = {v.get("name"): int(v.get("valueReference")) for v in root.iter("ScalarVariable")}
    library = ctypes.CDLL(str(folder / "binaries" / "linux64" / f"{identifier}.so"))
    LOGGER = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p)
    class Callbacks(ctypes.Structure):
        _fields_ = [("logger", LOGGER), ("allocateMemory", ctypes.c_void_p), ("freeMemory", ctypes.c_void_p),
                    ("stepFinished", ctypes.c_void_p), ("componentEnvironment", ctypes.c_void_p)]
    logger = LOGGER(lambda env, name, status, category, message: print(message.decode(), file=sys.stderr))
    callbacks = Callbacks(logger, None, None, None, None)
    library.fmi2Instantiate.restype = ctypes.c_void_p
    library.fmi2Instantiate.argtypes = [ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p,
                                        ctypes.POINTER(Callbacks), ctypes.c_int, ctypes.c_int]
    component = ctypes.c_void_p(library.fmi2Instantiate(b"plant", 1, root.get("guid").encode(),
                                (folder / "resources").as_uri().encode(), ctypes.byref(callbacks), 0, 1))
    assert component, "fmi2Instantiate returned NULL"
    assert library.fmi2SetupExperiment(component, 0, ctypes.c_double(0), ctypes.c_double(0), 0, ctypes.c_double(0)) == 0
    assert library.fmi2EnterInitializationMode(component) == 0 and library.fmi2ExitInitializationMode(component) == 0
    for k in range(100):
        assert library.fmi2DoStep(component, ctypes.c_double(0.01 * k), ctypes.c_double(0.01), 1) == 0
    value = ctypes.c_double()
    reference = ctypes.c_uint(references["x"])
    assert library.fmi2GetReal(component, ctypes.byref(reference), 1, ctypes.byref(value)) == 0
    print(repr(value.value))
    library.fmi2Terminate(component)
    library.fmi2FreeInstance(component)
""")

@pytest.fixture(scope="module")
def plant_fmu(tmp_path_factory):
    return build_model_fmu(registry.MODELS["AuvPlant"], tmp_path_factory.mktemp("plant"))


@pytest.fixture(scope="module")
def homeless_plant_fmu(tmp_path_factory, monkeypatch_module):
    """The plant FMU as a machine without the Python that built it sees it: the libpython it
    recorded is nowhere (path and name both absent)."""
    absent = tmp_path_factory.mktemp("no_python")
    monkeypatch_module.setattr(pythonfmu_libpython, "interpreter_library",
                               lambda: (str(absent), "libpython-not-installed.so.1.0"))
    return build_model_fmu(registry.MODELS["AuvPlant"], tmp_path_factory.mktemp("homeless"))


@pytest.fixture(scope="module")
def monkeypatch_module():
    patch = pytest.MonkeyPatch()
    yield patch
    patch.undo()


def unpacked(fmu, folder):
    shutil.unpack_archive(str(fmu), str(folder), "zip")
    return folder


def plant_x_after_one_second(python, folder):
    completed = subprocess.run([str(python), "-c", STEP_THE_PLANT, str(folder)], capture_output=True, text=True,
                               timeout=120)
    assert completed.returncode == 0, completed.stderr[-2000:]
    return float(completed.stdout.strip())


def test_the_binary_forwards_exactly_the_fmi_functions_of_pythonfmus(plant_fmu, tmp_path):
    folder = unpacked(plant_fmu, tmp_path)
    forwarder, real = (ctypes.CDLL(str(folder / "binaries" / "linux64" / name))
                       for name in ("AuvPlant.so", "AuvPlant.pythonfmu.so"))
    exported = subprocess.run(["nm", "-D", "--defined-only", str(folder / "binaries" / "linux64" / "AuvPlant.so")],
                              capture_output=True, text=True, check=True).stdout
    names = {line.split()[-1] for line in exported.splitlines()}
    pythonfmus = subprocess.run(["nm", "-D", "--defined-only", str(folder / "binaries" / "linux64" / "AuvPlant.pythonfmu.so")],
                                capture_output=True, text=True, check=True).stdout
    fmi = {line.split()[-1] for line in pythonfmus.splitlines() if line.split()[-1].startswith("fmi2")}
    assert names == fmi and len(fmi) == 34
    assert forwarder and real


@pytest.mark.skipif(not OTHER_PYTHON.is_file() or OTHER_PYTHON.resolve() == Path(sys.executable).resolve(),
                    reason=f"needs a second Python at {OTHER_PYTHON}")
def test_a_python_fmu_runs_in_another_python_than_the_one_that_built_it(plant_fmu, tmp_path):
    folder = unpacked(plant_fmu, tmp_path)
    here = plant_x_after_one_second(sys.executable, folder)
    there = plant_x_after_one_second(OTHER_PYTHON, folder)
    assert there == here  # the same model code, run by the other interpreter
    assert 0.9 < here < 1.1  # 1 s at the surge speed of 1 m/s, heading north from x0 = 0


def test_without_the_building_python_a_python_host_still_runs_it_and_another_host_is_told(homeless_plant_fmu,
                                                                                         which_python_host, tmp_path):
    driver = FmuDriver(homeless_plant_fmu, "plant")
    driver.initialize()
    assert driver.do_step(0.0, 0.01) == 0
    assert driver.get("x")[0] == pytest.approx(0.01, abs=1e-12)  # 0.01 s north at the surge speed 1 m/s
    driver.free()
    outcome, library, err = which_python(which_python_host, homeless_plant_fmu, tmp_path / "fmu")
    assert (outcome, library) == ("refused", None)
    assert "the host is not a Python process, and the Python the FMU was built with is not here" in err
    assert "libpython-not-installed.so.1.0" in err and "set ORCHESTRATE_LIBPYTHON" in err


#: A host that is not Python: dlopen the FMU's binary, fmi2Instantiate, and say which
#: libpython the process then has ("none" if it has none).
WHICH_PYTHON_HOST = textwrap.dedent("""
    #define _GNU_SOURCE
    #include <dlfcn.h>
    #include <stdarg.h>
    #include <stdio.h>
    #include "fmi2Functions.h"
    static void logger(fmi2ComponentEnvironment e, fmi2String name, fmi2Status status, fmi2String category,
                       fmi2String message, ...) {
        va_list arguments; va_start(arguments, message);
        vfprintf(stderr, message, arguments); fputc('\\n', stderr); va_end(arguments);
    }
    int main(int argc, char **argv) {
        void *library = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
        if (!library) { fprintf(stderr, "dlopen: %s\\n", dlerror()); return 2; }
        fmi2InstantiateTYPE *instantiate = (fmi2InstantiateTYPE *)dlsym(library, "fmi2Instantiate");
        fmi2CallbackFunctions callbacks = {logger, NULL, NULL, NULL, NULL};
        fmi2Component c = instantiate("plant", fmi2CoSimulation, argv[2], argv[3], &callbacks, fmi2False, fmi2True);
        Dl_info info;
        void *python = dlsym(RTLD_DEFAULT, "Py_IsInitialized");
        printf("%s %s\\n", c ? "instantiated" : "refused", python && dladdr(python, &info) ? info.dli_fname : "none");
        return c ? 0 : 1;
    }
""")


@pytest.fixture(scope="module")
def which_python_host(tmp_path_factory):
    folder = tmp_path_factory.mktemp("which_python_host")
    (folder / "host.c").write_text(WHICH_PYTHON_HOST)
    return compile_executable(PLATFORMS[machine_platform()], [folder / "host.c"], folder / "host", ("-std=c99",),
                              ("dl",), [pythonfmu_libpython.fmi_header_dir()])


@pytest.fixture(scope="module")
def moved_plant_fmu(tmp_path_factory, monkeypatch_module):
    """The plant FMU as a machine sees it where the building interpreter's libpython is not
    at the recorded path but a libpython of its name is elsewhere."""
    libdir, soname = RECORDED
    absent = tmp_path_factory.mktemp("moved_python")
    with monkeypatch_module.context() as patch:
        patch.setattr(pythonfmu_libpython, "interpreter_library", lambda: (str(absent), soname))
        return build_model_fmu(registry.MODELS["AuvPlant"], tmp_path_factory.mktemp("moved"))


def which_python(host, fmu, folder, environment=None):
    """(outcome, the libpython loaded) of ``host`` instantiating the plant ``fmu``."""
    folder = unpacked(fmu, folder)
    guid = __import__("fmpy").read_model_description(str(fmu)).guid
    completed = subprocess.run([str(host), str(folder / "binaries" / "linux64" / "AuvPlant.so"), guid,
                                (folder / "resources").as_uri()], capture_output=True, text=True, timeout=120,
                               # the embedded interpreter finds its prefix from "python3" on the PATH
                               env={"PATH": f"{BUILDING_PYTHON}/bin:/usr/bin:/bin", **(environment or {})})
    outcome, library = completed.stdout.strip().split(" ", 1)
    return outcome, Path(library) if library != "none" else None, completed.stderr


def test_a_host_without_python_loads_the_recorded_libpython_first(plant_fmu, which_python_host, tmp_path):
    libdir, soname = RECORDED
    outcome, library, err = which_python(which_python_host, plant_fmu, tmp_path / "fmu")
    assert (outcome, library) == ("instantiated", Path(libdir) / soname), err


def test_where_the_recorded_path_is_gone_the_soname_is_found_by_the_linker(moved_plant_fmu, which_python_host,
                                                                          tmp_path):
    libdir, soname = RECORDED
    # the linker's own search, steered as a user would: the same interpreter, found by name
    outcome, library, err = which_python(which_python_host, moved_plant_fmu, tmp_path / "steered",
                                         {"LD_LIBRARY_PATH": libdir})
    assert (outcome, library) == ("instantiated", Path(libdir) / soname), err


def test_orchestrate_libpython_is_tried_first_and_alone(plant_fmu, which_python_host, tmp_path):
    libdir, soname = RECORDED
    copy = tmp_path / "elsewhere" / soname  # another place of the same library, chosen by the user
    copy.parent.mkdir()
    shutil.copy(Path(libdir) / soname, copy)
    outcome, library, err = which_python(which_python_host, plant_fmu, tmp_path / "chosen",
                                         {"ORCHESTRATE_LIBPYTHON": str(copy)})
    assert (outcome, library) == ("instantiated", copy), err
    # a choice that cannot be loaded is reported, not replaced by the recorded libpython
    outcome, library, err = which_python(which_python_host, plant_fmu, tmp_path / "wrong",
                                         {"ORCHESTRATE_LIBPYTHON": str(tmp_path / "no-such-libpython.so")})
    assert (outcome, library) == ("refused", None)
    assert "the libpython ORCHESTRATE_LIBPYTHON names cannot be loaded" in err and "no-such-libpython.so" in err
