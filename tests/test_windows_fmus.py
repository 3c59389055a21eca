"""FMUs that carry only a Windows binary run on Linux: isolated, in a worker built for Windows
with the cross compiler, under Wine (orchestrate.master.isolation, docs/guarantees.md). A
Reference FMU compiled for win64 / x86_64-windows only gives the values of its Linux build;
the project's native FMUs with their Linux binaries removed reproduce the Linux closed loop
(within 1e-9 m, as tests/test_c_host.py finds the platforms' libm to agree). Without Wine the
run is refused in one line naming the platforms the FMU carries and what would run it."""

import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest

import orchestrate
from orchestrate import paths
from orchestrate.errors import OrchestrateError
from orchestrate.fmi import platforms
from orchestrate.master import isolation

CORPUS = paths.reference_fmus_dir()
HEADERS = Path(fmpy.__file__).parent / "c-code"
TOLERANCE = 1e-9  # m, as the C host's comparison
WHY_NOT = isolation.windows_unavailable()
needs_wine = pytest.mark.skipif(WHY_NOT is not None, reason=f"no Windows worker: {WHY_NOT}")


def without_linux_binaries(fmu, target):
    """A copy of the FMU at ``fmu`` without its Linux binaries."""
    with zipfile.ZipFile(fmu) as original, zipfile.ZipFile(target, "w") as copy:
        for item in original.infolist():
            if not any(f"binaries/{folder}/" in item.filename for folder in ("linux64", "x86_64-linux",
                                                                              "aarch64-linux")):
                copy.writestr(item, original.read(item))
    return target


def windows_build_of_reference_fmu(name, version, folder):
    """The Reference FMU ``name`` (FMI ``version``, 2 or 3) compiled from its sources for 64-bit
    Windows, its Linux binary left out."""
    fmu = CORPUS / f"fmi{version}" / f"{name}.fmu"
    if not fmu.is_file():
        pytest.skip(f"no Reference FMUs corpus at {CORPUS} (set {paths.REFERENCE_FMUS_VARIABLE})")
    unpacked = folder / f"{name}{version}"
    with zipfile.ZipFile(fmu) as archive:
        archive.extractall(unpacked)
    windows_folder = isolation.WINDOWS_FOLDERS[f"{version}.0"]
    (unpacked / "binaries" / windows_folder).mkdir(parents=True, exist_ok=True)
    sources = unpacked / "sources"
    files = [sources / "all.c"] if (sources / "all.c").is_file() else sorted(sources.glob("*.c"))
    platforms.compile_shared_library(platforms.PLATFORMS["x86_64-windows"], files,
                                     unpacked / "binaries" / windows_folder / f"{name}.dll",
                                     # the FMI names themselves, as the Linux binary exports them
                                     flags=("-DDISABLE_PREFIX", f"-DFMI_VERSION={version}", "-w"),  # its code, its warnings
                                     libraries=("shlwapi",),  # Resource turns its URI into a path with it
                                     include_dirs=[sources, HEADERS])
    built = folder / f"{name}{version}-built.fmu"
    with zipfile.ZipFile(built, "w") as archive:
        for path in sorted(unpacked.rglob("*")):
            if path.is_file():
                archive.write(path, path.relative_to(unpacked).as_posix())
    return fmu, without_linux_binaries(built, folder / f"{name}{version}-windows.fmu")


@needs_wine
@pytest.mark.slow
@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("name", ["Dahlquist", "Resource"])  # Resource reads a file of its resources folder
def test_a_reference_fmu_built_for_windows_only_gives_the_values_of_its_linux_build(tmp_path, name, version):
    linux_fmu, windows_fmu = windows_build_of_reference_fmu(name, version, tmp_path)
    on_linux = orchestrate.run(str(linux_fmu), stop_time=5, step_size=0.1)
    under_wine = orchestrate.run(str(windows_fmu), stop_time=5, step_size=0.1, output=tmp_path / "out")
    assert under_wine.status == on_linux.status == "ok", under_wine.error
    assert under_wine.result.columns == on_linux.result.columns
    assert np.allclose(under_wine.result.data, on_linux.result.data, rtol=1e-12, atol=0)
    assert (tmp_path / "out" / f"{name}.worker.log").is_file()  # isolated, as a Windows binary must be


@needs_wine
@pytest.mark.slow
@pytest.mark.parametrize("version", [2, 3])
def test_a_reference_fmu_built_for_windows_only_in_model_exchange_gives_the_values_of_its_linux_build(
        tmp_path, version):
    """BouncingBall integrated by the master's CVODE, its calls made under Wine: the bounces
    (state events) at the times of the Linux build, the values equal."""
    linux_fmu, windows_fmu = windows_build_of_reference_fmu("BouncingBall", version, tmp_path)
    on_linux = orchestrate.run(str(linux_fmu), interface="ModelExchange", stop_time=3)
    under_wine = orchestrate.run(str(windows_fmu), interface="ModelExchange", stop_time=3, output=tmp_path / "out")
    assert under_wine.status == on_linux.status == "ok", under_wine.error
    assert under_wine.result.columns == on_linux.result.columns
    assert np.allclose(under_wine.result.data, on_linux.result.data, rtol=1e-12, atol=0)
    assert under_wine.statistics["event_times"] == pytest.approx(on_linux.statistics["event_times"], rel=1e-12)
    assert len(on_linux.statistics["event_times"]) >= 5
    assert (tmp_path / "out" / "BouncingBall.worker.log").is_file()


@needs_wine
@pytest.mark.slow
@pytest.mark.parametrize("system", ["auv_sp_native", "auv_sp_fmi3"])
def test_the_native_fmus_with_only_their_windows_binaries_reproduce_the_linux_closed_loop(tmp_path, system):
    ssp = Path(orchestrate.run(system, stop_time=0.1).ssp)
    windows_only = tmp_path / "windows_only.ssp"
    with zipfile.ZipFile(ssp) as original, zipfile.ZipFile(windows_only, "w") as copy:
        for item in original.infolist():
            data = original.read(item)
            if item.filename.endswith(".fmu"):
                (tmp_path / "in.fmu").write_bytes(data)
                data = without_linux_binaries(tmp_path / "in.fmu", tmp_path / "out.fmu").read_bytes()
            copy.writestr(item, data)
    on_linux = orchestrate.run(str(ssp), stop_time=60)
    under_wine = orchestrate.run(str(windows_only), stop_time=60)
    assert under_wine.status == on_linux.status == "ok", under_wine.error
    columns = on_linux.result.columns
    assert under_wine.result.columns == columns
    for name in ("plant.x", "plant.y", "plant.z", "controller.e_v", "controller.e_h"):
        at = columns.index(name)
        assert np.max(np.abs(under_wine.result.data[:, at] - on_linux.result.data[:, at])) <= TOLERANCE, name


def test_without_wine_a_windows_only_fmu_is_refused_naming_its_platforms_and_what_would_run_it(
        tmp_path, monkeypatch):
    ssp = Path(orchestrate.run("auv_sp_native", stop_time=0.1).ssp)
    with zipfile.ZipFile(ssp) as archive:
        (tmp_path / "plant.fmu").write_bytes(archive.read("resources/AuvPlant_native.fmu"))
    windows_fmu = without_linux_binaries(tmp_path / "plant.fmu", tmp_path / "AuvPlant_windows.fmu")
    monkeypatch.setattr(isolation, "wine_loader", lambda: None)
    with pytest.raises(OrchestrateError) as refused:
        orchestrate.run(str(windows_fmu), stop_time=1)
    message = str(refused.value)
    assert "\n" not in message
    assert "it has binaries for win64 only" in message
    assert message.endswith("; Wine would run its Windows binary in an isolation worker, but wine64 is not "
                            "installed (Debian wine64)")


@needs_wine
@pytest.mark.slow  # Wine's first start on a machine makes its prefix, which takes some seconds
def test_a_windows_binary_that_is_no_windows_dll_is_one_line_saying_the_worker_could_not_load_it(tmp_path):
    """A Linux library in the win64 folder: Wine's LoadLibrary refuses it, and the run says so
    in one line, with what the worker printed."""
    ssp = Path(orchestrate.run("auv_sp_native", stop_time=0.1).ssp)
    with zipfile.ZipFile(ssp) as archive:
        (tmp_path / "plant.fmu").write_bytes(archive.read("resources/AuvPlant_native.fmu"))
    with zipfile.ZipFile(tmp_path / "plant.fmu") as original, \
            zipfile.ZipFile(tmp_path / "AuvPlant_native.fmu", "w") as copy:
        for item in original.infolist():
            if item.filename == "binaries/win64/AuvPlant_native.dll":
                continue
            data = original.read(item)
            if item.filename == "binaries/linux64/AuvPlant_native.so":
                item.filename = "binaries/win64/AuvPlant_native.dll"
            copy.writestr(item, data)
    failed = orchestrate.run(str(tmp_path / "AuvPlant_native.fmu"), stop_time=1)
    assert failed.status == "failed"
    message = failed.error
    assert "\n" not in message
    assert "fmi2Instantiate failed: isolated FMU 'AuvPlant_native' could not be loaded by its worker process in " \
           "fmi2Instantiate" in message
    assert message.endswith("AuvPlant_native.dll: error 193")  # ERROR_BAD_EXE_FORMAT
