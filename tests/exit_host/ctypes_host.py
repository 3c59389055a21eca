"""The smallest Python host of an FMI 2.0 co-simulation FMU: extract it, instantiate it through
ctypes, free it and exit. With the argument ``guarded`` it installs the exit guard
(orchestrate.python_fmu.exit_guard) once the binary is loaded, as orchestrate does. Used under
valgrind by tests/test_exit_guard.py."""

import ctypes
import sys
import tempfile
import zipfile
from pathlib import Path
from xml.etree import ElementTree

LOGGER = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                          ctypes.c_char_p)


class Callbacks(ctypes.Structure):
    _fields_ = [("logger", LOGGER), ("allocateMemory", ctypes.c_void_p),
                ("freeMemory", ctypes.c_void_p), ("stepFinished", ctypes.c_void_p),
                ("componentEnvironment", ctypes.c_void_p)]


def instantiate_and_free(fmu):
    folder = Path(tempfile.mkdtemp())
    with zipfile.ZipFile(fmu) as archive:
        archive.extractall(folder)
    root = ElementTree.parse(folder / "modelDescription.xml").getroot()
    identifier = root.find("CoSimulation").get("modelIdentifier")
    library = ctypes.CDLL(str(folder / "binaries" / "linux64" / f"{identifier}.so"))
    if GUARDED:
        from orchestrate.python_fmu import exit_guard
        exit_guard.install()  # after the load, as orchestrate does
    library.fmi2Instantiate.restype = ctypes.c_void_p
    library.fmi2Instantiate.argtypes = [ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                                        ctypes.c_char_p, ctypes.POINTER(Callbacks), ctypes.c_int,
                                        ctypes.c_int]
    library.fmi2FreeInstance.argtypes = [ctypes.c_void_p]
    logger = LOGGER(lambda *message: None)
    callbacks = Callbacks(logger, None, None, None, None)
    cosimulation = 1
    component = library.fmi2Instantiate(b"instance", cosimulation, root.get("guid").encode(),
                                        (folder / "resources").as_uri().encode(),
                                        ctypes.byref(callbacks), 0, 0)
    if not component:
        sys.exit(f"fmi2Instantiate of {fmu} failed")
    library.fmi2FreeInstance(component)


GUARDED = sys.argv[2:3] == ["guarded"]

if __name__ == "__main__":
    instantiate_and_free(sys.argv[1])
