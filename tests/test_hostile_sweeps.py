"""A sweep survives its workers: on real `dask scheduler` and `dask worker` processes, a
worker killed (SIGKILL, with its nanny) in the middle of a sweep loses no run (its runs go
to the other worker, which fetches the archive from the scheduler, and their rows count the
loss and equal a run made here); all workers killed end the sweep in bounded time with an
error, and `--resume` on new workers completes it, every run once."""

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time

import pytest

pytest.importorskip("dask.distributed", reason="orchestrate sweep needs the 'sweep' extra")
pq = pytest.importorskip("pyarrow.parquet")

from conftest import run_cli  # noqa: E402
from orchestrate.sweep import runner  # noqa: E402

#: every test here starts real dask clusters and kills their processes
pytestmark = pytest.mark.slow

#: Eight runs of some tenths of a second each (native FMUs, 600 s simulated): long enough to
#: kill a worker in one (60 s, a tenth of that, left a worker killed mid-sweep often between
#: two runs, losing none).
STUDY = """
description = "test: eight noise seeds, long enough runs to lose a worker in"
stop_time = 600.0
step_size = 0.01
transient = 30.0
metrics = ["rms_e_v", "max_e_h"]

[parameters]
"plant.noise_seed" = { values = [1, 2, 3, 4, 5, 6, 7, 8] }
"""
RUNS = 8


@pytest.fixture(scope="module")
def native_sp(tmp_path_factory):
    native_build = pytest.importorskip("auv_cosim.native_build")
    from auv_cosim.systems import write_auv_ssp
    from orchestrate.errors import OrchestrateError
    folder = tmp_path_factory.mktemp("native_sp")
    try:
        fmus = {name: native_build.build_native_fmu(name, 2, folder) for name in ("AuvPlant", "SpController")}
    except OrchestrateError as error:
        pytest.skip(f"no native FMUs: {error}")
    study = folder / "seeds.toml"
    study.write_text(STUDY, encoding="utf-8")
    return write_auv_ssp("auv_sp", fmus, folder / "auv_sp.ssp"), study


class Cluster:
    """A `dask scheduler` and `dask worker` processes (one single-threaded worker each, in a
    process group of its own with its nanny, so the test can kill one), on 127.0.0.1."""

    def __init__(self, folder):
        self.folder, self.workers = folder, []
        with socket.socket() as probe:
            probe.bind(("127.0.0.1", 0))
            self.address = f"tcp://127.0.0.1:{probe.getsockname()[1]}"
        self.scheduler = self.start("scheduler", "--host", "127.0.0.1", "--port", self.address.rsplit(":", 1)[1],
                                    "--dashboard-address", "127.0.0.1:0")

    def start(self, *arguments):
        log = open(self.folder / f"{arguments[0]}-{len(self.workers)}.log", "w")
        return subprocess.Popen([sys.executable, "-m", "dask", *arguments], stdout=log, stderr=subprocess.STDOUT,
                                cwd=self.folder, start_new_session=True)

    def add_workers(self, count):
        from dask.distributed import Client
        for _ in range(count):
            self.workers.append(self.start("worker", self.address, "--host", "127.0.0.1", "--nworkers", "1",
                                           "--nthreads", "1", "--no-dashboard",
                                           "--local-directory", str(self.folder)))
        with Client(self.address, timeout=60) as client:
            client.wait_for_workers(len([w for w in self.workers if w.poll() is None]), timeout=60)

    def busy(self, index, window=0.1):
        """Whether worker ``index`` is running a run: its process group spent at least a third
        of ``window`` on a core (a run computes; a worker between two runs only waits)."""
        def spent():
            ticks = 0
            for entry in os.listdir("/proc"):
                try:
                    with open(f"/proc/{entry}/stat") as stat:
                        fields = stat.read().rsplit(")", 1)[1].split()
                except (OSError, IndexError):
                    continue
                if int(fields[2]) == self.workers[index].pid:  # its process group
                    ticks += int(fields[11]) + int(fields[12])  # utime, stime
            return ticks / os.sysconf("SC_CLK_TCK")
        before = spent()
        time.sleep(window)
        return spent() - before >= window / 3

    @staticmethod
    def kill(process):
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGKILL)
        process.wait(timeout=30)

    def close(self):
        for process in [*self.workers, self.scheduler]:
            if process.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(process.pid, signal.SIGTERM)
                try:
                    process.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    self.kill(process)


@contextlib.contextmanager
def cluster(folder, workers):
    started = Cluster(folder)
    try:
        started.add_workers(workers)
        yield started
    finally:
        started.close()


def kill_after_first_row(output, processes, deadline=120, busy=None):
    """A thread that kills ``processes`` (SIGKILL to each group) as soon as the sweep in
    ``output`` has written its first row, while the other runs are running; with ``busy``
    (a callable), once it also says true: a worker killed between two runs (its last one done,
    the next not yet given) loses none."""
    def watch():
        ends = time.monotonic() + deadline
        while time.monotonic() < ends and not any((output / "parts").glob("*.parquet")):
            time.sleep(0.02)
        while busy is not None and time.monotonic() < ends and not busy():
            time.sleep(0.02)
        for process in processes:
            Cluster.kill(process)
    thread = threading.Thread(target=watch, daemon=True)
    thread.start()
    return thread


def rows(results):
    return pq.read_table(results).to_pylist()


def test_a_worker_killed_mid_sweep_loses_no_run(native_sp, tmp_path):
    ssp, study = native_sp
    output = tmp_path / "sweep"
    with cluster(tmp_path, 2) as started:
        killer = kill_after_first_row(output, started.workers[:1], busy=lambda: started.busy(0))
        table = rows(runner.run_sweep(ssp, study, scheduler=started.address, output=output))
        killer.join()
        assert started.workers[0].poll() is not None and started.workers[1].poll() is None
    assert sorted(row["run_index"] for row in table) == list(range(RUNS))
    assert [row["status"] for row in table] == ["ok"] * RUNS, [row["error"] for row in table]
    retried = [row for row in table if row["worker_losses"]]
    assert retried, "the killed worker was running none of the runs"
    # a run that lost its worker and ran on the other one gives the row a run here gives
    experiment = json.loads((output / "sweep.json").read_text())["experiment"]
    for row in retried:
        here = runner.run_one(ssp, experiment, {"plant.noise_seed": row["plant.noise_seed"]})
        assert (here["rms_e_v"], here["max_e_h"]) == (row["rms_e_v"], row["max_e_h"])


def test_all_workers_killed_end_the_sweep_and_resume_completes_it(capsys, native_sp, tmp_path):
    ssp, study = native_sp
    output = tmp_path / "sweep"
    with cluster(tmp_path, 2) as started:
        killer = kill_after_first_row(output, started.workers)
        began = time.monotonic()
        code, _, err = run_cli(capsys, "sweep", ssp, study, "--scheduler", started.address, "--output", output,
                               "--worker-wait", "3")
        killer.join()
        assert time.monotonic() - began < 90
        assert code == 1 and "the dask cluster has had no worker for 3 s" in err and "--resume" in err, err
        kept = runner.read_rows(output)
        assert 1 <= len(kept) < RUNS and all(row["status"] == "ok" for row in kept)
        started.add_workers(1)  # a new worker: it has never seen the archive
        code, out, err = run_cli(capsys, "sweep", ssp, study, "--scheduler", started.address, "--output", output,
                                 "--resume")
        assert code == 0, err
    table = rows(output / "runs.parquet")
    assert sorted(row["run_index"] for row in table) == list(range(RUNS))
    assert all(row["status"] == "ok" for row in table)
    by_id = {row["run_id"]: row for row in table}
    assert all(by_id[row["run_id"]] == row for row in kept)  # the runs that had finished were not run again


@pytest.mark.parametrize("signal_number", [None, signal.SIGINT, signal.SIGTERM], ids=["end", "SIGINT", "SIGTERM"])
def test_a_sweep_leaves_no_scratch_folder_however_it_ends(native_sp, tmp_path, signal_number):
    """The workers' copies of the archive (orchestrate-sweep-*, with the FMUs extracted)
    go when the sweep ends, a signal to it included, not when the next orchestrate
    process happens to look."""
    ssp, study = native_sp
    private, output = tmp_path / "tmp", tmp_path / "sweep"
    private.mkdir()
    sweep = subprocess.Popen([sys.executable, "-m", "orchestrate", "sweep", str(ssp), str(study), "--workers", "1",
                              "--output", str(output)], env=dict(os.environ, TMPDIR=str(private)),
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        if signal_number is not None:
            ends = time.monotonic() + 120
            while time.monotonic() < ends and not any((output / "parts").glob("*.parquet")):
                time.sleep(0.05)
            sweep.send_signal(signal_number)
        _, err = sweep.communicate(timeout=240)
    finally:
        if sweep.poll() is None:
            sweep.kill()
            sweep.wait()
    assert sweep.returncode == {None: 0, signal.SIGINT: 130, signal.SIGTERM: 143}[signal_number], err
    assert [p.name for p in private.iterdir() if p.name.startswith("orchestrate-")] == []
