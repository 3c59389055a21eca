"""FMUs that end the process (docs/guarantees.md): an FMU that takes the master's process
down (exit(), abort(), a crash) or hangs in it never ends a run in silence: ``orchestrate
run`` of a packed SSP, in a subprocess, exits non-zero with one line naming the component,
the FMI call and the simulated time, and results.json says "failed" with the number of rows
the results file really holds.

The FMUs are tests/fmus/c/Hostile.c (FMI 2.0) and Hostile3.c (FMI 3.0): from misbehave_time
on, their doStep calls exit(0) (mode 1), abort() (2), writes through a null pointer (3) or
spins forever (4). A binary that cannot load here (not ELF, another architecture) is one
line naming the file and the platforms the FMU carries."""

import csv
import json
import os
import platform
import shutil
import signal
import subprocess
import sys
import time
import zipfile

import pytest

from orchestrate.cli import main as orchestrate_main
from orchestrate.fmi.platforms import binary_mismatch

EXIT, ABORT, NULL_WRITE, SPIN = 1, 2, 3, 4
STEP = 0.001
MISBEHAVE_AT = 2.5          # 2501 rows recorded (t = 0 .. 2.5), 2000 of them in whole blocks of 1000
#: the rows kept: exit() leaves Python able to write every row recorded; after a crash the
#: file holds the whole blocks written before
ROWS_KEPT = {1: 2501, 2: 2000, 3: 2000}
MESSAGES = {EXIT: "called exit()", ABORT: "aborted (SIGABRT)",
            NULL_WRITE: "crashed (SIGSEGV, an invalid memory access)"}


@pytest.fixture
def hostile_fmu(hostile_fmus):
    return hostile_fmus["2.0"]


@pytest.fixture
def hostile3_fmu(hostile_fmus):
    return hostile_fmus["3.0"]


def hostile_ssp(folder, fmu, mode, step=STEP, misbehave_at=MISBEHAVE_AT):
    ssp = folder / f"mode{mode}.ssp"
    assert orchestrate_main(["pack", str(ssp), "--component", f"hostile={fmu}", "--stop-time", "10",
                             "--step-size", str(step), "--parameter", f"run:hostile.mode={mode}",
                             "--parameter", f"run:hostile.misbehave_time={misbehave_at}"]) == 0
    return ssp


def run(ssp, output, *options, loop="auto", scratch=None):
    """``orchestrate run`` in a subprocess (its scratch folders in ``scratch`` if given)."""
    return subprocess.run([sys.executable, "-m", "orchestrate", "run", str(ssp), "--no-plot",
                           "--output", str(output), *options], capture_output=True, text=True,
                          timeout=120, env=environment(loop, scratch))


def environment(loop="auto", scratch=None):
    return dict(os.environ, ORCHESTRATE_LOOP=loop, **({"TMPDIR": str(scratch)} if scratch else {}))


def csv_rows(path):
    with open(path, newline="") as results:
        rows = list(csv.reader(results))
    return [[float(cell) for cell in row] for row in rows[1:]]


def the_error_line(stderr, how, do_step="fmi2DoStep"):
    lines = [line for line in stderr.splitlines() if line.startswith("orchestrate:")]
    assert len(lines) == 1, stderr
    assert lines[0].startswith(f"orchestrate: error: FMU 'hostile' {how} in {do_step} at t = 2.5 s;"), lines
    assert "run it isolated (orchestrate run --isolate NAME)" in lines[0]
    return lines[0]


@pytest.mark.parametrize("loop", ["compiled", "python"])
@pytest.mark.parametrize("mode, returncode", [(EXIT, 1), (ABORT, -signal.SIGABRT), (NULL_WRITE, -signal.SIGSEGV)])
def test_an_fmu_ending_the_process_fails_the_run_naming_component_call_and_time(
        hostile_fmu, tmp_path, mode, returncode, loop):
    ssp = hostile_ssp(tmp_path, hostile_fmu, mode)
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    ended = run(ssp, tmp_path / "out", loop=loop, scratch=scratch)
    assert ended.returncode == returncode, ended.stderr
    if mode == EXIT:  # Python is intact: it removes its scratch folders (a crash leaves them)
        assert list(scratch.iterdir()) == []
    line = the_error_line(ended.stderr, MESSAGES[mode])
    sidecar = json.loads((tmp_path / "out" / "results.json").read_text())
    rows = csv_rows(tmp_path / "out" / "results.csv")
    assert sidecar["status"] == "failed"
    assert sidecar["rows"] == len(rows) == ROWS_KEPT[mode]
    assert f"{len(rows)} rows kept in" in line
    assert [row[0] for row in rows] == pytest.approx([k * STEP for k in range(ROWS_KEPT[mode])])
    assert sidecar["time_reached"] == MISBEHAVE_AT
    assert sidecar["error"].startswith(f"FMU 'hostile' {MESSAGES[mode]} in fmi2DoStep at t = 2.5 s")


@pytest.mark.parametrize("mode, returncode", [(EXIT, 1), (NULL_WRITE, -signal.SIGSEGV)])
def test_an_fmi3_fmu_ending_the_process_fails_the_run_naming_fmi3_do_step(hostile3_fmu, tmp_path, mode, returncode):
    ended = run(hostile_ssp(tmp_path, hostile3_fmu, mode), tmp_path / "out")
    assert ended.returncode == returncode, ended.stderr
    the_error_line(ended.stderr, MESSAGES[mode], "fmi3DoStep")
    sidecar = json.loads((tmp_path / "out" / "results.json").read_text())
    assert sidecar["status"] == "failed"
    assert sidecar["rows"] == len(csv_rows(tmp_path / "out" / "results.csv")) == ROWS_KEPT[mode]


def test_the_parquet_file_of_a_run_an_fmu_exited_holds_the_rows_results_json_counts(hostile_fmu, tmp_path):
    pyarrow_parquet = pytest.importorskip("pyarrow.parquet")
    ssp = hostile_ssp(tmp_path, hostile_fmu, EXIT, step=0.0001, misbehave_at=1.5)
    ended = run(ssp, tmp_path / "out", "--format", "parquet")
    assert ended.returncode == 1, ended.stderr
    sidecar = json.loads((tmp_path / "out" / "results.json").read_text())
    table = pyarrow_parquet.read_table(tmp_path / "out" / "results.parquet")
    assert sidecar["status"] == "failed"
    assert sidecar["rows"] == table.num_rows == 15001  # t = 0 .. 1.5: every row recorded
    assert table.column("time").to_pylist()[-1] == pytest.approx(1.5)


def test_an_fmu_that_exits_in_its_first_step_leaves_a_failed_run_of_its_first_row(tmp_path, hostile_fmu):
    ssp = hostile_ssp(tmp_path, hostile_fmu, EXIT, misbehave_at=0.0)
    ended = run(ssp, tmp_path / "out")
    assert ended.returncode == 1
    lines = [line for line in ended.stderr.splitlines() if line.startswith("orchestrate:")]
    assert len(lines) == 1 and "FMU 'hostile' called exit() in fmi2DoStep at t = 0 s; 1 rows kept" in lines[0]
    sidecar = json.loads((tmp_path / "out" / "results.json").read_text())
    assert (sidecar["status"], sidecar["rows"], sidecar["time_reached"]) == ("failed", 1, 0)
    assert csv_rows(tmp_path / "out" / "results.csv") == [[0.0, 0.0, 0.0]]  # time, y and the input u


@pytest.mark.parametrize("stop", [signal.SIGTERM, signal.SIGINT], ids=lambda s: signal.Signals(s).name)
@pytest.mark.slow
def test_a_hung_fmu_call_ends_failed_at_a_second_stop_signal(hostile_fmu, tmp_path, stop):
    """The first SIGTERM or SIGINT only asks the run to stop at its next communication point,
    which a call that never returns never reaches; the second ends the run, naming that call."""
    ssp = hostile_ssp(tmp_path, hostile_fmu, SPIN)
    output = tmp_path / "out"
    process = subprocess.Popen([sys.executable, "-m", "orchestrate", "run", str(ssp), "--no-plot",
                                "--output", str(output)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)
    try:
        deadline = time.monotonic() + 60
        while not (output / "results.json").is_file() and time.monotonic() < deadline:
            time.sleep(0.1)
        time.sleep(1.0)  # well into the spin: the 2500 rows before take milliseconds
        process.send_signal(stop)
        with pytest.raises(subprocess.TimeoutExpired):
            process.wait(timeout=2)  # one signal cannot stop a call that does not return
        process.send_signal(stop)
        _, stderr = process.communicate(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert process.returncode == -stop
    the_error_line(stderr, f"hung (a second {signal.Signals(stop).name} came before the call returned)")
    sidecar = json.loads((output / "results.json").read_text())
    assert sidecar["status"] == "failed"
    assert sidecar["rows"] == len(csv_rows(output / "results.csv")) == 2000


# ------------------------------------------------------------------------------ binaries that cannot load
def aarch64_library(folder):
    compiler = shutil.which("aarch64-linux-gnu-gcc")
    if compiler is None:
        pytest.skip("no aarch64-linux-gnu-gcc (Debian: gcc-aarch64-linux-gnu)")
    source = folder / "probe.c"
    source.write_text("int probe(void) { return 1; }\n")
    subprocess.run([compiler, "-shared", "-fPIC", str(source), "-o", str(folder / "probe.so")], check=True)
    return (folder / "probe.so").read_bytes()


def with_linux64_binary(fmu, target, payload, extra=()):
    """A copy of the FMI 2.0 ``fmu`` whose binaries/linux64/Hostile.so is ``payload``."""
    with zipfile.ZipFile(fmu) as source, zipfile.ZipFile(target, "w") as copy:
        for name in source.namelist():
            if not name.startswith("binaries/"):
                copy.writestr(name, source.read(name))
        copy.writestr("binaries/linux64/Hostile.so", payload)
        for name in extra:
            copy.writestr(name, b"MZ\x90\x00")
    return target


def test_the_architecture_of_a_binary_is_read_from_its_elf_header(tmp_path):
    (tmp_path / "text.so").write_text("no library\n")
    (tmp_path / "windows.dll").write_bytes(b"MZ\x90\x00" + bytes(60))
    (tmp_path / "arm.so").write_bytes(aarch64_library(tmp_path))
    assert binary_mismatch(sys.executable) is None  # this very machine's
    assert binary_mismatch(tmp_path / "text.so") == "not an ELF file (beginning b'no l')"
    assert binary_mismatch(tmp_path / "windows.dll") == "not an ELF file (a Windows DLL)"
    assert binary_mismatch(tmp_path / "arm.so") == f"an ELF for aarch64, this machine is {platform.machine()}"


@pytest.mark.parametrize("payload, reason", [
    ("text", "not an ELF file (beginning b'this')"),
    ("aarch64", f"an ELF for aarch64, this machine is {platform.machine()}")])
def test_a_binary_that_cannot_load_is_one_line_naming_the_file_and_the_platforms_carried(
        hostile_fmu, tmp_path, payload, reason):
    content = b"this is no library\n" if payload == "text" else aarch64_library(tmp_path)
    fmu = with_linux64_binary(hostile_fmu, tmp_path / "Hostile.fmu", content, ["binaries/win64/Hostile.dll"])
    ssp = tmp_path / "unloadable.ssp"
    assert orchestrate_main(["pack", str(ssp), "--component", f"hostile={fmu}", "--stop-time", "1",
                             "--step-size", "0.1"]) == 0
    ended = run(ssp, tmp_path / "out")
    assert ended.returncode == 1
    lines = [line for line in ended.stderr.splitlines() if line.startswith("orchestrate:")]
    assert len(lines) == 1 and "internal error" not in lines[0]
    assert lines[0].startswith("orchestrate: error: component 'hostile' (")
    assert lines[0].endswith(f"binaries/linux64/Hostile.so cannot be loaded: {reason} "
                             "(the FMU carries binaries for linux64, win64)")


def test_an_fmu_crashing_in_a_thread_of_the_compiled_loop_is_named_with_its_call_and_time(hostile_fmu, tmp_path):
    """Two groups of one FMU each, each run by a thread of its own: the crash of the second
    thread's FMU is named as the sequential loop's would be (each thread notes its own calls)."""
    ssp = tmp_path / "two.ssp"
    assert orchestrate_main(["pack", str(ssp), "--component", f"calm={hostile_fmu}", "--component",
                             f"hostile={hostile_fmu}", "--stop-time", "10", "--step-size", str(STEP),
                             "--parameter", f"run:hostile.mode={NULL_WRITE}",
                             "--parameter", f"run:hostile.misbehave_time={MISBEHAVE_AT}"]) == 0
    ended = run(ssp, tmp_path / "out", "--threads", "2", loop="compiled")
    assert ended.returncode == -signal.SIGSEGV, ended.stderr
    the_error_line(ended.stderr, MESSAGES[NULL_WRITE])
    sidecar = json.loads((tmp_path / "out" / "results.json").read_text())
    assert sidecar["rows"] == len(csv_rows(tmp_path / "out" / "results.csv")) == ROWS_KEPT[NULL_WRITE]
