"""Two Python FMUs (plant + singular-perturbation controller) in a JVM co-simulation
master, INTO-CPS Maestro 3.1.1, and the JVM exits cleanly in 5 of 5 runs.

Maestro unloads the FMUs after a complete run; with two pythonfmu FMUs that unload hangs the
JVM forever if anything calls the dynamic loader from the interpreter's finalization, which
runs while dlclose holds the loader's lock (the exit guard must not). Nothing is preloaded: the
Python FMUs' binaries find libpython themselves. Maestro needs
``-Dfmi.instantiate.with.empty.authority=true`` for pythonfmu FMUs (pythonfmu 0.7 strips only
``file://`` from the resource URI, not the ``file:/`` form FMI 2.0.3 allows).

Maestro's fixed-step algorithm is Jacobi-type (every input set from the outputs of the point
before any is set), so its trajectory is checked against `orchestrate run --algorithm jacobi`
of the same FMUs. The jar comes from Maven Central (``mvn dependency:get``) into the build
folder once; the test skips where Java or, for a first fetch, Maven is not installed.
A few simulated seconds suffice: the hang would come at unload. One run generates the
specification and interprets it, the other four interpret it again (each a fresh JVM).
"""

import csv
import json
import os
import shutil
import signal
import subprocess
import sys

import numpy as np
import pytest

from orchestrate.paths import build_dir

MAESTRO = "org.into-cps.maestro:maestro:3.1.1:jar:jar-with-dependencies"
REPOSITORY = build_dir() / "maven"
JAR = REPOSITORY / "org" / "into-cps" / "maestro" / "maestro" / "3.1.1" / "maestro-3.1.1-jar-with-dependencies.jar"
STOP, STEP = 3.0, 0.01
RUNS = 5
JVM_TIME_LIMIT = 180.0  # s; a run takes ~8 s (interpret) to ~20 s (generate and interpret) here
MEASURED = ("x", "y", "z", "theta", "psi", "u", "v", "w", "q", "r")
TORQUES = ("tau_q", "tau_r")
TOLERANCE = 1e-9


def maestro_jar():
    if shutil.which("java") is None:
        pytest.skip("no java to run INTO-CPS Maestro (Debian: openjdk-17-jre-headless)")
    if not JAR.is_file():
        if shutil.which("mvn") is None:
            pytest.skip(f"no {JAR} and no mvn to fetch it from Maven Central (Debian: maven)")
        fetched = subprocess.run(["mvn", "-q", "-B", "dependency:get", f"-Dmaven.repo.local={REPOSITORY}",
                                  f"-Dartifact={MAESTRO}", "-Dtransitive=false"],
                                 capture_output=True, text=True, timeout=600)
        assert fetched.returncode == 0 and JAR.is_file(), (fetched.stdout + fetched.stderr)[-2000:]
    return JAR


def maestro_configuration(fmus):
    """Maestro's (legacy, INTO-CPS multi-model) JSON: the AUV loop of plant and controller."""
    connections = {f"{{plant}}.plant.{name}": [f"{{controller}}.controller.{name}"] for name in MEASURED}
    connections.update({f"{{controller}}.controller.{name}": [f"{{plant}}.plant.{name}"] for name in TORQUES})
    return {"fmus": {"{plant}": fmus["AuvPlant"].resolve().as_uri(),
                     "{controller}": fmus["SpController"].resolve().as_uri()},
            "connections": connections, "parameters": {}, "startTime": 0.0, "endTime": STOP,
            "algorithm": {"type": "fixed-step", "size": STEP}}


def run_jvm(arguments, folder):
    """Run Java with ``arguments`` in ``folder``; (exit code, log). A JVM that has not exited
    within the time limit is killed (SIGTERM does not end one that hangs in an unload)."""
    log = folder / "maestro.log"
    with open(log, "wb") as output:
        jvm = subprocess.Popen(["java", f"-Djava.io.tmpdir={folder}", "-Dfmi.instantiate.with.empty.authority=true",
                                *arguments], cwd=folder, stdout=output, stderr=subprocess.STDOUT,
                               stdin=subprocess.DEVNULL, start_new_session=True,
                               env={**os.environ, "LD_PRELOAD": ""})
        try:
            code = jvm.wait(timeout=JVM_TIME_LIMIT)
        except subprocess.TimeoutExpired:
            os.killpg(jvm.pid, signal.SIGKILL)
            jvm.wait()
            code = None
    return code, log.read_text(errors="replace")


def read_csv(path):
    with open(path, newline="") as file:
        reader = csv.reader(file)
        header = next(reader)
        data = np.array([[float(value) for value in row] for row in reader])
    return header, data


def column(header, data, suffix):
    (index,) = [i for i, name in enumerate(header) if name.endswith(suffix)]
    return data[:, index]


@pytest.fixture(scope="module")
def jacobi_reference(project_fmus, tmp_path_factory):
    from auv_cosim.systems import write_auv_ssp
    folder = tmp_path_factory.mktemp("jacobi")
    ssp = write_auv_ssp("auv_sp", {name: project_fmus[name] for name in ("AuvPlant", "SpController")},
                        folder / "auv_sp.ssp")
    completed = subprocess.run([sys.executable, "-m", "orchestrate", "run", str(ssp), "--algorithm", "jacobi",
                                "--stop-time", repr(STOP), "--step-size", repr(STEP), "--no-plot",
                                "--output", str(folder / "run")], capture_output=True, text=True, timeout=600)
    assert completed.returncode == 0, completed.stderr[-2000:]
    return read_csv(folder / "run" / "results.csv")


@pytest.mark.slow
def test_two_python_fmus_run_in_maestro_and_the_jvm_exits_cleanly_five_times_in_five(
        project_fmus, jacobi_reference, tmp_path):
    jar = maestro_jar()
    configuration = tmp_path / "auv_sp.json"
    configuration.write_text(json.dumps(maestro_configuration(project_fmus), indent=1))
    outcomes, differences = [], []
    for k in range(RUNS):
        folder = tmp_path / f"run{k + 1}"
        folder.mkdir()
        if k == 0:
            arguments = ["-jar", str(jar), "import", "sg1", str(configuration), f"-output={folder}", "-i"]
        else:
            arguments = ["-jar", str(jar), "interpret", "--no-expand", f"-output={folder}",
                         str(tmp_path / "run1" / "spec.mabl")]
        code, log = run_jvm(arguments, folder)
        outcomes.append(code)
        assert code is not None, f"run {k + 1}: the JVM did not exit within {JVM_TIME_LIMIT:g} s; log:\n{log[-3000:]}"
        assert code == 0, f"run {k + 1}: the JVM exited with {code}; log:\n{log[-3000:]}"
        assert "UnLoad FMU" in log, "Maestro did not unload the FMUs"
        header, data = read_csv(folder / "outputs.csv")
        assert len(data) == round(STOP / STEP) + 1 and data[-1, 0] == pytest.approx(STOP)
        reference_header, reference = jacobi_reference
        differences.append(max(
            float(np.max(np.abs(column(header, data, f"plant.{name}") - column(reference_header, reference,
                                                                               f"plant.{name}"))))
            for name in ("x", "y", "z")))
    print(f"\nMaestro 3.1.1, two Python FMUs, {RUNS} runs of {STOP:g} s: exit codes {outcomes}; "
          f"max |x, y, z - orchestrate jacobi| {max(differences):.3g} m")
    assert max(differences) <= TOLERANCE
