"""The two layers: a generic FMI/SSP layer that knows nothing of the AUV, and the AUV
application on top. The arrows point one way, the package has no import cycle, and no
project module is imported inside a function (which would hide a cycle); the generic layer
runs a system with the application made unimportable."""

import ast
import subprocess
import sys
import textwrap

import pytest

from conftest import REPOSITORY, write_ssd

#: Top-level modules of each layer and the files that hold them.
GENERIC = {"orchestrate": REPOSITORY / "orchestrate"}
APPLICATION = {"auv_core": REPOSITORY / "fmu_src" / "auv_core",
               "auv_cosim": REPOSITORY / "fmu_src" / "auv_cosim",
               "auv_cosim.plant_fmu": REPOSITORY / "plant_fmu",
               "auv_cosim.controller_fmu": REPOSITORY / "controller_fmu",
               "auv_cosim.ssp": REPOSITORY / "ssp",
               "auv_cosim.c": REPOSITORY / "fmu_src" / "c"}
#: Modules the FMU scripts import by their bare name (pythonfmu puts them beside the script).
SCRIPT_MODULES = {"path_controller": "auv_cosim.controller_fmu.path_controller"}


def modules(layers):
    """{dotted module name: file} of every Python file of ``layers``."""
    found = {}
    for package, root in layers.items():
        if root.is_file():
            found[package] = root
            continue
        for path in sorted(root.rglob("*.py")):
            parts = path.relative_to(root).with_suffix("").parts
            name = ".".join((package, *parts[:-1])) if parts[-1] == "__init__" else ".".join((package, *parts))
            found[name] = path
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


BLOCK_THE_APPLICATION = textwrap.dedent("""
    import sys
    class Blocked:
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in ("auv_cosim", "auv_core"):
                raise ImportError(f"{name}: the application is removed for this test")
    sys.meta_path.insert(0, Blocked())
    from orchestrate.cli import main
    sys.exit(main(sys.argv[1:]))
""")


@pytest.mark.parametrize("loop", ["python", "compiled"])
def test_the_generic_layer_runs_a_system_without_the_application(tmp_path, toy_fmus, loop):
    """The design card's self-test: the AUV layer gone, a system of toy FMUs still runs
    (and the master says once that the application could not be loaded)."""
    folder = write_ssd(tmp_path / "system", toy_fmus,
                       {"ramp": ("Ramp", [("s", "output")]), "gain": ("Gain", [("u", "input"), ("y", "output")])},
                       [("ramp.s", "gain.u")], experiment=(0.0, 1.0, 0.1))
    completed = subprocess.run(
        [sys.executable, "-c", BLOCK_THE_APPLICATION, "run", str(folder), "--output", str(tmp_path / "out")],
        capture_output=True, text=True, timeout=120, cwd=tmp_path,
        env={**__import__("os").environ, "ORCHESTRATE_LOOP": loop})
    assert completed.returncode == 0, completed.stderr
    assert "status      ok" in completed.stdout
    assert completed.stderr.count("application 'auv'") == 1, completed.stderr
    header = (tmp_path / "out" / "results.csv").read_text().splitlines()[0]
    assert header == "time,ramp.s,gain.u,gain.y"
