"""The native FMUs in a host of the project's own, without Python, on each platform.

tests/host/fmu_host.c, compiled for x86_64 Linux, x86_64 Windows and aarch64 Linux, loads the
plant and the controller FMU from their unpacked folders (dlopen / LoadLibrary), runs the
default closed loop (h = 0.01 s, 60 s) in the delay-free order and writes the trajectory;
the Windows build runs under Wine, the aarch64 build under qemu-aarch64. Each run agrees with
`orchestrate run` of the same FMUs on Linux: x, y, z, e_v, e_h within 1e-9 m at every
communication point (the platforms' libm may differ in the last bits).
"""

import csv
import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract

from orchestrate.fmi import platforms as fmi_platforms
from orchestrate.errors import OrchestrateError

sys.path.insert(0, str(Path(__file__).resolve().parent / "host"))
import host  # noqa: E402

STOP, STEP = 60.0, 0.01
TOLERANCE = 1e-9  # m
COMPARED = [("plant", "x"), ("plant", "y"), ("plant", "z"), ("controller", "e_v"), ("controller", "e_h")]
RUNS = [(2, "x86_64-linux"), (2, "x86_64-windows"), (3, "x86_64-linux"), (3, "x86_64-windows"), (3, "aarch64-linux")]
MEASURED_DIFFERENCES = {}


def read_csv(path):
    with open(path, newline="") as file:
        reader = csv.reader(file)
        header = next(reader)
        data = np.array([[float(value) for value in row] for row in reader])
    return {name: data[:, i] for i, name in enumerate(header)}


@pytest.fixture(scope="session")
def host_scratch(tmp_path_factory):
    """One folder for the session's host builds and its one Wine prefix."""
    return tmp_path_factory.mktemp("c_host")


@pytest.fixture(scope="session")
def hosts(host_scratch):
    """{platform: the host compiled for it, or the reason it cannot be built or run here}."""
    built = {}
    for name, platform in fmi_platforms.PLATFORMS.items():
        why = fmi_platforms.unavailable_platforms([name]).get(name)
        if why is None:
            try:
                built[name] = (host.compile_host(platform, host_scratch), host.runner(platform, host_scratch))
                continue
            except (OrchestrateError, host.Unavailable) as error:
                why = str(error)
        built[name] = why
    return built


def host_for(hosts, platform):
    found = hosts[platform]
    if isinstance(found, str):
        print(f"\nskipped: the C host cannot run on {platform} here: {found}")
        pytest.skip(f"the C host cannot run on {platform} here: {found}")
    return found


@pytest.fixture(scope="session")
def unpacked_native(native_fmus, host_scratch):
    """{FMU name: (unpacked folder, .fmu)} of the session's native FMUs."""
    return {name: (Path(extract(str(path), str(host_scratch / "unpacked" / name))), path)
            for name, path in native_fmus.items()}


@pytest.fixture(scope="session")
def orchestrate_runs(native_ssps, host_scratch):
    """FMI version -> the `orchestrate run` trajectory of auv_sp with the session's native FMUs."""
    import subprocess
    runs = {}
    for fmi_version, archive in ((2, "auv_sp_native"), (3, "auv_sp_fmi3")):
        output = host_scratch / f"orchestrate_{archive}"
        completed = subprocess.run([sys.executable, "-m", "orchestrate", "run", str(native_ssps[archive]),
                                    "--stop-time", repr(STOP), "--step-size", repr(STEP), "--no-plot",
                                    "--output", str(output)], capture_output=True, text=True, timeout=600)
        assert completed.returncode == 0, completed.stderr[-2000:]
        runs[fmi_version] = read_csv(output / "results.csv")
    return runs


@pytest.mark.parametrize("fmi_version, platform", RUNS, ids=[f"fmi{v}-{p}" for v, p in RUNS])
def test_the_c_host_runs_the_closed_loop_of_orchestrate_run_on_each_platform(
        hosts, unpacked_native, orchestrate_runs, host_scratch, fmi_version, platform):
    program, run = host_for(hosts, platform)
    suffix = "_native" if fmi_version == 2 else "_fmi3"
    output = host_scratch / f"trajectory_fmi{fmi_version}_{platform}.csv"
    arguments = host.closed_loop_command(run, fmi_version, unpacked_native["AuvPlant" + suffix],
                                         unpacked_native["SpController" + suffix], STOP, STEP, output, COMPARED)
    completed = run.run(program, arguments)
    assert completed.returncode == 0, completed.stderr[-3000:]
    trajectory, reference = read_csv(output), orchestrate_runs[fmi_version]
    assert len(trajectory["time"]) == round(STOP / STEP) + 1
    assert np.array_equal(trajectory["time"], reference["time"])
    differences = {f"{role}.{name}": float(np.max(np.abs(trajectory[f"{role}.{name}"] - reference[f"{role}.{name}"])))
                   for role, name in COMPARED}
    MEASURED_DIFFERENCES[(fmi_version, platform)] = differences
    print(f"\nFMI {fmi_version} on {platform}: max |host - orchestrate run| over 60 s: "
          + ", ".join(f"{name} {value:.3g} m" for name, value in differences.items()))
    assert max(differences.values()) <= TOLERANCE, differences


# ------------------------------------------------------------------ Python FMUs in a C host
PYTHON_STOP = 10.0


def test_python_fmus_run_in_the_c_host_without_preloading_libpython_and_unload_cleanly(
        hosts, project_fmus, orchestrate_runs, host_scratch):
    """pythonfmu's binary names no libpython ("undefined symbol: _Py_NoneStruct" in any host
    that is not Python, unless it preloads libpython); the build links it to the interpreter
    that built it. The host loads the plant's library first and instantiates the controller
    first, as INTO-CPS Maestro 3.1.1 does: unloading the controller's library then ends the
    interpreter, and the exit guard's atexit handler, which called the dynamic loader from
    there, deadlocked against the dlclose. Python and native FMUs agree to ~1e-15 relative."""
    program, run = host_for(hosts, fmi_platforms.machine_platform())
    folders = {name: (Path(extract(str(project_fmus[name]), str(host_scratch / "python" / name))), project_fmus[name])
               for name in ("AuvPlant", "SpController")}
    output = host_scratch / "trajectory_python_fmus.csv"
    arguments = host.closed_loop_command(run, 2, folders["AuvPlant"], folders["SpController"], PYTHON_STOP, STEP,
                                         output, COMPARED)
    run = dataclasses.replace(run, environment={**run.environment, "LD_PRELOAD": "", "LD_LIBRARY_PATH": ""})
    completed = run.run(program, ["--instantiate-in-reverse", *arguments], timeout=120)  # a hang is killed
    assert completed.returncode == 0, completed.stderr[-3000:]
    trajectory, reference = read_csv(output), orchestrate_runs[2]
    points = len(trajectory["time"])
    assert points == round(PYTHON_STOP / STEP) + 1
    for role, name in COMPARED:
        column = f"{role}.{name}"
        assert np.max(np.abs(trajectory[column] - reference[column][:points])) <= TOLERANCE, column
