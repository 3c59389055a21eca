"""A regular install: the wheel ``python -m build`` makes, installed into a fresh venv, runs
``orchestrate build`` and the default system from a folder outside the checkout, with its
builds in the user's cache folder, nothing written into site-packages or the checkout, and
the README's commands and Python example from empty folders."""

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from conftest import REPOSITORY


def run(command, **options):
    completed = subprocess.run(command, capture_output=True, text=True, timeout=900, **options)
    assert completed.returncode == 0, f"{' '.join(map(str, command))}\n{completed.stdout}\n{completed.stderr}"
    return completed


def dependency_folders():
    """The folders of sys.path that hold installed distributions: where the environment the
    tests run in imports the wheel's dependencies (fmpy, numpy, ...) from, whichever it is (a
    venv's own site-packages, its base's, the system's, the user's, a folder a .pth file adds)."""
    return [folder for folder in sys.path
            if folder and any(next(Path(folder).glob(pattern), None) for pattern in ("*.dist-info", "*.egg-info"))]


def snapshot(folder):
    return {path: path.stat().st_mtime_ns for path in Path(folder).rglob("*")}


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    """The wheel of a clean copy of the checkout (git archive: what a fresh clone has)."""
    source = tmp_path_factory.mktemp("source")
    archive = subprocess.run(["git", "-C", str(REPOSITORY), "ls-files", "-z", "--cached", "--others",
                              "--exclude-standard"], capture_output=True, check=True).stdout
    for name in filter(None, archive.decode().split("\0")):
        origin = REPOSITORY / name
        if origin.is_file():
            target = source / name
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(origin.read_bytes())
    dist = tmp_path_factory.mktemp("dist")
    # no isolation: the build backend (setuptools) is the one installed here, no download
    run([sys.executable, "-m", "build", "--wheel", "--no-isolation", "--outdir", str(dist), str(source)])
    (wheel_file,) = dist.glob("auv_cosim-*.whl")
    return wheel_file


def test_the_wheel_carries_the_fmu_scripts_the_c_sources_and_the_studies(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    for member in ("auv_cosim/plant_fmu/AuvPlant.py", "auv_cosim/controller_fmu/SpController.py",
                   "auv_cosim/controller_fmu/path_controller.py", "auv_cosim/c/fmi/fmi_common.c",
                   "auv_cosim/c/fmi/fmi3_wrapper.c", "auv_cosim/c/core/plant.c",
                   "auv_cosim/c/models/SpController/sp_controller_model.c", "auv_cosim/ssp/auv_systems.py",
                   "auv_cosim/ssp/studies/monte_carlo.toml", "orchestrate/master/kernel/step_loop.c",
                   "orchestrate/master/isolation/worker.c", "orchestrate/master/isolation/proxy.c",
                   "orchestrate/master/isolation/protocol.h", "orchestrate/master/isolation/listen.h",
                   "auv_core/plant.py", "orchestrate/python_fmu/slave.py",
                   "orchestrate/python_fmu/exit_guard.py"):
        assert member in names, member
    assert not [name for name in names if name.startswith(("tests/", "benchmarks/", "build/"))]


@pytest.mark.slow
def test_the_installed_wheel_builds_and_runs_the_default_system_from_any_folder(wheel, tmp_path):
    venv = tmp_path / "venv"
    run([sys.executable, "-m", "venv", str(venv)])
    python, orchestrate = venv / "bin" / "python", venv / "bin" / "orchestrate"
    run([python, "-m", "pip", "install", "--quiet", "--no-deps", "--no-index", str(wheel)])
    site = Path(run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"]).stdout.strip())
    # The package comes only from the wheel; its dependencies from the environment the tests run
    # in, whichever it is (--system-site-packages would give the base interpreter's, which inside
    # a venv lack them), with no registry. Written after pip ran, so that pip does not take the
    # package installed there for this one. A .pth file's folders come after the venv's own and
    # their .pth files are not run, so an editable install there stays out of sight.
    (site / "tested-environment.pth").write_text("".join(f"{folder}\n" for folder in dependency_folders()))
    located = run([python, "-c", "import orchestrate, auv_cosim; print(orchestrate.__file__, auv_cosim.__file__)"],
                  cwd=tmp_path).stdout.split()
    assert all(Path(path).is_relative_to(site) for path in located), located

    work, cache = tmp_path / "work", tmp_path / "cache"
    work.mkdir()
    environment = {key: value for key, value in os.environ.items() if key != "ORCHESTRATE_BUILD_DIR"}
    environment |= {"XDG_CACHE_HOME": str(cache), "PYTHONNOUSERSITE": "1"}
    installed, checkout_build = snapshot(site), snapshot(REPOSITORY / "build")
    built = run([orchestrate, "build"], cwd=work, env=environment).stdout
    assert built.splitlines()[0] == f"build folder {cache / 'orchestrate'}"
    ran = run([orchestrate, "run", "--stop-time", "2"], cwd=work, env=environment).stdout
    assert "status      ok" in ran and "e_v         final" in ran
    assert (work / "results" / "auv_sp" / "results.csv").is_file()
    assert (cache / "orchestrate" / "ssp" / "auv_sp_native.ssp").is_file()
    # the stepping kernel and the CSV formatter, compiled from the sources the wheel carries
    assert sorted(p.name.split("-")[0] for p in (cache / "orchestrate" / "kernel").iterdir()) == \
        ["csv_format", "step_loop"]
    # nothing written where the package is installed, nor in the checkout
    assert snapshot(site) == installed
    assert snapshot(REPOSITORY / "build") == checkout_build
    assert sorted(p.name for p in work.iterdir()) == ["results"]

    # the README's other commands and its Python example, each from an empty folder
    listed = run([orchestrate, "list"], cwd=empty_folder(tmp_path, "list"), env=environment).stdout
    assert "\n  auv_sp_native " in listed and "monte_carlo" in listed
    native = empty_folder(tmp_path, "native")
    ran = run([orchestrate, "run", "auv_sp_native", "--algorithm", "jacobi", "--format", "parquet", "--output",
               "results/native", "--stop-time", "2"], cwd=native, env=environment).stdout
    assert "status      ok" in ran and (native / "results" / "native" / "results.parquet").is_file()
    example = empty_folder(tmp_path, "example")
    printed = run([python, "-c", readme_python_example()], cwd=example, env=environment).stdout
    assert printed.splitlines()[0] == "ok 120.0" and (example / "e_h.png").is_file()


def empty_folder(tmp_path, name):
    folder = tmp_path / name
    folder.mkdir()
    return folder


def readme_python_example():
    """The README's Python example, as the README shows it."""
    text = (REPOSITORY / "README.md").read_text(encoding="utf-8")
    return text.split("## From Python", 1)[1].split("```python\n", 1)[1].split("```", 1)[0]
