"""The coupling schemes (orchestrate/master/schemes): each gives the results recorded in
scheme_reference.json bit for bit, with the Python and the compiled loop; the registry is
the one list the command line, the API and the docs show; a scheme refuses another's
options in one style; and a new scheme is one class plus one registry line."""

import json
import re

import numpy as np
import pytest

import orchestrate
import scheme_reference
from conftest import GAIN, REPOSITORY, parameter_bindings_xml, run_cli, write_ssd
from orchestrate import api
from orchestrate.errors import OrchestrateError
from orchestrate.master import SCHEMES, kernel
from orchestrate.master.plan import make_plan
from orchestrate.master.schemes import ITERATE_LOOPS, SCHEME_OPTIONS, chosen
from orchestrate.master.schemes.gauss_seidel import GaussSeidel
from orchestrate.results import read_results
from orchestrate.ssp.reader import open_system

ACCUMULATOR = [("u", "input", "m/s"), ("x", "output", "m")]
RAMP = [("s", "output", "m")]
REFERENCE = json.loads(scheme_reference.REFERENCE.read_text())


@pytest.fixture(scope="module")
def loop_system(toy_fmus, tmp_path_factory):
    return scheme_reference.loop_system(tmp_path_factory.mktemp("scheme_loop"), toy_fmus)


@pytest.fixture
def open_chain(tmp_path, toy_fmus):
    """ramp -> gain (feedthrough) -> accumulator: the stepping order changes the results."""
    bindings = parameter_bindings_xml(inline=[("chain", {"ramp.slope": 1.5, "gain.k": 3.0})])
    return write_ssd(tmp_path / "chain", toy_fmus,
                     {"ramp": ("Ramp", RAMP), "gain": ("Gain", GAIN), "acc": ("Accumulator", ACCUMULATOR)},
                     [("ramp.s", "gain.u"), ("gain.y", "acc.u")],
                     experiment=(0.0, 1.0, 0.1), system_bindings=bindings)


# ------------------------------------------------------------------------------ the reference
CASES = [(name, system, options, loop) for name, system, options, loops in scheme_reference.CASES
         for loop in loops]


@pytest.mark.parametrize("name, system, options, loop", CASES, ids=[f"{c[0]} / {c[3]}" for c in CASES])
def test_every_scheme_gives_the_recorded_results_bit_for_bit(name, system, options, loop, native_ssps,
                                                             loop_system):
    if loop == "compiled" and not kernel.available():
        pytest.skip(kernel.unavailable_reason())
    case = f"{name} / {loop}"
    ssp, common = {"auv": (native_ssps["auv_sp_native"], {"stop_time": scheme_reference.AUV_STOP_TIME}),
                   "loop": (loop_system, {})}[system]
    found = scheme_reference.case_record(ssp, {**common, **options}, loop)
    assert scheme_reference.differences({case: REFERENCE[case]}, {case: found}) == []


def test_the_reference_has_a_run_of_every_scheme_of_the_registry():
    """A scheme added without a reference run would go unwatched by the test above."""
    ran = {chosen(options["algorithm"], {k: v for k, v in options.items() if k in SCHEME_OPTIONS}).name
           for _, _, options, _ in scheme_reference.CASES}
    assert ran == {s.name for s in SCHEMES}
    assert set(REFERENCE) == {f"{c[0]} / {c[3]}" for c in CASES}


# ------------------------------------------------------------------------------ the registry
def test_iterate_loops_with_the_default_scheme_is_the_iterate_loops_scheme(loop_system):
    with open_system(loop_system) as system:
        flagged = make_plan(system, iterate_loops=True)
        named_plan = make_plan(system, algorithm="iterate-loops")
    assert flagged.scheme is named_plan.scheme is ITERATE_LOOPS
    assert flagged.iterate_loops and named_plan.iterate_loops
    assert api.run(loop_system, iterate_loops=True).result.data.tobytes() == \
        api.run(loop_system, algorithm="iterate-loops").result.data.tobytes()


@pytest.mark.parametrize("algorithm, options, message", [
    ("jacobi", dict(order=["g1", "g2", "acc"]), "--order does not go with --algorithm jacobi: it is an option of gauss-seidel"),
    ("default", dict(order=["g1", "g2", "acc"]), "--order does not go with --algorithm default: it is an option of gauss-seidel"),
    ("default", dict(tolerance=1e-4), "--tolerance does not go with --algorithm default: it is an option of adaptive"),
    ("gauss-seidel", dict(max_step=1.0), "--max-step does not go with --algorithm gauss-seidel: it is an option of adaptive"),
    ("adaptive", dict(output_interval=0.2), "--output-interval does not go with --algorithm adaptive: a row is written "
                                            "at every accepted step"),
])
def test_an_option_of_another_scheme_is_refused_naming_the_schemes_it_goes_with(loop_system, algorithm, options,
                                                                               message):
    with open_system(loop_system) as system, pytest.raises(OrchestrateError) as error:
        make_plan(system, algorithm=algorithm, **options)
    assert str(error.value) == message


def test_an_unknown_scheme_is_refused_listing_every_scheme(loop_system):
    with open_system(loop_system) as system, pytest.raises(OrchestrateError) as error:
        make_plan(system, algorithm="newton")
    assert str(error.value) == f"unknown algorithm 'newton' (choose from {', '.join(s.name for s in SCHEMES)})"


def help_text(capsys):
    """``orchestrate run --help`` on one line (argparse wraps it where it likes)."""
    with pytest.raises(SystemExit):
        run_cli(capsys, "run", "--help")
    return " ".join(capsys.readouterr().out.split())


def test_run_help_and_the_api_list_every_scheme_with_its_description(capsys):
    text = help_text(capsys)
    for scheme in SCHEMES:
        assert f"{scheme.name}: {scheme.description}" in text
    assert orchestrate.coupling_schemes() == {s.name: s.description for s in SCHEMES}


def test_the_scheme_table_of_the_command_line_docs_is_the_registry():
    document = (REPOSITORY / "docs" / "command-line.md").read_text(encoding="utf-8")
    table = document.split("| scheme | what it does |\n|---|---|\n", 1)[1].split("\n\n", 1)[0]
    rows = re.findall(r"^\| `([^`]+)` \| (.+?) \|$", table, flags=re.MULTILINE)
    assert rows == [(s.name, s.description) for s in SCHEMES]
    usage = re.search(r"\[--algorithm ([^\]]+)\]", document).group(1)
    assert usage.split("|") == [s.name for s in SCHEMES]


# ------------------------------------------------------------------------------ a new scheme
class ReversedGaussSeidel(GaussSeidel):
    """A toy scheme: Gauss-Seidel in the reverse of the order derived from the connections."""
    name = "reversed-gauss-seidel"
    description = "gauss-seidel with the FMUs stepping in the reverse of the derived order"
    options = GaussSeidel.options - {"order"}

    def plan(self, plan, options):
        super().plan(plan, options)
        plan.order.reverse()


@pytest.fixture
def reversed_gauss_seidel():
    """The toy scheme in the registry (the one line a new scheme adds), for one test."""
    scheme = ReversedGaussSeidel()
    SCHEMES.append(scheme)
    yield scheme
    SCHEMES.remove(scheme)


@pytest.mark.slow
def test_a_scheme_added_as_one_class_and_one_registry_line_is_offered_and_runs(
        reversed_gauss_seidel, open_chain, tmp_path, capsys):
    assert f"reversed-gauss-seidel: {reversed_gauss_seidel.description}" in help_text(capsys)
    assert "reversed-gauss-seidel" in orchestrate.coupling_schemes()
    # independent truth: Gauss-Seidel with the reversed order given explicitly
    given = api.run(open_chain, algorithm="gauss-seidel", order=["acc", "gain", "ramp"], loop="python")
    derived = api.run(open_chain, algorithm="gauss-seidel", loop="python")
    runs = {loop: api.run(open_chain, algorithm="reversed-gauss-seidel", loop=loop)
            for loop in (("python", "compiled") if kernel.available() else ("python",))}
    for run in runs.values():
        assert run.ok and run.plan.order == ["acc", "gain", "ramp"]
        assert np.array_equal(run.result.data, given.result.data)
    assert not np.array_equal(given.result.data, derived.result.data)
    code, _, _ = run_cli(capsys, "run", open_chain, "--algorithm", "reversed-gauss-seidel", "--no-plot",
                         "--output", tmp_path / "cli")
    assert code == 0
    columns, data = read_results(tmp_path / "cli" / "results.csv")
    assert columns == given.result.columns and np.array_equal(data, given.result.data)
    sidecar = json.loads((tmp_path / "cli" / "results.json").read_text())
    assert sidecar["algorithm"] == "reversed-gauss-seidel"
    with open_system(open_chain) as system, pytest.raises(OrchestrateError, match="--order does not go with"):
        make_plan(system, algorithm="reversed-gauss-seidel", order=["ramp", "gain", "acc"])
