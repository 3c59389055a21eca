"""What a command writes over (orchestrate.overwrite, one rule for pack, run, sweep, plot and
build): never one of its own inputs (whatever path names it: ``sub/../x``, a hard link, a
symbolic link), never a device node, FIFO or folder (one line naming the path, the thing
left as it was), an existing regular file only by the command's own rule."""

import json
import os
import stat
import zipfile

import pytest

from conftest import gain_system, run_cli
from orchestrate import compiled, overwrite
from orchestrate.errors import OrchestrateError


def device_or_fifo(path):
    """A character device node (/dev/full's numbers) at ``path`` where root allows, else a
    FIFO; the test of which it is."""
    try:
        os.mknod(path, stat.S_IFCHR | 0o600, os.makedev(1, 7))
        return stat.S_ISCHR
    except PermissionError:
        os.mkfifo(path)
        return stat.S_ISFIFO


def one_error_line(code, err, *fragments):
    assert code == 1 and err.startswith("orchestrate: error: ") and err.count("\n") == 1, err
    for fragment in fragments:
        assert str(fragment) in err, err


def pack(capsys, target, fmu, *options):
    return run_cli(capsys, "pack", target, "--component", f"gain={fmu}", *options)


# ------------------------------------------------------------------------------ pack
@pytest.mark.parametrize("spelling", ["same", "dotdot", "hard link", "symbolic link"])
def test_pack_never_writes_over_one_of_its_fmus(capsys, tmp_path, toy_fmus, spelling):
    fmu = tmp_path / "Gain.fmu"
    fmu.write_bytes(toy_fmus["Gain"].read_bytes())
    (tmp_path / "sub").mkdir()
    target = {"same": fmu, "dotdot": tmp_path / "sub" / ".." / "Gain.fmu"}.get(spelling, tmp_path / "out.ssp")
    if spelling == "hard link":
        os.link(fmu, target)
    elif spelling == "symbolic link":
        target.symlink_to(fmu)
    before = fmu.read_bytes()
    code, _, err = pack(capsys, target, fmu)
    one_error_line(code, err, "is an input of this command")
    assert fmu.read_bytes() == before and zipfile.ZipFile(fmu).namelist() == zipfile.ZipFile(
        toy_fmus["Gain"]).namelist()


def test_pack_refuses_a_device_node_fifo_or_folder_at_its_output(capsys, tmp_path, toy_fmus):
    device = tmp_path / "full"
    is_kind = device_or_fifo(device)
    code, _, err = pack(capsys, device, toy_fmus["Gain"])
    one_error_line(code, err, device, "only a regular file is ever replaced")
    assert is_kind(os.lstat(device).st_mode)
    folder = tmp_path / "folder.ssp"
    folder.mkdir()
    code, _, err = pack(capsys, folder, toy_fmus["Gain"])
    one_error_line(code, err, folder, "is a folder")
    assert folder.is_dir() and list(folder.iterdir()) == []


def test_pack_replaces_an_earlier_archive_and_nothing_else(capsys, tmp_path, toy_fmus):
    target = tmp_path / "gain.ssp"
    assert pack(capsys, target, toy_fmus["Gain"])[0] == 0
    code, _, err = pack(capsys, target, toy_fmus["Gain"], "--stop-time", "2", "--step-size", "0.5")
    assert code == 0, err
    assert b"stopTime" in zipfile.ZipFile(target).read("SystemStructure.ssd")
    notes = tmp_path / "notes.ssp"
    notes.write_text("my notes\n")
    code, _, err = pack(capsys, notes, toy_fmus["Gain"])
    one_error_line(code, err, notes, "not an SSP archive")
    assert notes.read_text() == "my notes\n"


def test_writing_over_a_symbolic_link_to_a_device_is_refused_as_the_device(tmp_path):
    device = tmp_path / "full"
    device_or_fifo(device)
    link = tmp_path / "out.png"
    link.symlink_to(device)
    with pytest.raises(OrchestrateError, match="only a regular file is ever replaced"):
        overwrite.write_text(link, "x")
    assert link.is_symlink() and sorted(p.name for p in tmp_path.iterdir()) == ["full", "out.png"]


# ------------------------------------------------------------------------------ run
def test_run_overwrite_never_removes_the_folder_that_holds_its_ssp(capsys, tmp_path, toy_fmus):
    folder = tmp_path / "earlier"
    system = gain_system(tmp_path / "gain", toy_fmus)
    assert run_cli(capsys, "run", system, "--output", folder, "--no-plot")[0] == 0
    ssp = folder / "gain.ssp"
    assert pack(capsys, ssp, toy_fmus["Gain"], "--stop-time", "1", "--step-size", "0.5")[0] == 0
    code, _, err = run_cli(capsys, "run", ssp, "--output", folder, "--overwrite", "--no-plot")
    one_error_line(code, err, ssp, "an input of this command")
    assert zipfile.is_zipfile(ssp) and (folder / "results.json").is_file()


def test_run_refuses_a_device_node_as_its_output_folder(capsys, tmp_path, toy_fmus):
    device = tmp_path / "full"
    is_kind = device_or_fifo(device)
    code, _, err = run_cli(capsys, "run", gain_system(tmp_path / "gain", toy_fmus), "--output", device,
                           "--overwrite", "--no-plot")
    one_error_line(code, err, device)
    assert is_kind(os.lstat(device).st_mode)


# ------------------------------------------------------------------------------ sweep
STUDY = """
stop_time = 1.0
step_size = 0.5
[parameters]
"a.k" = { values = [1.0, 2.0] }
"""


def test_a_resumed_sweep_refuses_a_device_node_among_its_files_before_any_run(capsys, tmp_path, gain_study):
    system, study = gain_study("two", STUDY)
    output = tmp_path / "sweep"
    output.mkdir()
    (output / "sweep.json").write_text(json.dumps({"study": {}}))
    device = output / "runs.parquet"
    is_kind = device_or_fifo(device)
    code, _, err = run_cli(capsys, "sweep", system, study, "--output", output, "--resume")
    one_error_line(code, err, device, "only a regular file is ever replaced")
    assert is_kind(os.lstat(device).st_mode)


def test_a_sweep_never_writes_over_its_study(capsys, tmp_path, gain_study):
    system, study = gain_study("two", STUDY)
    output = tmp_path / "sweep"
    output.mkdir()
    os.link(study, output / "sweep.json")  # the study, under the name of the sweep's description
    before = study.read_text()
    code, _, err = run_cli(capsys, "sweep", system, study, "--output", output, "--resume")
    one_error_line(code, err, "is an input of this command")
    assert study.read_text() == before


# ------------------------------------------------------------------------------ plot
@pytest.fixture
def results_csv(capsys, tmp_path, toy_fmus):
    assert run_cli(capsys, "run", gain_system(tmp_path / "gain", toy_fmus), "--output", tmp_path / "out",
                   "--no-plot")[0] == 0
    return tmp_path / "out" / "results.csv"


def test_plot_never_writes_over_its_results_file(capsys, tmp_path, results_csv):
    link = tmp_path / "results.png"
    os.link(results_csv, link)
    before = results_csv.read_bytes()
    code, _, err = run_cli(capsys, "plot", results_csv, "a.y", "--output", link)
    one_error_line(code, err, "is an input of this command")
    assert results_csv.read_bytes() == before


def test_plot_refuses_a_device_node_and_replaces_an_earlier_png(capsys, tmp_path, results_csv):
    device = tmp_path / "full.png"
    is_kind = device_or_fifo(device)
    code, _, err = run_cli(capsys, "plot", results_csv, "a.y", "--output", device)
    one_error_line(code, err, device, "only a regular file is ever replaced")
    assert is_kind(os.lstat(device).st_mode)
    earlier = tmp_path / "earlier.png"
    earlier.write_bytes(b"an earlier plot")
    code, out, err = run_cli(capsys, "plot", results_csv, "a.y", "--output", earlier)
    assert code == 0, err
    assert out.strip() == str(earlier) and earlier.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # nothing left beside it: the PNG was written aside and renamed
    assert sorted(p.name for p in tmp_path.iterdir()) == ["earlier.png", "full.png", "gain", "out"]


# ------------------------------------------------------------------------------ build
def test_build_refuses_a_device_node_where_a_library_goes(tmp_path, monkeypatch):
    monkeypatch.setenv("ORCHESTRATE_BUILD_DIR", str(tmp_path))
    source = tmp_path / "probe.c"
    source.write_text("int probe(void) { return 1; }\n")
    flags = ["-shared", "-fPIC"]
    target = compiled.library_path(source, flags, compiled.compiler())
    target.parent.mkdir(parents=True)
    is_kind = device_or_fifo(target)
    with pytest.raises(OrchestrateError, match="only a regular file is ever replaced") as refused:
        compiled.build(source, flags)
    assert str(target) in str(refused.value) and is_kind(os.lstat(target).st_mode)


def test_build_refuses_a_device_node_where_an_fmu_goes(tmp_path):
    native_build = pytest.importorskip("auv_cosim.native_build")
    device = tmp_path / "AuvPlant_native.fmu"
    is_kind = device_or_fifo(device)
    with pytest.raises(OrchestrateError, match="only a regular file is ever replaced"):
        native_build.build_native_fmu("AuvPlant", 2, tmp_path)
    assert is_kind(os.lstat(device).st_mode)
