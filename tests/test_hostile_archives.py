"""Hostile archives (docs/guarantees.md): names from an SSD never become paths, an
archive inside an archive is held to the same limits before anything is written, and no
temporary folder outlives its run, however the run ends."""

import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import pytest

from conftest import GAIN, REPOSITORY, gain_system, pack_folder, write_ssd
from zip_bombs import write_zip
from orchestrate import scratch
from orchestrate.cli import main
from orchestrate.errors import OrchestrateError
from orchestrate.results import read_results
from orchestrate.ssp.reader import open_system

TEN_GIB = 10 * 1024 ** 3


@pytest.fixture
def private_tmp(tmp_path, monkeypatch):
    """A temporary folder of this test's own, for this process and the ones it starts."""
    folder = tmp_path / "tmp"
    folder.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    monkeypatch.setenv("TMPDIR", str(folder))
    return folder


def one_line_error(capsys, code):
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert code == 1 and len(lines) == 1 and lines[0].startswith("orchestrate: error: "), err
    return lines[0]


# ------------------------------------------------------------------------------ class 1: names
def test_a_component_named_dot_dot_is_extracted_inside_the_runs_own_folder(capsys, tmp_path, private_tmp,
                                                                          toy_fmus):
    # what the name would reach from the scratch folder: two levels up, a folder "x" that
    # already holds a file of the same name as one in the FMU
    victim = private_tmp.parent / "x"
    victim.mkdir(exist_ok=True)
    (victim / "modelDescription.xml").write_text("not to be overwritten")
    folder = write_ssd(tmp_path / "escape", toy_fmus, {"../../x": ("Gain", GAIN), "b": ("Gain", GAIN)},
                       [], experiment=(0.0, 1.0, 0.5))
    ssp = pack_folder(folder, tmp_path / "escape.ssp")
    code = main(["run", str(ssp), "--no-plot", "--output", str(tmp_path / "out")])
    assert code == 0, capsys.readouterr().err
    assert (victim / "modelDescription.xml").read_text() == "not to be overwritten"
    assert sorted(p.name for p in victim.iterdir()) == ["modelDescription.xml"]
    columns, data = read_results(tmp_path / "out" / "results.csv")
    assert columns == ["time", "../../x.u", "../../x.y", "b.u", "b.y"] and len(data) == 3
    assert list(private_tmp.iterdir()) == []


def test_a_sweep_run_of_a_component_named_dot_dot_stays_inside_its_folder(tmp_path, private_tmp, toy_fmus):
    from orchestrate.sweep import runner
    from orchestrate.sweep.runner import run_one
    victim = private_tmp.parent / "x"
    victim.mkdir(exist_ok=True)
    folder = write_ssd(tmp_path / "escape", toy_fmus, {"../../x": ("Gain", GAIN)}, [],
                       experiment=(0.0, 1.0, 0.5))
    experiment = {"parameter_set": None, "stop_time": 1.0, "step_size": 0.5, "output_interval": None,
                  "application": None, "metric_options": {}, "metrics": []}
    row = run_one(str(pack_folder(folder, tmp_path / "escape.ssp")), experiment, {"../../x.k": 3.0})
    assert row["status"] == "ok" and row["time_reached"] == 1.0, row
    # what stays is the worker's copy of the archive and its FMUs, kept for its next runs
    assert list(victim.iterdir()) == []
    assert [p.name.rsplit("-", 1)[0] for p in private_tmp.iterdir()] == ["orchestrate-sweep"]
    runner.WORKER_SYSTEMS.clear()  # a worker dropping its copies (or ending) removes them
    assert list(private_tmp.iterdir()) == []


def test_an_absolute_system_name_is_refused_as_the_default_output_folder(capsys, tmp_path, private_tmp,
                                                                        toy_fmus, monkeypatch):
    target = tmp_path / "elsewhere"
    folder = write_ssd(tmp_path / "absolute", toy_fmus, {"a": ("Gain", GAIN)}, [], name=str(target),
                       experiment=(0.0, 1.0, 0.5))
    monkeypatch.chdir(tmp_path)
    line = one_line_error(capsys, main(["run", str(folder), "--no-plot"]))
    assert f"the SSD's system name '{target}' cannot be a folder name" in line and "--output" in line
    assert not target.exists() and not (tmp_path / "results").exists()
    # given a folder, the system runs
    assert main(["run", str(folder), "--no-plot", "--output", str(tmp_path / "out")]) == 0
    assert json.loads((tmp_path / "out" / "results.json").read_text())["system"] == str(target)


@pytest.mark.parametrize("name", ["..", ".", "a/../../b", "c:\\evil", "new\nline"])
def test_a_system_name_that_is_not_one_folder_name_is_refused_for_the_default_sweep_folder(
        tmp_path, toy_fmus, monkeypatch, name):
    pytest.importorskip("pyarrow")
    from orchestrate.sweep.runner import run_sweep
    folder = write_ssd(tmp_path / "named", toy_fmus, {"a": ("Gain", GAIN)}, [],
                       name=name.replace("\n", "&#10;"), experiment=(0.0, 1.0, 0.5))
    study = tmp_path / "study.toml"
    study.write_text('stop_time = 1.0\nstep_size = 0.5\n[parameters]\n"a.k" = { values = [1.0, 2.0] }\n')
    monkeypatch.chdir(tmp_path)
    with pytest.raises(OrchestrateError, match="the SSD system name .* cannot be a folder name.*--output"):
        run_sweep(folder, study, workers=1)
    assert not (tmp_path / "results").exists()


# ------------------------------------------------------------------------------ class 2: nesting
@pytest.fixture
def bomb_ssp(tmp_path, toy_fmus):
    """A zip bomb: an SSP of a few hundred KB whose FMU holds a 10 GiB entry of zeros."""
    with zipfile.ZipFile(toy_fmus["Gain"]) as gain:
        files = {name: gain.read(name) for name in gain.namelist() if not name.endswith("/")}
    fmu = write_zip(tmp_path / "Bomb.fmu", files, zeros=("resources/zeros.bin", TEN_GIB))
    with zipfile.ZipFile(fmu) as check:  # a genuine archive: the entry does expand to zeros
        assert check.getinfo("resources/zeros.bin").file_size == TEN_GIB
        assert check.open("resources/zeros.bin").read(1 << 20) == bytes(1 << 20)
    folder = gain_system(tmp_path / "bomb", {"Gain": fmu})
    ssp = pack_folder(folder, tmp_path / "bomb.ssp")
    assert ssp.stat().st_size < 300_000  # a pythonfmu FMU of ~240 KB, and the SSD
    return ssp


def test_an_fmu_inside_an_ssp_expanding_to_10_gib_is_refused_before_writing(capsys, tmp_path, private_tmp,
                                                                           bomb_ssp, monkeypatch):
    started = time.perf_counter()
    line = one_line_error(capsys, main(["run", str(bomb_ssp), "--no-plot", "--output", str(tmp_path / "out")]))
    assert f"{bomb_ssp}!resources/Gain.fmu: entry 'resources/zeros.bin' expands 1012 times" in line
    assert "ORCHESTRATE_MAX_COMPRESSION_RATIO" in line
    assert time.perf_counter() - started < 30 and not (tmp_path / "out").exists()
    assert list(private_tmp.iterdir()) == []
    # past a raised ratio limit, the bytes limit still holds, for the whole tree
    monkeypatch.setenv("ORCHESTRATE_MAX_COMPRESSION_RATIO", "5000")
    line = one_line_error(capsys, main(["run", str(bomb_ssp), "--no-plot", "--output", str(tmp_path / "out")]))
    expanded = re.search(r"resources/Gain.fmu: expands to (\d+) bytes, more than the \d+ left", line)
    assert expanded and int(expanded.group(1)) > TEN_GIB and "ORCHESTRATE_MAX_EXTRACTED_BYTES" in line
    assert list(private_tmp.iterdir()) == []


def test_fmus_that_fit_alone_but_not_together_are_refused_by_the_shared_budget(tmp_path, private_tmp,
                                                                              toy_fmus, monkeypatch):
    folder = write_ssd(tmp_path / "two", toy_fmus, {"a": ("Gain", GAIN), "b": ("Accumulator", GAIN[:1])},
                       [], experiment=(0.0, 1.0, 0.5))
    ssp = pack_folder(folder, tmp_path / "two.ssp")
    sizes = {}
    for name in ("Gain", "Accumulator"):
        with zipfile.ZipFile(toy_fmus[name]) as fmu:
            sizes[name] = sum(info.file_size for info in fmu.infolist())
    with zipfile.ZipFile(ssp) as archive:
        outer = sum(info.file_size for info in archive.infolist())
    # room for the SSP and either FMU, not for both
    monkeypatch.setenv("ORCHESTRATE_MAX_EXTRACTED_BYTES", str(outer + max(sizes.values()) + 10))
    with pytest.raises(OrchestrateError, match=r"two.ssp!resources/Accumulator.fmu: expands to \d+ bytes, "
                                               r"more than the \d+ left of the limit"):
        with open_system(ssp):
            pass
    monkeypatch.setenv("ORCHESTRATE_MAX_EXTRACTED_BYTES", str(outer + sum(sizes.values())))
    with open_system(ssp) as system:
        assert list(system.components) == ["a", "b"]


def test_too_many_entries_and_a_bad_limit_are_refused(tmp_path, private_tmp, monkeypatch):
    crowded = write_zip(tmp_path / "crowded.ssp", {f"resources/{i}.txt": b"x" for i in range(50)})
    monkeypatch.setenv("ORCHESTRATE_MAX_ARCHIVE_ENTRIES", "40")
    with pytest.raises(OrchestrateError, match="crowded.ssp: 50 entries, more than the 40 left"):
        with open_system(crowded):
            pass
    monkeypatch.setenv("ORCHESTRATE_MAX_ARCHIVE_ENTRIES", "many")
    with pytest.raises(OrchestrateError, match="ORCHESTRATE_MAX_ARCHIVE_ENTRIES='many': .* must be a number > 0"):
        with open_system(crowded):
            pass
    assert list(private_tmp.iterdir()) == []


def test_corrupt_deflate_data_is_one_line_naming_the_archive_and_entry(capsys, tmp_path, private_tmp, toy_fmus):
    folder = gain_system(tmp_path / "corrupt", toy_fmus)
    ssp = pack_folder(folder, tmp_path / "corrupt.ssp")
    data = bytearray(ssp.read_bytes())
    with zipfile.ZipFile(ssp) as archive:
        info = archive.getinfo("SystemStructure.ssd")
    start = info.header_offset + 30 + len(info.filename)
    data[start:start + 8] = b"\xff" * 8  # an invalid deflate block header
    ssp.write_bytes(bytes(data))
    line = one_line_error(capsys, main(["run", str(ssp), "--no-plot", "--output", str(tmp_path / "out")]))
    assert f"{ssp}: not a valid SSP archive (zip): entry 'SystemStructure.ssd': Error -3" in line
    assert list(private_tmp.iterdir()) == []


# ------------------------------------------------------------------------------ class 2: leftovers
HOLD_A_SCRATCH_FOLDER = """
import sys, time
from orchestrate.scratch import make_scratch
folder = make_scratch("held")
(folder / "payload").write_text("x")
print(folder, flush=True)
time.sleep(600)
"""


def start_holder(private_tmp):
    process = subprocess.Popen([sys.executable, "-c", HOLD_A_SCRATCH_FOLDER], stdout=subprocess.PIPE,
                               text=True, env={**os.environ, "TMPDIR": str(private_tmp)})
    from pathlib import Path
    return process, Path(process.stdout.readline().strip())


def test_a_killed_process_folder_is_removed_by_the_next_and_a_live_ones_never(private_tmp):
    alive, alive_folder = start_holder(private_tmp)
    killed, killed_folder = start_holder(private_tmp)
    try:
        killed.send_signal(signal.SIGKILL)
        killed.wait(timeout=30)
        assert (killed_folder / "payload").is_file()  # nothing could remove it as it died
        removed = scratch.remove_orphans()
        assert removed == [killed_folder] and not killed_folder.exists()
        assert (alive_folder / "payload").is_file()
    finally:
        alive.kill()
        alive.wait(timeout=30)
    # a new folder of any orchestrate task sweeps the dead owner's away
    with scratch.scratch_folder("next") as folder:
        assert sorted(private_tmp.iterdir()) == [folder]
    assert list(private_tmp.iterdir()) == []


def test_a_folder_being_made_is_never_taken_for_an_orphan_by_another_process(private_tmp, monkeypatch):
    """Two processes making their first folders at once (two sweep workers): the other's
    orphan sweep, run in the instant between the owner file's creation and its lock, must
    not see a free lock on a live owner's folder."""
    import fcntl
    take_lock, swept = fcntl.flock, []

    def the_other_process_sweeps_first(descriptor, operation):
        if operation == fcntl.LOCK_EX:  # make_scratch's blocking lock, not the sweep's LOCK_NB
            swept.extend(scratch.remove_orphans())
        take_lock(descriptor, operation)
    monkeypatch.setattr(fcntl, "flock", the_other_process_sweeps_first)
    with scratch.scratch_folder("young") as folder:
        assert swept == [] and (folder / scratch.OWNER_FILE).is_file()
        monkeypatch.undo()
        (folder / "payload").write_text("x")  # still there to write into
    assert list(private_tmp.iterdir()) == []


def test_without_fcntl_a_folder_is_made_without_renaming_its_open_owner_file(private_tmp, monkeypatch):
    """Where there is no fcntl (Windows), there is no lock to take before the name, and an open
    file cannot be renamed: the owner file is made under its own name, and the folder is
    still removed when its task ends."""
    def open_files_cannot_be_renamed(*paths):
        raise PermissionError(13, "The process cannot access the file because it is being used", str(paths[0]))
    monkeypatch.setattr(scratch, "fcntl", None)
    monkeypatch.setattr(os, "replace", open_files_cannot_be_renamed)
    with scratch.scratch_folder("windows") as folder:
        assert [path.name for path in folder.iterdir()] == [scratch.OWNER_FILE]
    assert list(private_tmp.iterdir()) == []


KILLED_WORKER = """
import sys
from orchestrate.sweep import runner
experiment = {"parameter_set": None, "stop_time": 1e6, "step_size": 0.5, "output_interval": None,
              "application": None, "metric_options": {}, "metrics": []}
print("started", flush=True)
runner.run_one(sys.argv[1], experiment, {})
"""


def test_a_sweep_worker_killed_mid_run_leaves_no_folder_once_the_next_run_starts(tmp_path, private_tmp,
                                                                               toy_fmus):
    folder = gain_system(tmp_path / "long", toy_fmus)
    ssp = pack_folder(folder, tmp_path / "long.ssp")
    worker = subprocess.Popen([sys.executable, "-c", KILLED_WORKER, str(ssp)], stdout=subprocess.PIPE,
                              text=True, cwd=REPOSITORY, env={**os.environ, "TMPDIR": str(private_tmp)})
    assert worker.stdout.readline().strip() == "started"
    deadline = time.monotonic() + 60
    while len(list(private_tmp.glob("orchestrate-fmus-*"))) < 1 and time.monotonic() < deadline:
        time.sleep(0.05)  # until the run has extracted its SSP and its FMU
    worker.send_signal(signal.SIGKILL)
    worker.wait(timeout=30)
    left = sorted(p.name.rsplit("-", 1)[0] for p in private_tmp.iterdir())
    # the run's folder and the worker's copy of the archive (with its FMUs, for all its runs)
    assert left == ["orchestrate-fmus", "orchestrate-sweep"]
    with open_system(ssp):
        assert [p.name.rsplit("-", 1)[0] for p in private_tmp.iterdir()] == ["orchestrate-ssp"]
    assert list(private_tmp.iterdir()) == []


@pytest.mark.parametrize("command", [["info", "{fmu}"], ["pack", "{out}", "--component", "a={fmu}"],
                                     ["check", "{fmu}"]], ids=["info", "pack", "check"])
def test_every_command_that_opens_an_fmu_holds_it_to_the_limits(capsys, tmp_path, private_tmp, toy_fmus,
                                                                command):
    with zipfile.ZipFile(toy_fmus["Gain"]) as gain:
        files = {name: gain.read(name) for name in gain.namelist() if not name.endswith("/")}
    fmu = write_zip(tmp_path / "Bomb.fmu", files, zeros=("resources/zeros.bin", TEN_GIB))
    arguments = [part.format(fmu=fmu, out=tmp_path / "out.ssp") for part in command]
    code = main(arguments)
    out, err = capsys.readouterr()
    # one line, or for check the finding of its first check: nothing past the limits is read
    assert code == 1 and "entry 'resources/zeros.bin' expands 1012 times" in out + err, (out, err)
    assert list(private_tmp.iterdir()) == [] and not (tmp_path / "out.ssp").exists()


# ------------------------------------------------------------------------------ shared FMUs
CHAIN_CONNECTORS = [("u", "input"), ("y", "output"), ("echo", "output")]


def chain_of(tmp_path, fmu, count):
    """An .ssp of ``count`` components of one FMU (one file in the archive), each one's echo
    feeding the next one's input."""
    names = [f"c{i}" for i in range(count)]
    folder = write_ssd(tmp_path / "chain", {"Failing": fmu}, {name: ("Failing", CHAIN_CONNECTORS) for name in names},
                       [(f"{a}.echo", f"{b}.u") for a, b in zip(names, names[1:])], experiment=(0.0, 1.0, 0.5))
    return pack_folder(folder, tmp_path / "chain.ssp")


@pytest.mark.slow
def test_components_sharing_an_fmu_extract_it_once_and_charge_the_limits_once(capsys, tmp_path, private_tmp,
                                                                              toy_fmus, monkeypatch):
    from orchestrate import api
    from orchestrate.master.instances import UnpackedFmus
    ssp = chain_of(tmp_path, toy_fmus["Failing"], 200)
    with zipfile.ZipFile(toy_fmus["Failing"]) as fmu, zipfile.ZipFile(ssp) as archive:
        fmu_entries, ssp_entries = len(fmu.infolist()), len(archive.infolist())
    # room for the archive and its FMU checked, then the FMU extracted once: not 200 times
    monkeypatch.setenv("ORCHESTRATE_MAX_ARCHIVE_ENTRIES", str(ssp_entries + 2 * fmu_entries))
    assert main(["run", str(ssp), "--no-plot", "--output", str(tmp_path / "out")]) == 0, capsys.readouterr().err
    columns, data = read_results(tmp_path / "out" / "results.csv")
    # each echo feeds the next one's input, recorded once as the echo
    assert len(data) == 3 and len(columns) == 1 + 3 * 200 - 199
    with api.planned(ssp) as plan:
        unpacked = UnpackedFmus(tmp_path / "fmus")
        folders = {unpacked.unzip_directory(component) for component in plan.components.values()}
    assert len(folders) == 1 and unpacked.budget.entries_left == unpacked.budget.limits.max_entries - fmu_entries
    assert list(private_tmp.iterdir()) == []


def test_an_fmu_instantiable_once_per_process_gets_a_folder_per_component(tmp_path, private_tmp, toy_fmus):
    from orchestrate import api
    from orchestrate.master.instances import UnpackedFmus
    with zipfile.ZipFile(toy_fmus["Failing"]) as fmu:
        files = {info.filename: fmu.read(info) for info in fmu.infolist() if not info.is_dir()}
    files["modelDescription.xml"] = files["modelDescription.xml"].replace(
        b'<CoSimulation ', b'<CoSimulation canBeInstantiatedOnlyOncePerProcess="true" ', 1)
    once = write_zip(tmp_path / "Once.fmu", files)
    ssp = chain_of(tmp_path, once, 3)
    with api.planned(ssp) as plan:
        unpacked = UnpackedFmus(tmp_path / "fmus")
        folders = [unpacked.unzip_directory(component) for component in plan.components.values()]
        assert len(set(folders)) == 3 and len(unpacked.extracted) == 1  # extracted once, copied twice
        assert all((Path(folder) / "modelDescription.xml").read_bytes() == files["modelDescription.xml"]
                   for folder in folders)
        run = api.execute(plan)
    assert run.status == "ok" and len(run.result.data) == 3
