"""Two runs into one folder (docs/guarantees.md): the folder is claimed before it is looked
at, for run, sweep and --overwrite alike, so of two runs started together exactly one runs
and the other exits non-zero naming the folder and the process that holds it."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from conftest import GAIN, REPOSITORY, write_ssd
from orchestrate import folder_claims as claims
from orchestrate.errors import OrchestrateError

RAMP = [("s", "output", "m")]


@pytest.fixture
def ramp_gain(tmp_path, toy_fmus):
    return write_ssd(tmp_path / "ramp_gain", toy_fmus, {"ramp": ("Ramp", RAMP), "gain": ("Gain", GAIN)},
                     [("ramp.s", "gain.u")], experiment=(0.0, 2.0, 0.5))


def start_run(ssp, output, *options):
    return subprocess.Popen([sys.executable, "-m", "orchestrate.cli", "run", str(ssp), "--no-plot",
                             "--output", str(output), *options],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, cwd=REPOSITORY)


def first_to_end(processes, timeout=300):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for process in processes:
            if process.poll() is not None:
                return process
        time.sleep(0.02)
    raise AssertionError("neither run ended")


def stop(process):
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=120)
    return process.returncode, err


@pytest.mark.parametrize("overwrite", [False, True], ids=["fresh", "overwrite"])
@pytest.mark.slow
def test_of_two_runs_started_together_into_one_folder_exactly_one_runs(tmp_path, ramp_gain, overwrite):
    output = tmp_path / "out"
    options = ["--stop-time", "1e7"]  # long enough that neither ends before the other starts
    if overwrite:  # an earlier run's folder, which --overwrite may replace
        assert subprocess.run([sys.executable, "-m", "orchestrate.cli", "run", str(ramp_gain), "--no-plot",
                               "--output", str(output)], cwd=REPOSITORY).returncode == 0
        options.append("--overwrite")
    runs = [start_run(ramp_gain, output, *options) for _ in range(2)]
    loser = first_to_end(runs)
    winner = runs[1 - runs.index(loser)]
    err = loser.stderr.read()
    assert loser.returncode == 1 and len(err.strip().splitlines()) == 1, err
    assert err.startswith(f"orchestrate: error: {output} is in use by 'orchestrate run {ramp_gain} --no-plot "
                          f"--output {output}"), err
    assert f"(process {winner.pid} on " in err and "wait for it to end, or give another --output" in err
    # the winner's rows stream on, untouched: it is the run that ends as interrupted
    results = output / "results.csv"
    deadline = time.monotonic() + 120
    while not (results.is_file() and results.stat().st_size > 10000):
        assert time.monotonic() < deadline and winner.poll() is None
        time.sleep(0.02)
    code, err = stop(winner)
    assert code == 143, err
    described = json.loads((output / "results.json").read_text())
    assert described["status"] == "interrupted" and described["stop_time"] == 1e7
    assert sorted(p.name for p in output.iterdir()) == ["results.csv", "results.json"]
    assert not claims.lock_path(output).exists()  # the claim went with its run


HOLD_A_CLAIM = """
import sys, time
from orchestrate.folder_claims import claim_folder
claim_folder(sys.argv[1], "orchestrate sweep (a test's)")
print("held", flush=True)
time.sleep(600)
"""


@pytest.fixture
def held_claim(tmp_path):
    """A folder another process holds the claim of, and that process."""
    folder = tmp_path / "held"
    holder = subprocess.Popen([sys.executable, "-c", HOLD_A_CLAIM, str(folder)], stdout=subprocess.PIPE,
                              text=True, cwd=REPOSITORY)
    assert holder.stdout.readline().strip() == "held"
    yield folder, holder
    holder.kill()
    holder.wait(timeout=30)


def test_a_sweep_into_a_folder_another_process_holds_is_refused_naming_it(tmp_path, ramp_gain, held_claim):
    pytest.importorskip("pyarrow")
    from orchestrate.sweep.runner import run_sweep
    folder, holder = held_claim
    study = tmp_path / "study.toml"
    study.write_text('stop_time = 1.0\nstep_size = 0.5\n[parameters]\n"gain.k" = { values = [1.0, 2.0] }\n')
    with pytest.raises(OrchestrateError) as refused:
        run_sweep(ramp_gain, study, workers=1, output=folder)
    assert str(refused.value).startswith(f"{folder} is in use by 'orchestrate sweep (a test's)' "
                                         f"(process {holder.pid} on ")
    assert not folder.exists()


def test_a_claim_left_by_a_killed_process_is_taken_over(tmp_path, ramp_gain, held_claim, capsys):
    from orchestrate.cli import main
    folder, holder = held_claim
    holder.send_signal(signal.SIGKILL)
    holder.wait(timeout=30)
    assert claims.lock_path(folder).exists()  # nothing could remove it as it died
    assert main(["run", str(ramp_gain), "--no-plot", "--output", str(folder)]) == 0, capsys.readouterr().err
    assert json.loads((folder / "results.json").read_text())["status"] == "ok"
    assert not claims.lock_path(folder).exists()


def test_a_claim_released_while_another_opens_it_is_not_shared(tmp_path, monkeypatch):
    """The holder removes its file as a newcomer opens it: the newcomer's lock is on a file
    no longer at the path, and a third process could create and lock a new one; the
    newcomer must see that and take the path again, never hold a lock on the old file."""
    folder = tmp_path / "out"
    first = claims.claim_folder(folder, "first")
    opened, real_open = [], os.open

    def release_after_opening(path, *arguments):
        descriptor = real_open(path, *arguments)
        if path == first:
            opened.append(descriptor)
            if len(opened) == 1:
                claims.release_claim(first)  # the holder ends between our open and our lock
        return descriptor
    monkeypatch.setattr(os, "open", release_after_opening)
    descriptor = claims.take_lock(first, folder)  # as another process would (claims re-enter)
    monkeypatch.undo()
    try:
        # the file it first locked was gone from the path: it opened the path again
        assert opened == [opened[0], descriptor] and os.stat(first).st_ino == os.fstat(descriptor).st_ino
    finally:
        os.close(descriptor)
