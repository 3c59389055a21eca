"""The two layers: a generic FMI/SSP layer that knows nothing of the AUV, and the AUV
application on top. Every package the distribution installs belongs to one of them, and every
Python file of the repository to an installed package or to the tools that may use both (the
tests, the benchmarks, the docs' generator); the arrows point one way, the package has no import cycle, and no
project module is imported inside a function (which would hide a cycle); every command of the
generic layer works with the application made unimportable."""

import ast
import json
import os
import socket
import subprocess
import sys
import textwrap
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10: tomli, which pytest itself needs there
    import tomli as tomllib

import pytest

from conftest import REPOSITORY, write_ssd
from orchestrate.cli import COMMANDS

SETUPTOOLS = tomllib.loads((REPOSITORY / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["setuptools"]
#: The layer of each top-level package the distribution installs: a new one goes here.
LAYER_OF = {"orchestrate": "generic", "auv_core": "application", "auv_cosim": "application"}
#: Folders of the repository whose Python files are not installed (tests, benchmarks, the
#: script of generated docs): they may import both layers.
TOOLS = ("tests", "benchmarks", "docs")


def package_folder(package):
    """The folder of an installed package, from pyproject's package-dir (as setuptools reads it)."""
    mapping, parts = SETUPTOOLS.get("package-dir", {}), package.split(".")
    for length in range(len(parts), 0, -1):
        prefix = ".".join(parts[:length])
        if prefix in mapping:
            return REPOSITORY / mapping[prefix] / Path(*parts[length:])
    return REPOSITORY / mapping.get("", ".") / Path(*parts)


#: {installed package: its folder}, every package of pyproject's list.
PACKAGES = {package: package_folder(package) for package in SETUPTOOLS["packages"]}
GENERIC = {p: folder for p, folder in PACKAGES.items() if LAYER_OF.get(p.split(".")[0]) == "generic"}
APPLICATION = {p: folder for p, folder in PACKAGES.items() if LAYER_OF.get(p.split(".")[0]) == "application"}
#: Modules the FMU scripts import by their bare name (pythonfmu puts them beside the script).
SCRIPT_MODULES = {"path_controller": "auv_cosim.controller_fmu.path_controller"}


def test_every_installed_package_belongs_to_a_layer():
    unplaced = [p for p in [*SETUPTOOLS["packages"], *SETUPTOOLS.get("py-modules", ())]
                if p.split(".")[0] not in LAYER_OF]
    assert not unplaced, f"installed, in no layer (add them to LAYER_OF): {unplaced}"


def tracked_python_files():
    listed = subprocess.run(["git", "-C", str(REPOSITORY), "ls-files", "-z", "--cached", "--others",
                             "--exclude-standard", "*.py"], capture_output=True, check=True).stdout
    return [REPOSITORY / name for name in filter(None, listed.decode().split("\0"))]


def test_every_python_file_of_the_repository_is_in_an_installed_package_or_a_tool_folder():
    """A module outside the packages would be importable only from a checkout (and its layer
    unchecked); a new top-level folder of Python files belongs to a package or to the tools."""
    folders = {folder for folder in PACKAGES.values()}
    stray = [path.relative_to(REPOSITORY).as_posix() for path in tracked_python_files()
             if path.parent not in folders and path.relative_to(REPOSITORY).parts[0] not in TOOLS]
    assert not stray, f"in no installed package and no tool folder {TOOLS}: {stray}"


def modules(layers):
    """{dotted module name: file} of every Python file of ``layers`` ({package: folder})."""
    found = {}
    for package, root in layers.items():
        for path in sorted(root.glob("*.py")):
            found[package if path.stem == "__init__" else f"{package}.{path.stem}"] = path
    return found


ALL_MODULES = modules({**GENERIC, **APPLICATION})


def imports(name, path):
    """[(imported module, line, inside a function)] of one module, relative imports resolved
    (``from . import x`` counts as importing the submodule x when there is one)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = []

    def visit(node, in_function):
        for child in ast.iter_child_nodes(node):
            nested = in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
            if isinstance(child, ast.Import):
                found.extend((alias.name, child.lineno, in_function) for alias in child.names)
            elif isinstance(child, ast.ImportFrom):
                base = child.module or ""
                if child.level:
                    anchor = package.split(".")
                    anchor = anchor[:len(anchor) - child.level + 1]
                    base = ".".join(anchor + ([child.module] if child.module else []))
                submodules = [f"{base}.{alias.name}" for alias in child.names
                              if f"{base}.{alias.name}" in ALL_MODULES]
                if len(submodules) < len(child.names):  # names defined in the module itself
                    found.append((base, child.lineno, in_function))
                found.extend((module, child.lineno, in_function) for module in submodules)
            visit(child, nested)
    visit(tree, False)
    return [(SCRIPT_MODULES.get(module, module), line, inner) for module, line, inner in found]


def project_module(imported):
    """The project module ``imported`` is (itself or its nearest package), or None."""
    while imported and imported not in ALL_MODULES:
        imported = imported.rpartition(".")[0]
    return imported or None


def belongs(module, layers):
    return any(module == top or module.startswith(top + ".") for top in layers)


def test_the_generic_layer_imports_nothing_of_the_application():
    offending = [f"{name} line {line}: imports {imported}"
                 for name, path in modules(GENERIC).items()
                 for imported, line, _ in imports(name, path)
                 if belongs(imported, APPLICATION) or imported in SCRIPT_MODULES.values()]
    assert not offending, "\n".join(offending)


def test_the_glue_python_fmus_carry_imports_only_itself_the_standard_library_and_pythonfmu():
    """An FMU carries orchestrate.python_fmu alone (orchestrate.fmi.pythonfmu_build): in a
    host without orchestrate, anything else it imported would be missing."""
    glue = "orchestrate.python_fmu"
    offending = [f"{name} line {line}: imports {imported}"
                 for name, path in ALL_MODULES.items() if belongs(name, [glue])
                 for imported, line, _ in imports(name, path)
                 if not belongs(imported, [glue]) and imported.split(".")[0] not in sys.stdlib_module_names
                 and imported.split(".")[0] != "pythonfmu"]
    assert not offending, "\n".join(offending)


def test_no_project_module_is_imported_inside_a_function():
    offending = [f"{name} line {line}: imports {imported} inside a function"
                 for name, path in ALL_MODULES.items()
                 for imported, line, inner in imports(name, path)
                 if inner and project_module(imported) is not None]
    assert not offending, "\n".join(offending)


def ancestors(module):
    parts = module.split(".")
    return [".".join(parts[:i]) for i in range(1, len(parts))]


def test_the_package_has_no_import_cycle():
    """Importing a.b.c runs a/__init__ and a/b/__init__ first: an edge to each of those
    packages too, but those the importer is inside (already being imported)."""
    graph = {}
    for name, path in ALL_MODULES.items():
        own = set(ancestors(name)) | {name}
        edges = set()
        for imported, _, _ in imports(name, path):
            module = project_module(imported)
            if module is not None:
                edges |= {m for m in [*ancestors(module), module] if m in ALL_MODULES} - own
        graph[name] = edges
    cycles = []
    state = {}

    def walk(node, path):
        state[node] = "open"
        for successor in sorted(graph.get(node, ())):
            if state.get(successor) == "open":
                cycles.append(" -> ".join(path[path.index(successor):] + [successor]))
            elif successor not in state:
                walk(successor, path + [successor])
        state[node] = "done"

    for node in sorted(graph):
        if node not in state:
            walk(node, [node])
    assert not cycles, "\n".join(cycles)


def test_the_tests_never_import_the_benchmarks():
    benchmark_modules = {path.stem for path in (REPOSITORY / "benchmarks").glob("*.py")}
    offending = []
    for path in sorted((REPOSITORY / "tests").rglob("*.py")):
        for imported, line, _ in imports(path.stem, path):
            if imported.split(".")[0] in benchmark_modules:
                offending.append(f"{path.relative_to(REPOSITORY)} line {line}: imports {imported}")
    assert not offending, "\n".join(offending)


#: Runs ``orchestrate`` once per argument list of argv[1] (JSON), in one process whose imports
#: of the application fail; exits with the first non-zero code.
BLOCK_THE_APPLICATION = textwrap.dedent("""
    import json, sys
    class Blocked:
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in ("auv_cosim", "auv_core"):
                raise ImportError(f"{name}: the application is removed for this test")
    sys.meta_path.insert(0, Blocked())
    from orchestrate.cli import main
    for arguments in json.loads(sys.argv[1]):
        if arguments[0] == "&":  # in the background (a server), once it answers
            import threading, time
            from orchestrate.master.isolation import remote
            threading.Thread(target=main, args=(arguments[2:],), daemon=True).start()
            for _ in range(300):
                try:
                    remote.served_description("probe", remote.Remote(arguments[1]))
                    break
                except Exception:
                    time.sleep(0.1)
            continue
        try:
            code = main(arguments)
        except SystemExit as exit:  # --help
            code = exit.code
        if code:
            sys.exit(code)
""")


def without_the_application(commands, folder, **environment):
    """``orchestrate`` run on each of ``commands`` (argument lists) in ``folder``, in one
    process where the application cannot be imported."""
    return subprocess.run([sys.executable, "-c", BLOCK_THE_APPLICATION, json.dumps(commands)],
                          capture_output=True, text=True, timeout=300, cwd=folder,
                          env={**os.environ, **environment})


def test_every_command_shows_its_help_without_the_application(tmp_path):
    completed = without_the_application([["--help"], *([command, "--help"] for command in COMMANDS)], tmp_path)
    assert completed.returncode == 0, completed.stderr
    for command in COMMANDS:
        assert f"usage: orchestrate {command}" in completed.stdout, command


@pytest.fixture
def toy_system(tmp_path, toy_fmus):
    """An SSD folder of the toy Ramp feeding the toy Gain, one second in steps of 0.1 s."""
    return write_ssd(tmp_path / "system", toy_fmus,
                     {"ramp": ("Ramp", [("s", "output")]), "gain": ("Gain", [("u", "input"), ("y", "output")])},
                     [("ramp.s", "gain.u")], experiment=(0.0, 1.0, 0.1))


@pytest.mark.parametrize("loop", ["python", "compiled"])
def test_the_generic_layer_runs_a_system_without_the_application(tmp_path, toy_system, loop):
    """The design card's self-test: the AUV layer gone, a system of toy FMUs still runs
    (and the master says once that the application could not be loaded)."""
    completed = without_the_application([["run", str(toy_system), "--output", str(tmp_path / "out")]], tmp_path,
                                        ORCHESTRATE_LOOP=loop)
    assert completed.returncode == 0, completed.stderr
    assert "status      ok" in completed.stdout
    assert completed.stderr.count("application 'auv'") == 1, completed.stderr
    header = (tmp_path / "out" / "results.csv").read_text().splitlines()[0]
    assert header == "time,ramp.s,gain.y"  # gain.u is ramp.s's column


TOY_STUDY = """
description = "the toy gain at two values"
stop_time = 1.0
step_size = 0.1
metrics = []

[sampling]
method = "grid"

[parameters]
"gain.k" = { values = [1.0, 3.0] }
"""


def small_actions(tmp_path, toy_fmus, toy_system):
    """{command: the argument lists of a small real use of it}, on toy FMUs only."""
    results, ssp, study = tmp_path / "out" / "results.csv", tmp_path / "packed.ssp", tmp_path / "toy.toml"
    study.write_text(TOY_STUDY, encoding="utf-8")
    pack = ["pack", str(ssp), "--component", f"ramp={toy_fmus['Ramp']}", "--component", f"gain={toy_fmus['Gain']}",
            "--connect", "ramp.s=gain.u", "--stop-time", "1", "--step-size", "0.1"]
    built = tmp_path / "build"
    with socket.socket() as probe:  # a port free now, for the server
        probe.bind(("127.0.0.1", 0))
        address = f"127.0.0.1:{probe.getsockname()[1]}"
    return {
        "run": [["run", str(toy_system), "--output", str(results.parent)]],
        "info": [["info", str(toy_fmus["Gain"])], ["info", str(toy_system)]],
        "plot": [["run", str(toy_system), "--output", str(results.parent)],
                 ["plot", str(results), "gain.y", "--output", str(tmp_path / "gain.png")]],
        "build": [["--build-dir", str(built), "build"]],
        "check": [["check", str(toy_fmus["Gain"]), "--checks", "call-sequence"]],
        "pack": [pack, ["run", str(ssp), "--output", str(tmp_path / "packed")]],
        # a system in the build folder that no application ships is listed too
        "list": [[*pack[:1], str(built / "ssp" / "toy.ssp"), *pack[2:]], ["--build-dir", str(built), "list"]],
        "serve": [["&", address, "serve", str(toy_fmus["Gain"]), "--listen", address, "--once"],
                  ["run", str(toy_system), "--output", str(tmp_path / "served"), "--remote", f"gain={address}"]],
        "sweep": [["sweep", str(toy_system), str(study), "--workers", "1", "--output", str(tmp_path / "sweep")]],
    }


#: What each small action leaves that says it did its work.
LEFT_BEHIND = {"run": "out/results.csv", "info": None, "plot": "gain.png", "build": "build/kernel",
               "check": None, "pack": "packed/results.csv", "sweep": "sweep/runs.parquet", "list": None,
               "serve": "served/results.csv"}
#: What each prints that says it did its work.
PRINTED = {"run": "status      ok", "info": "Gain", "plot": "gain.png", "build": "build folder",
           "check": "call sequence", "pack": "packed.ssp", "sweep": "runs        2: 2 ok",
           "list": "toy.ssp", "serve": "serving master 127.0.0.1:"}


@pytest.mark.parametrize("command", list(COMMANDS))
def test_every_command_does_its_work_without_the_application(command, tmp_path, toy_fmus, toy_system):
    assert set(LEFT_BEHIND) == set(COMMANDS) == set(PRINTED)  # a new command gets a small action here
    completed = without_the_application(small_actions(tmp_path, toy_fmus, toy_system)[command], tmp_path)
    assert completed.returncode == 0, completed.stdout + completed.stderr
    assert PRINTED[command] in completed.stdout, completed.stdout
    if LEFT_BEHIND[command]:
        assert (tmp_path / LEFT_BEHIND[command]).exists(), LEFT_BEHIND[command]
