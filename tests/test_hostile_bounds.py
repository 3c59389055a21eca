"""Work with bounds (docs/guarantees.md): a study is made one run at a time, with a limit on
its runs that the user can raise; planning is near-linear in the components and connections
(benchmarks/planning.py measures it; here, that the linear-time orderings give what the
rules say)."""

import json
import resource
from types import SimpleNamespace

import numpy as np
import pytest

from conftest import gain_system
from orchestrate.errors import OrchestrateError
from orchestrate.master.plan import cycle_through
from orchestrate.master.schemes.gauss_seidel import gauss_seidel_order

#: a 10^5 x 10^5 grid: planned all at once, it would take some 4.9 GB before anything ran
HUGE_GRID = """stop_time = 1.0
step_size = 0.5
[parameters]
"a.k" = { range = [1.0, 2.0], points = 100000 }
"a.b" = { range = [0.0, 1.0], points = 100000 }
"""


def peak_memory_mib():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


@pytest.fixture
def huge_study(gain_study):
    return gain_study("huge", HUGE_GRID)


def test_a_grid_of_ten_billion_runs_is_refused_before_anything_is_made(tmp_path, huge_study):
    from orchestrate.sweep.runner import run_sweep
    folder, study = huge_study
    before = peak_memory_mib()
    with pytest.raises(OrchestrateError, match=r"study 'huge' has 10000000000 runs, more than the limit of "
                                               r"100000 \(--run-limit N raises it\)"):
        run_sweep(folder, study, workers=1, output=tmp_path / "out")
    assert peak_memory_mib() - before < 100
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_past_a_raised_limit_the_runs_are_made_one_at_a_time(tmp_path, huge_study):
    import pyarrow.parquet as pq
    from orchestrate.sweep.runner import run_sweep
    folder, study = huge_study
    before = peak_memory_mib()
    output = tmp_path / "out"
    rows = pq.read_table(run_sweep(folder, study, workers=1, output=output, run_limit=10 ** 10,
                                   max_runs=3)).to_pylist()
    assert peak_memory_mib() - before < 300  # a list of the runs alone would take terabytes
    # the grid's first points, the last axis fastest
    assert [(row["run_index"], row["a.k"], row["a.b"]) for row in rows] == [
        (0, 1.0, 0.0), (1, 1.0, 1 / 99999), (2, 1.0, 2 / 99999)]
    assert all(row["status"] == "ok" for row in rows)
    assert json.loads((output / "sweep.json").read_text())["runs"] == 10 ** 10


def test_a_random_study_with_two_runs_alike_is_refused(tmp_path, toy_fmus):
    pytest.importorskip("pyarrow")
    from orchestrate.sweep.runner import run_sweep
    folder = gain_system(tmp_path / "gain", toy_fmus)
    study = tmp_path / "alike.toml"
    study.write_text('stop_time = 1.0\nstep_size = 0.5\n[sampling]\nmethod = "random"\nruns = 5\n'
                     '[parameters]\n"a.k" = { values = [1.0, 2.0] }\n')
    # the draws of seed 0 pick values [1.0, 2.0][int(2 u)]: the first repeat is the study's
    picks = [int(2 * u) for u in np.random.default_rng(0).random(5)]
    second = next(k for k in range(5) if picks[k] in picks[:k])
    first = picks.index(picks[second])
    with pytest.raises(OrchestrateError, match=f"runs {first} and {second} have the same parameters"):
        run_sweep(folder, study, workers=1, output=tmp_path / "out")
    assert not (tmp_path / "out").exists()


def links(*pairs):
    return [SimpleNamespace(source_component=a, target_component=b) for a, b in pairs]


@pytest.mark.parametrize("names, connections, order", [
    # a chain given backwards: each after the one that feeds it
    ("edcba", [("a", "b"), ("b", "c"), ("c", "d"), ("d", "e")], "abcde"),
    # a cycle a -> b -> c -> a, fed by d: broken at its first SSD element once d has gone
    ("abcd", [("a", "b"), ("b", "c"), ("c", "a"), ("d", "a")], "dabc"),
    # two ready at once: the first in SSD order; a self-loop does not wait for itself
    ("xyz", [("z", "y"), ("y", "y")], "xzy"),
    # a cycle with no way in: its first element starts it, then its order follows the links
    ("pqr", [("q", "p"), ("p", "r"), ("r", "q")], "prq"),
])
def test_the_gauss_seidel_order_follows_the_connections(names, connections, order):
    components = {name: None for name in names}
    assert "".join(gauss_seidel_order(components, links(*connections), None)) == order


def test_the_loop_reported_is_a_shortest_cycle_through_its_first_member():
    graph = {"a": ["b", "x"], "b": ["c"], "c": ["a"], "x": ["y"], "y": ["z"], "z": ["a"]}
    assert cycle_through(graph, ["a", "b", "c", "x", "y", "z"]) == ["a", "b", "c"]
    ring = {f"n{i}": [f"n{(i + 1) % 5000}"] for i in range(5000)}
    assert cycle_through(ring, list(ring)) == [f"n{i}" for i in range(5000)]
