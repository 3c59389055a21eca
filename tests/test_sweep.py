"""orchestrate sweep (docs/sweeps.md): a small study on an embedded LocalCluster and on a cluster
started here (`dask scheduler` + `dask worker` on 127.0.0.1) gives the same rows; a run the
controller refuses is a failed row; an interrupted sweep resumes with the missing runs only;
a study that does not fit the system is refused before any run."""

import contextlib
import math
import os
import shutil
import signal
import socket
import subprocess
import sys
import zipfile

import pytest

pytest.importorskip("dask.distributed", reason="orchestrate sweep needs the 'sweep' extra")
pq = pytest.importorskip("pyarrow.parquet")

from orchestrate.master import instances  # noqa: E402
from orchestrate.sweep import runner as sweep  # noqa: E402
from orchestrate.errors import OrchestrateError  # noqa: E402

#: 4 values of k1 (the last refused by the controller: gains must be > 0) by 2 noise seeds.
SMALL_STUDY = """
description = "test: k1 by noise seed, one k1 the controller refuses"
stop_time = 6.0
step_size = 0.01
transient = 3.0
metrics = ["rms_e_v", "max_e_h", "converged"]

[sampling]
method = "grid"

[parameters]
"controller.k1" = { values = [0.05, 0.075, 0.1, -1.0], unit = "rad/m" }
"plant.noise_seed" = { values = [1, 2] }
"""
RUNS, REFUSED_K1 = 8, -1.0


@pytest.fixture(scope="module")
def sp_ssp(tmp_path_factory, request):
    """The SP system with the native FMUs (10x faster), else the Python ones."""
    from auv_cosim.systems import write_auv_ssp
    folder = tmp_path_factory.mktemp("sweep_ssp")
    try:
        from auv_cosim.native_build import build_native_fmu
        fmus = {name: build_native_fmu(name, 2, folder) for name in ("AuvPlant", "SpController")}
    except OrchestrateError:
        project_fmus = request.getfixturevalue("project_fmus")
        fmus = {name: project_fmus[name] for name in ("AuvPlant", "SpController")}
    return write_auv_ssp("auv_sp", fmus, folder / "auv_sp.ssp")


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    path = tmp_path_factory.mktemp("study") / "small.toml"
    path.write_text(SMALL_STUDY, encoding="utf-8")
    return path


def free_port():
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@contextlib.contextmanager
def dask_cluster(folder, worker_folder=None, worker_tmpdir=None):
    """The address of a cluster started as the user would: a `dask scheduler` and a
    `dask worker` of two single-threaded processes, on 127.0.0.1 (the worker in
    ``worker_folder`` with TMPDIR ``worker_tmpdir`` if given); stopped on leaving."""
    from dask.distributed import Client
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    dask = [sys.executable, "-m", "dask"]
    worker_env = dict(os.environ, **({"TMPDIR": str(worker_tmpdir)} if worker_tmpdir else {}))
    commands = [(dask + ["scheduler", "--host", "127.0.0.1", "--port", str(port),
                         "--dashboard-address", "127.0.0.1:0"], folder, os.environ),
                (dask + ["worker", address, "--host", "127.0.0.1", "--nworkers", "2", "--nthreads", "1",
                         "--no-dashboard", "--local-directory", str(worker_folder or folder)],
                 worker_folder or folder, worker_env)]
    processes = []
    try:
        for command, cwd, env in commands:
            log = open(folder / f"{command[3]}.log", "w")
            processes.append(subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, cwd=cwd,
                                              env=env, start_new_session=True))
        with Client(address, timeout=60) as client:
            client.wait_for_workers(2, timeout=60)
        yield address
    finally:
        for process in reversed(processes):  # workers first, then the scheduler
            os.killpg(process.pid, signal.SIGTERM)
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(process.pid, signal.SIGKILL)
                process.wait()


@pytest.fixture(scope="module")
def scheduler(tmp_path_factory):
    with dask_cluster(tmp_path_factory.mktemp("dask")) as address:
        yield address


def rows(results):
    return pq.read_table(results).to_pylist()


def without_wall_time(table):
    return [{k: v for k, v in row.items() if k not in ("wall_time_s", "simulate_s")} for row in table]


def test_local_cluster_and_a_separate_scheduler_give_the_same_rows(sp_ssp, study, scheduler, tmp_path):
    local = sweep.run_sweep(sp_ssp, study, workers=2, output=tmp_path / "local")
    remote = sweep.run_sweep(sp_ssp, study, scheduler=scheduler, output=tmp_path / "remote")
    local_rows = rows(local)
    assert len(local_rows) == RUNS
    assert without_wall_time(local_rows) == without_wall_time(rows(remote))
    assert [row["run_index"] for row in local_rows] == list(range(RUNS))
    for row in local_rows:
        if row["controller.k1"] == REFUSED_K1:
            assert row["status"] == "failed" and "k1" in row["error"] and row["rms_e_v"] is None
        else:
            assert row["status"] == "ok" and row["error"] is None
            assert row["time_reached"] == 6.0 and row["rms_e_v"] > 0
            assert 0 < row["simulate_s"] < row["wall_time_s"]
    # the noise seed changes the run: every ok row is its own
    assert len({row["max_e_h"] for row in local_rows if row["status"] == "ok"}) == 6
    assert not list((tmp_path / "local" / "parts").iterdir())
    figures = {path.name for path in (tmp_path / "local").glob("*.png")}
    assert figures == {"histograms.png", "heatmap_rms_e_v.png", "heatmap_max_e_h.png",
                       "heatmap_converged.png"}


def test_workers_that_cannot_reach_the_ssp_get_it_through_the_cluster(sp_ssp, study, tmp_path, monkeypatch):
    """`dask worker` processes with their own working folder and TMPDIR, and the client's
    copy of the SSP moved away once the sweep has read it (before any run is submitted):
    every run is done all the same, from the copy the cluster carried, extracted once per
    worker process under the worker's TMPDIR; the rows are those of a local sweep."""
    client_copy = tmp_path / "client" / "auv_sp.ssp"
    client_copy.parent.mkdir()
    shutil.copy(sp_ssp, client_copy)
    away = tmp_path / "elsewhere" / "auv_sp.ssp"
    away.parent.mkdir()
    read_archive = sweep.Archive.of.__func__

    def read_then_move_away(cls, ssp):
        archive = read_archive(cls, ssp)
        os.replace(client_copy, away)
        return archive
    monkeypatch.setattr(sweep.Archive, "of", classmethod(read_then_move_away))
    worker_folder, worker_tmpdir = tmp_path / "worker", tmp_path / "worker_tmp"
    worker_folder.mkdir()
    worker_tmpdir.mkdir()
    write_part, copies = sweep.write_part, set()

    def write_part_seeing_copies(*arguments):  # while the sweep runs: its copies go when it ends
        copies.update(path.name for path in worker_tmpdir.glob("orchestrate-sweep-*"))
        write_part(*arguments)
    monkeypatch.setattr(sweep, "write_part", write_part_seeing_copies)
    with dask_cluster(tmp_path, worker_folder, worker_tmpdir) as address:
        remote = rows(sweep.run_sweep(client_copy, study, scheduler=address, output=tmp_path / "remote"))
        left = list(worker_tmpdir.glob("orchestrate-sweep-*"))
    assert not client_copy.exists() and away.exists()
    assert [row["status"] for row in remote].count("ok") == RUNS - 2, \
        [(row["run_index"], row["status"], row["error"]) for row in remote]
    assert 1 <= len(copies) <= 2 and left == []  # one per worker process that ran something, while it ran
    monkeypatch.undo()
    local = rows(sweep.run_sweep(sp_ssp, study, workers=1, output=tmp_path / "local"))
    assert without_wall_time(remote) == without_wall_time(local)


def test_a_worker_refuses_an_archive_that_does_not_match_its_hash(sp_ssp):
    archive = sweep.Archive.of(sp_ssp)
    damaged = sweep.Archive(archive.name, archive.digest, archive.data[:-1] + b"?")
    row = sweep.run_one(damaged, EXPERIMENT, {})
    assert row["status"] == "failed" and "does not match its SHA-256" in row["error"]


def test_an_ssd_folder_travels_as_an_archive_of_its_files(sp_ssp, tmp_path):
    folder = tmp_path / "system"
    with zipfile.ZipFile(sp_ssp) as archive:
        archive.extractall(folder)
    row = sweep.run_one(folder, EXPERIMENT, {"controller.k1": 0.075})
    assert row["status"] == "ok", row
    assert row == {**sweep.run_one(sp_ssp, EXPERIMENT, {"controller.k1": 0.075}),
                   "wall_time_s": row["wall_time_s"], "simulate_s": row["simulate_s"]}


def test_a_worker_extracts_an_archive_once_for_all_its_runs(sp_ssp, monkeypatch):
    """The second and later runs of one archive neither extract it nor its FMUs again."""
    archive = sweep.Archive.of(sp_ssp)
    first = sweep.run_one(archive, EXPERIMENT, {"plant.noise_seed": 1})
    extracted = []
    monkeypatch.setattr(sweep, "extract_archive", lambda *a, **k: extracted.append(a))
    monkeypatch.setattr(instances, "extract_archive", lambda *a, **k: extracted.append(a))
    again = sweep.run_one(archive, EXPERIMENT, {"plant.noise_seed": 1})
    assert first["status"] == again["status"] == "ok" and not extracted
    assert {k: v for k, v in again.items() if k not in ("wall_time_s", "simulate_s")} == \
        {k: v for k, v in first.items() if k not in ("wall_time_s", "simulate_s")}


class Interrupted(Exception):
    pass


def test_resume_after_an_interrupted_sweep_runs_only_the_missing_runs(sp_ssp, study, scheduler,
                                                                      tmp_path, monkeypatch):
    output = tmp_path / "sweep"
    write_part = sweep.write_part
    written = []

    def interrupt_after_three(*arguments):
        write_part(*arguments)
        written.append(arguments[2]["run_id"])
        if len(written) == 3:
            raise Interrupted()

    monkeypatch.setattr(sweep, "write_part", interrupt_after_three)
    with pytest.raises(Interrupted):
        sweep.run_sweep(sp_ssp, study, scheduler=scheduler, output=output)
    monkeypatch.setattr(sweep, "write_part", write_part)
    # what finished is on disk as parts; no runs.parquet yet (the sweep never got there)
    interrupted = sweep.read_rows(output)
    assert len(interrupted) == 3 and not (output / "runs.parquet").exists()

    with pytest.raises(OrchestrateError, match="already holds a sweep"):
        sweep.run_sweep(sp_ssp, study, scheduler=scheduler, output=output)
    two_more = rows(sweep.run_sweep(sp_ssp, study, scheduler=scheduler, output=output,
                                    resume=True, max_runs=2))
    assert len(two_more) == 5
    complete = rows(sweep.run_sweep(sp_ssp, study, scheduler=scheduler, output=output, resume=True))
    assert [row["run_index"] for row in complete] == list(range(RUNS))
    # the runs that had finished were not run again: their rows, wall times included, are kept
    by_id = {row["run_id"]: row for row in complete}
    assert all(by_id[row["run_id"]] == row for row in interrupted + two_more)


def test_resume_refuses_another_study(sp_ssp, study, scheduler, tmp_path):
    output = tmp_path / "sweep"
    sweep.run_sweep(sp_ssp, study, scheduler=scheduler, output=output, max_runs=1)
    other = tmp_path / "other.toml"
    other.write_text(SMALL_STUDY.replace("stop_time = 6.0", "stop_time = 5.0"), encoding="utf-8")
    with pytest.raises(OrchestrateError, match="another study"):
        sweep.run_sweep(sp_ssp, other, scheduler=scheduler, output=output, resume=True)


@pytest.mark.parametrize("entry, message", [
    ('"controller.k1" = { values = [0.05], unit = "m" }', "does not convert"),
    ('"controller.k1" = { values = [0.05] }', "give the unit"),
    ('"controller.k1" = { values = [0.05], unit = "furlong" }', "furlong"),
    ('"controller.nope" = { values = [1.0] }', "has no variable 'nope'"),
    ('"plant.x" = { values = [1.0] }', "not a parameter"),
    ('"plant.noise_seed" = { range = [1, 5], points = 2 }', "needs a Real variable"),
    ('"plant.noise_seed" = { seeds_from = 1 }', "seeds_from gives each run its own seed"),
    ('"plant.m55" = { factor = [1.2, 0.8], points = 3 }', "low <= high"),
])
def test_a_study_that_does_not_fit_the_system_is_refused_before_any_run(sp_ssp, tmp_path, entry, message):
    path = tmp_path / "bad.toml"
    path.write_text(f"stop_time = 6.0\nstep_size = 0.01\ntransient = 3.0\n[parameters]\n{entry}\n",
                    encoding="utf-8")
    with pytest.raises(OrchestrateError, match=message):
        sweep.run_sweep(sp_ssp, path, workers=1, output=tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_random_and_latin_hypercube_runs_are_reproducible_and_in_range(sp_ssp, tmp_path):
    from orchestrate.master.plan import make_plan
    from orchestrate.ssp.reader import open_system
    from orchestrate.sweep.study import read_study, sample_runs, varied_parameters
    for method in ("random", "latin_hypercube"):
        path = tmp_path / f"{method}.toml"
        path.write_text(f"""stop_time = 6.0\nstep_size = 0.01\n[sampling]\nmethod = "{method}"
runs = 10\nseed = 7\n[parameters]\n"plant.noise_seed" = {{ seeds_from = 100 }}
"plant.m55" = {{ factor = [0.8, 1.2] }}\n"controller.k1" = {{ range = [0.05, 0.1], unit = "rad/m" }}
""", encoding="utf-8")
        study = read_study(path)
        with open_system(sp_ssp) as system:
            varied = varied_parameters(study, system, make_plan(system, None, None, 6.0, 0.01))
        runs = list(sample_runs(study, varied))
        assert runs == list(sample_runs(study, varied))
        assert [run["plant.noise_seed"] for run in runs] == list(range(100, 110))
        assert all(0.8 * 80.0 <= run["plant.m55"] <= 1.2 * 80.0 for run in runs)
        assert all(0.05 <= run["controller.k1"] <= 0.1 for run in runs)
        if method == "latin_hypercube":  # one point in each tenth of every range
            assert sorted(int((run["controller.k1"] - 0.05) / 0.005) for run in runs) == list(range(10))


def test_the_command_line_sweeps_and_says_what_failed(sp_ssp, study, scheduler, tmp_path, capsys):
    from orchestrate.cli import main
    output = tmp_path / "cli"
    assert main(["sweep", str(sp_ssp), str(study), "--scheduler", scheduler, "--output", str(output)]) == 1
    printed = capsys.readouterr()
    assert f"runs        {RUNS}: 6 ok, 2 failed" in printed.out and "k1 = -1.0" in printed.out
    assert printed.err.strip() == (f"orchestrate: error: 2 of {RUNS} runs failed: their errors are in "
                                   f"{output / 'runs.parquet'}; --resume runs them again")
    kept = {row["run_id"]: row for row in rows(output / "runs.parquet") if row["status"] == "ok"}
    # the failed runs run again (and fail again: the gain is refused), the others are kept
    assert main(["sweep", str(sp_ssp), str(study), "--scheduler", scheduler, "--output", str(output),
                 "--resume"]) == 1
    assert f"{output}: 2 failed runs of {RUNS} with a row will run again" in capsys.readouterr().err
    again = rows(output / "runs.parquet")
    assert len(again) == RUNS and all(kept[row["run_id"]] == row for row in again if row["status"] == "ok")
    assert main(["sweep", str(sp_ssp), str(study), "--scheduler", scheduler, "--workers", "2"]) == 1
    assert "an existing cluster (--scheduler) has its own" in capsys.readouterr().err


SMALL_STUDY_YAML = """
description: "test: k1 by noise seed, one k1 the controller refuses"
stop_time: 6.0
step_size: 0.01
transient: 3.0
metrics: [rms_e_v, max_e_h, converged]
sampling:
  method: grid
parameters:
  controller.k1: {values: [0.05, 0.075, 0.1, -1.0], unit: rad/m}
  plant.noise_seed: {values: [1, 2]}
"""


@pytest.mark.parametrize("suffix", [".yaml", ".yml"])
def test_a_yaml_study_reads_as_the_same_toml_study(study, tmp_path, suffix):
    from orchestrate.sweep.study import read_study
    path = tmp_path / f"small{suffix}"
    path.write_text(SMALL_STUDY_YAML, encoding="utf-8")
    assert read_study(path) == read_study(study)


@pytest.mark.parametrize("text, message", [
    ("stop_time: [1, 2", "not a YAML study file"),
    ("- a list\n- not a mapping\n", "a study file holds keys and values"),
    ("stop_time: 6.0\nstep_size: 1e-2\nparameters:\n  plant.noise_seed: {values: [1]}\n",
     "step_size .s. is required, a number"),
])
def test_a_bad_yaml_study_is_refused_with_the_reason(tmp_path, text, message):
    from orchestrate.sweep.study import read_study
    path = tmp_path / "bad.yaml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(OrchestrateError, match=message):
        read_study(path)


EXPERIMENT = {"parameter_set": None, "stop_time": 2.0, "step_size": 0.01, "output_interval": None,
              "application": "auv", "metric_options": {"transient": 1.0, "settling_band": 0.1},
              "metrics": ["rms_e_v"]}


def test_a_run_that_leaves_the_laws_region_says_where_and_a_refused_gain_failed(sp_ssp):
    # k1 = 0.6 rad/m (8 x the paper's) pitches the vehicle past |cos theta| = 0.5 in 0.53 s
    left = sweep.run_one(str(sp_ssp), EXPERIMENT, {"controller.k1": 0.6})
    assert left["status"] == "left_region", left
    assert left["time_reached"] == pytest.approx(0.53, abs=1e-12)
    assert left["left_region_variable"] == "controller.theta"
    assert left["left_region_bound"] == "|cos theta| > min_cos_theta = 0.5"
    assert abs(math.cos(left["left_region_value"])) < 0.5
    assert "law's region" in left["error"] and "rms_e_v" not in left  # no metrics
    # with the bound relaxed the same gain meets the plant's kinematic singularity: diverged
    diverged = sweep.run_one(str(sp_ssp), EXPERIMENT, {"controller.k1": 0.6, "controller.min_cos_theta": 0.01})
    assert diverged["status"] == "diverged" and "plant_min_cos_theta" in diverged["error"], diverged
    assert "left_region_variable" not in diverged
    refused = sweep.run_one(str(sp_ssp), EXPERIMENT, {"controller.k1": REFUSED_K1})
    assert refused["status"] == "failed" and "k1" in refused["error"], refused
    assert sweep.run_one(str(sp_ssp), EXPERIMENT, {"controller.k1": 0.075})["status"] == "ok"
