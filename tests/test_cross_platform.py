"""The native FMUs go where the tools are.

- every native FMU carries a binary for x86_64 Linux, x86_64 Windows and (FMI 3.0) aarch64
  Linux, each in its standard folder (FMI 2.0 names linux64 and win64, and no folder for
  aarch64 Linux), built for the right machine;
- each binary exports exactly the FMI functions, and needs nothing but the platform's C
  library: the Windows DLLs no MinGW runtime DLL, the Linux libraries only libc and libm;
- a platform whose compiler is missing is left out with a one-line note, and `orchestrate
  info` lists the platforms an FMU carries;
- a binary is compiled once per content of its sources and headers, options and compiler:
  built again from the same, it is the library of the first build, copied from the build folder;
- each FMU's ``sources/`` builds by itself, in an empty folder with only the C compiler and
  what the archive says, into a binary that steps bit for bit as the shipped one.

The closed loop run by the C test host on each platform is in tests/test_c_host.py.
"""

import ctypes
import dataclasses
import os
import re
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract
from lxml import etree

from orchestrate.fmi import platforms as fmi_platforms
from orchestrate.check.sequence import FMI2_REQUIRED_FUNCTIONS
from auv_cosim.native_build import fmi_header_dir
from test_native_fmus import NAMES, SUFFIX, Driver, closed_loop

#: FMI version -> {standard folder: platform}. FMI 2.0.4 (2.3, "FMU Distribution") names
#: win32, win64, linux32, linux64, darwin32 and darwin64 only; FMI 3.0's platform tuples give
#: aarch64 Linux the folder aarch64-linux.
STANDARD_FOLDERS = {2: {"linux64": "x86_64-linux", "win64": "x86_64-windows"},
                    3: {"x86_64-linux": "x86_64-linux", "x86_64-windows": "x86_64-windows",
                        "aarch64-linux": "aarch64-linux"}}
#: What `readelf -h` / `objdump -f` say about a binary of each platform.
MACHINE = {"x86_64-linux": ("readelf", "Advanced Micro Devices X86-64"), "aarch64-linux": ("readelf", "AArch64"),
           "x86_64-windows": ("objdump", "file format pei-x86-64")}
#: The DLLs every Windows installation has; anything else (libgcc_s_seh-1.dll,
#: libwinpthread-1.dll, ...) would have to be shipped with the FMU.
WINDOWS_SYSTEM_DLLS = {"KERNEL32.dll", "msvcrt.dll"}
SOURCES_STEPS = 2000  # 20 s of closed loop: every branch of the models runs in the first seconds


def fmi_functions(fmi_version):
    """The functions a native FMU exports: every function of fmi2Functions.h (FMI 2.0's common,
    co-simulation and model-exchange functions: the native FMUs offer both interfaces) or of
    fmi3Functions.h (a binary FMU has them all, whatever its interface types)."""
    header = (fmi_header_dir() / f"fmi{fmi_version}Functions.h").read_text()
    functions = set(re.findall(rf"^\s*FMI{fmi_version}_Export\s+\w+TYPE\s+(fmi{fmi_version}\w+);", header,
                               re.MULTILINE))
    assert fmi_version == 3 or set(FMI2_REQUIRED_FUNCTIONS) < functions
    return functions


def require_all_platforms():
    missing = fmi_platforms.unavailable_platforms()
    if missing:
        pytest.skip("; ".join(f"{name}: {why}" for name, why in missing.items())
                    + " (`make setup-test` installs the Debian packages as root)")


def unpacked(native_fmus, tmp_path_factory):
    """{FMU name: extracted folder} of every native FMU."""
    folder = tmp_path_factory.mktemp("native_unpacked")
    return {name: Path(extract(str(path), str(folder / name))) for name, path in native_fmus.items()}


@pytest.fixture(scope="module")
def unpacked_fmus(native_fmus, tmp_path_factory):
    return unpacked(native_fmus, tmp_path_factory)


def version_of(fmu_name):
    return 2 if fmu_name.endswith(SUFFIX[2]) else 3


def binaries(folder, fmu_name):
    """{platform: the binary's path} of an unpacked FMU, from the standard folders."""
    fmi_version = version_of(fmu_name)
    found = {}
    for platform_folder in (Path(folder) / "binaries").iterdir():
        platform = fmi_platforms.PLATFORMS[STANDARD_FOLDERS[fmi_version][platform_folder.name]]
        found[platform.name] = platform_folder / f"{fmu_name}{platform.library_suffix}"
    return found


def tool_output(*command):
    return subprocess.run(command, capture_output=True, text=True, check=True).stdout


# ------------------------------------------------------------------ the archive
def test_each_native_fmu_carries_a_binary_for_every_platform_in_its_standard_folder(unpacked_fmus):
    require_all_platforms()
    assert len(unpacked_fmus) == 2 * len(NAMES)
    for fmu_name, folder in unpacked_fmus.items():
        fmi_version = version_of(fmu_name)
        folders = sorted(p.name for p in (folder / "binaries").iterdir())
        assert folders == sorted(STANDARD_FOLDERS[fmi_version]), (fmu_name, folders)
        for platform, binary in binaries(folder, fmu_name).items():
            assert [p.name for p in binary.parent.iterdir()] == [binary.name], (fmu_name, platform)
            tool, machine = MACHINE[platform]
            described = tool_output("readelf", "-h", str(binary)) if tool == "readelf" else \
                tool_output("x86_64-w64-mingw32-objdump", "-f", str(binary))
            assert machine in described, (fmu_name, platform, described)
        # one archive, one modelDescription, one token for every binary in it
        token_attribute = "guid" if fmi_version == 2 else "instantiationToken"
        assert etree.parse(str(folder / "modelDescription.xml")).getroot().get(token_attribute)


def test_windows_dlls_need_no_mingw_runtime_and_export_exactly_the_fmi_functions(unpacked_fmus):
    require_all_platforms()
    for fmu_name, folder in unpacked_fmus.items():
        dll = binaries(folder, fmu_name)["x86_64-windows"]
        headers = tool_output("x86_64-w64-mingw32-objdump", "-p", str(dll))
        imported = set(re.findall(r"^\s*DLL Name: (\S+)", headers, re.MULTILINE))
        assert imported <= WINDOWS_SYSTEM_DLLS, (fmu_name, imported)
        table = headers.split("[Ordinal/Name Pointer] Table", 1)[1]
        exported = set(re.findall(r"^\s*\[\s*\d+\] (\w+)\s*$", table, re.MULTILINE))
        assert exported == fmi_functions(version_of(fmu_name)), (fmu_name, exported ^ fmi_functions(version_of(fmu_name)))


def test_linux_libraries_of_both_architectures_export_exactly_the_fmi_functions(unpacked_fmus):
    require_all_platforms()
    for fmu_name, folder in unpacked_fmus.items():
        for platform, library in binaries(folder, fmu_name).items():
            if platform.endswith("-windows"):
                continue
            symbols = tool_output("nm", "-D", "--defined-only", str(library))
            exported = {line.split()[-1] for line in symbols.splitlines() if line.split()[1] in "TtWDdBbRr"}
            assert exported == fmi_functions(version_of(fmu_name)), (fmu_name, platform)
            dynamic = tool_output("readelf", "-d", str(library))
            assert set(re.findall(r"Shared library: \[([^\]]+)\]", dynamic)) <= {"libm.so.6", "libc.so.6"}
            assert "[$ORIGIN]" in dynamic, (fmu_name, platform, "RPATH=$ORIGIN, as the standards ask")


@pytest.mark.slow
def test_a_platform_without_its_compiler_is_left_out_with_a_one_line_note(monkeypatch, tmp_path):
    from auv_cosim.native_build import platform_notes
    from auv_cosim.native_build import build_native_fmu
    absent = dataclasses.replace(fmi_platforms.PLATFORMS["aarch64-linux"], compiler_command="no-such-aarch64-gcc")
    monkeypatch.setitem(fmi_platforms.PLATFORMS, "aarch64-linux", absent)
    fmu = build_native_fmu("SpController", 3, tmp_path)
    with zipfile.ZipFile(fmu) as archive:
        folders = {name.split("/")[1] for name in archive.namelist() if name.startswith("binaries/")}
        assert archive.testzip() is None
    assert "aarch64-linux" not in folders and "x86_64-linux" in folders
    notes = platform_notes()
    assert "note: the native FMUs carry no aarch64-linux binaries: no-such-aarch64-gcc is not installed " \
           "(Debian: gcc-aarch64-linux-gnu libc6-dev-arm64-cross)" in notes
    assert len(notes) == len(fmi_platforms.unavailable_platforms()) and all("\n" not in note for note in notes)


def test_a_shared_library_is_compiled_once_per_sources_headers_options_and_compiler(tmp_path, monkeypatch):
    monkeypatch.setenv("ORCHESTRATE_BUILD_DIR", str(tmp_path / "build"))
    platform = fmi_platforms.PLATFORMS[fmi_platforms.machine_platform()]
    sources = tmp_path / "sources"
    sources.mkdir()
    (sources / "answer.c").write_text('#include "answer.h"\nint answer(void) { return ANSWER; }\n')
    (sources / "answer.h").write_text("#define ANSWER 41\n")
    compilations = []
    run = fmi_platforms.subprocess.run

    def counted(command, **options):
        compilations.append(command)
        return run(command, **options)
    monkeypatch.setattr(fmi_platforms.subprocess, "run", counted)

    def built(name, flags=("-O2",)):
        (tmp_path / name).mkdir()
        library = fmi_platforms.reused_shared_library(platform, [sources / "answer.c"], tmp_path / name / "answer.so",
                                                      flags, include_dirs=[sources])
        return library, ctypes.CDLL(str(library)).answer()

    first, answer = built("first")
    assert (answer, len(compilations)) == (41, 1)
    again, answer = built("again")
    assert (answer, len(compilations)) == (41, 1) and again.read_bytes() == first.read_bytes()
    (sources / "answer.h").write_text("#define ANSWER 42\n")  # an edited header compiles afresh
    assert built("edited") == (tmp_path / "edited" / "answer.so", 42) and len(compilations) == 2
    built("other_flags", ("-O1",))
    assert len(compilations) == 3
    (sources / "answer.c").write_text("int answer(void) { int unused; return 0; }\n")
    with pytest.raises(fmi_platforms.CompileError, match="warned"):
        built("warned", ("-Wall",))
    assert len(compilations) == 4
    with pytest.raises(fmi_platforms.CompileError, match="warned"):  # a warning is never kept as a library
        built("warned_again", ("-Wall",))
    assert len(compilations) == 5


def test_orchestrate_info_lists_the_platforms_an_fmu_carries(native_fmus, capsys):
    require_all_platforms()
    from orchestrate.cli import main
    assert main(["info", str(native_fmus["SpController_fmi3"])]) == 0
    assert "platforms  aarch64-linux, x86_64-linux, x86_64-windows; C sources\n" in capsys.readouterr().out
    assert main(["info", str(native_fmus["AuvPlant_native"])]) == 0
    assert "platforms  linux64, win64; C sources\n" in capsys.readouterr().out


# ------------------------------------------------------------------ sources only
def build_from_sources(fmu_path, folder):
    """Compile the FMU's sources/ in the empty ``folder`` the way the archive says, with this
    machine's C compiler and nothing of this project: the files from SourceFiles (FMI 2.0)
    or buildDescription.xml (FMI 3.0), the compiler options and libraries from
    buildDescription.xml (FMI 3.0; FMI 2.0.4 lets an FMI 2.0 FMU carry it too, and it takes
    precedence). Returns the shared library."""
    folder.mkdir()
    with zipfile.ZipFile(fmu_path) as archive:
        model = etree.fromstring(archive.read("modelDescription.xml"))
        for member in archive.namelist():
            if member.startswith("sources/"):
                archive.extract(member, folder)
    build = etree.parse(str(folder / "sources" / "buildDescription.xml")).getroot()
    (configuration,) = build.iter("BuildConfiguration")
    (file_set,) = configuration.iter("SourceFileSet")
    listed = [f.get("name") for f in file_set.iter("SourceFile")]
    if model.get("fmiVersion") == "2.0":  # both interfaces, one binary of the same sources
        for interface in ("ModelExchange", "CoSimulation"):
            assert [f.get("name") for f in model.find(interface).iter("File")] == listed
    identifier = model.find("CoSimulation").get("modelIdentifier")
    assert model.find("ModelExchange").get("modelIdentifier") == identifier
    assert configuration.get("modelIdentifier") == identifier
    library = folder / f"{identifier}.so"
    command = [os.environ.get("CC", "cc"), "-shared", "-fPIC", *file_set.get("compilerOptions").split(),
               *(str(folder / "sources" / name) for name in listed), "-o", str(library),
               *(f"-l{lib.get('name')}" for lib in configuration.iter("Library"))]
    result = subprocess.run(command, capture_output=True, text=True, cwd=folder)
    assert result.returncode == 0 and result.stderr == "", result.stderr
    return library


@pytest.mark.parametrize("fmu_name", [name + SUFFIX[version] for version in (2, 3) for name in NAMES])
def test_an_fmus_sources_build_alone_into_a_binary_that_steps_bit_identically(native_fmus, fmu_name, tmp_path):
    fmi_version = version_of(fmu_name)
    rebuilt = build_from_sources(native_fmus[fmu_name], tmp_path / "empty")
    # the same FMU with the rebuilt binary in place of the shipped one
    swapped = Path(extract(str(native_fmus[fmu_name]), str(tmp_path / "swapped")))
    platform_folder = "linux64" if fmi_version == 2 else "x86_64-linux"
    rebuilt.replace(swapped / "binaries" / platform_folder / rebuilt.name)
    model = fmu_name[:-len(SUFFIX[fmi_version])]
    controller = "SpController" if model == "AuvPlant" else model
    runs = []
    for replacement in (None, swapped):
        fmus = {name: native_fmus[name + SUFFIX[fmi_version]] for name in ("AuvPlant", controller)}
        if replacement is not None:
            fmus[model] = replacement
        plant, control = (Driver(fmus[name], role).initialize() for name, role in
                          (("AuvPlant", "plant"), (controller, "controller")))
        runs.append(closed_loop(plant, control, SOURCES_STEPS * 0.01))
        assert not any(plant.statuses + control.statuses)
    shipped, again = runs
    assert set(shipped) == set(again)
    different = [name for name in shipped if not np.array_equal(shipped[name], again[name])]
    assert not different, different
