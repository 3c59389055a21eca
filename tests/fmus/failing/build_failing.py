"""Compile the C test FMU ``Failing`` (see failing.c) into an .fmu with gcc."""

import subprocess
import tempfile
import zipfile
from pathlib import Path

import fmpy

HERE = Path(__file__).resolve().parent


def build_failing_fmu(dest_dir):
    dest_dir = Path(dest_dir)
    dest_dir.mkdir(parents=True, exist_ok=True)
    headers = Path(fmpy.__file__).parent / "c-code"
    with tempfile.TemporaryDirectory() as scratch:
        library = Path(scratch) / "Failing.so"
        subprocess.run(["gcc", "-shared", "-fPIC", "-O1", f"-I{headers}", str(HERE / "failing.c"),
                        "-o", str(library)], check=True)
        target = dest_dir / "Failing.fmu"
        with zipfile.ZipFile(target, "w") as fmu:
            fmu.write(HERE / "modelDescription.xml", "modelDescription.xml")
            fmu.write(library, f"binaries/{fmpy.platform}/Failing.so")
    return target
