"""``orchestrate check --isolate`` (docs/compliance.md): every check's FMI calls go through the
master's isolation proxy to a worker process (orchestrate.check.proxied), and the verdicts are
those of the checks in process, check by check, on the project's FMUs and on the Reference
FMUs, the Model Exchange checks too; the check of two instances in one process (each has a
worker of its own) skips saying so. An FMU with only a Windows binary is checked under Wine without being asked (the verdicts of its
Linux build), or refused in run's one line where Wine is missing. An FMU that exits, aborts,
crashes or spins in doStep is a finding naming what its worker did and in which call, and
the checker exits with the number of failed checks, as ever."""

import os
import subprocess
import sys
import zipfile

import pytest

from conftest import TESTS, c_fmu_builder
from orchestrate import paths
from orchestrate.check import check_fmu, format_report
from orchestrate.check.proxied import NOT_CHECKED_ISOLATED
from orchestrate.master import isolation

from test_isolation import missing_paths, processes_mentioning
from test_windows_fmus import needs_wine, windows_build_of_reference_fmu, without_linux_binaries

CORPUS = paths.reference_fmus_dir()
GENEROUS_TIME_LIMIT = 600.0
EXIT, ABORT, NULL_WRITE, SPIN = 1, 2, 3, 4


def reference_fmu(version, name):
    fmu = CORPUS / f"fmi{version}" / f"{name}.fmu"
    if not fmu.is_file():
        pytest.skip(f"no Reference FMUs corpus at {CORPUS} (set {paths.REFERENCE_FMUS_VARIABLE})")
    return fmu


def verdicts(report):
    """{check: status} of the checks the proxy can make."""
    return {check["name"]: check["status"] for check in report["checks"]
            if check["name"] not in NOT_CHECKED_ISOLATED}


def assert_same_verdicts(isolated, in_process):
    """Check by check, the levels of the two reports agree, and the checks the proxy cannot
    make skip in the isolated one, saying why."""
    shown = format_report(isolated) + "\n" + format_report(in_process)
    assert verdicts(isolated) == verdicts(in_process), shown
    assert [c["name"] for c in isolated["checks"]] == [c["name"] for c in in_process["checks"]], shown
    for check in isolated["checks"]:
        if check["name"] in NOT_CHECKED_ISOLATED:
            assert (check["status"], check["detail"]) == ("skip", NOT_CHECKED_ISOLATED[check["name"]]), shown


def test_a_reference_fmu_checked_isolated_gets_its_verdicts_in_process():
    fmu = reference_fmu(2, "Dahlquist")
    isolated = check_fmu(fmu, GENEROUS_TIME_LIMIT, isolate=True)
    assert isolated["isolated"] == "in a worker process"
    assert "checked isolated in a worker process" in format_report(isolated).splitlines()[0]
    assert_same_verdicts(isolated, check_fmu(fmu, GENEROUS_TIME_LIMIT))
    me_call_sequence = next(c for c in isolated["checks"] if c["name"] == "ME call sequence")
    assert me_call_sequence["status"] == "pass"  # Dahlquist's Model Exchange, through the worker


@pytest.mark.slow
@pytest.mark.parametrize("version, name", [(2, "BouncingBall"), (2, "Feedthrough"), (2, "Resource"), (2, "Stair"),
                                           (2, "VanDerPol"), (3, "Dahlquist"), (3, "BouncingBall"),
                                           (3, "Feedthrough"), (3, "Resource"), (3, "StateSpace"),
                                           (3, "VanDerPol")])
def test_the_reference_fmus_checked_isolated_get_their_verdicts_in_process(version, name):
    fmu = reference_fmu(version, name)
    assert_same_verdicts(check_fmu(fmu, GENEROUS_TIME_LIMIT, isolate=True), check_fmu(fmu, GENEROUS_TIME_LIMIT))


@pytest.mark.slow
def test_binary_variables_whose_getter_is_not_forwarded_are_not_read_and_said_so():
    """Feedthrough (FMI 3.0) has a Binary input and output: fmi3GetBinary is not forwarded, so
    the readable-variables check leaves them out, as an info line, instead of failing them."""
    fmu = reference_fmu(3, "Feedthrough")
    isolated = check_fmu(fmu, GENEROUS_TIME_LIMIT, isolate=True, only=["readable variables"])
    in_process = check_fmu(fmu, GENEROUS_TIME_LIMIT, only=["readable variables"])
    (readable,) = [c for c in isolated["checks"] if c["name"] == "readable variables"]
    assert readable["status"] == verdicts(in_process)["readable variables"], format_report(isolated)
    assert "not read (type Binary, whose getter the isolation proxy does not forward): Binary_input, " \
           "Binary_output" in readable["info"], format_report(isolated)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["AuvPlant_native", "AuvPlant_fmi3", "SpController_native"])
def test_the_native_fmus_checked_isolated_get_their_verdicts_in_process(host_native_fmus, name):
    fmu = host_native_fmus[name]
    assert_same_verdicts(check_fmu(fmu, GENEROUS_TIME_LIMIT, isolate=True), check_fmu(fmu, GENEROUS_TIME_LIMIT))


@pytest.mark.slow
def test_a_python_fmu_checked_isolated_gets_its_verdicts_in_process(project_fmus):
    fmu = project_fmus["SpController"]
    assert_same_verdicts(check_fmu(fmu, GENEROUS_TIME_LIMIT, isolate=True), check_fmu(fmu, GENEROUS_TIME_LIMIT))


@needs_wine
@pytest.mark.slow
@pytest.mark.parametrize("version", [2, 3])
def test_a_reference_fmu_with_only_a_windows_binary_gets_the_verdicts_of_its_linux_build_under_wine(
        tmp_path, version):
    linux_fmu, windows_fmu = windows_build_of_reference_fmu("Dahlquist", version, tmp_path)
    under_wine = check_fmu(windows_fmu, GENEROUS_TIME_LIMIT)  # not asked: a Windows binary runs so
    assert under_wine["isolated"] == "under Wine"
    assert_same_verdicts(under_wine, check_fmu(linux_fmu, GENEROUS_TIME_LIMIT))
    exports = next(c for c in under_wine["checks"] if c["name"] == "binary exports")
    assert exports["detail"].startswith(f"binaries/{isolation.WINDOWS_FOLDERS[f'{version}.0']}/Dahlquist.dll "
                                        f"exports all"), format_report(under_wine)


def test_without_wine_a_windows_only_fmu_is_refused_in_the_line_run_gives(tmp_path, monkeypatch):
    windows_fmu = tmp_path / "Dahlquist.fmu"
    without_linux_binaries(reference_fmu(2, "Dahlquist"), windows_fmu)
    with zipfile.ZipFile(windows_fmu, "a") as archive:  # never loaded: Wine is what is missing
        archive.writestr("binaries/win64/Dahlquist.dll", b"MZ")
    monkeypatch.setattr(isolation, "wine_loader", lambda: None)
    report = check_fmu(windows_fmu, GENEROUS_TIME_LIMIT)
    exports = next(c for c in report["checks"] if c["name"] == "binary exports")
    assert exports["status"] == "fail"
    assert "it has binaries for win64 only" in exports["detail"] and "\n" not in exports["detail"]
    assert exports["detail"].endswith("; Wine would run its Windows binary in an isolation worker, but wine64 is not "
                                      "installed (Debian wine64)")
    behaviour = [c for c in report["checks"] if c["kind"] == "behaviour"]
    assert behaviour and all(c["status"] == "skip" for c in behaviour), format_report(report)


# ------------------------------------------------------------------------------ hostile FMUs
def hostile_fmu(folder, mode, name="Hostile", macros=()):
    """Hostile (FMI 2.0) or Hostile3 whose doStep misbehaves in ``mode`` at its start values
    (from t = 0.5 s): compiled to start in that mode, its modelDescription saying so."""
    description = (TESTS / "fmus" / "c" / f"{name}.xml").read_text()
    start = '<Integer start="0"/>' if name == "Hostile" else 'start="0"\n'
    assert description.count(start) == 1
    description = description.replace(start, start.replace('"0"', f'"{mode}"'))
    return c_fmu_builder()(name, folder / f"mode{mode}", macros=[f"INITIAL_MODE={mode}", *macros],
                           description=description)


@pytest.mark.slow
def test_checked_isolated_the_fmus_binary_is_loaded_by_isolation_workers_only(tmp_path):
    """The binary records the program of every process that loads it: isolated, only the
    isolation worker; in process, the checker's own Python does."""
    fmu = hostile_fmu(tmp_path, 0, macros=["RECORD_LOADERS"])
    loaders = {}
    for how in ("isolated", "in process"):
        record = tmp_path / f"{how}.txt"
        checked = check_command(tmp_path / "scratch", *(["--isolate"] if how == "isolated" else []), fmu,
                                HOSTILE_LOADERS=record)
        assert checked.returncode == 1, checked.stdout + checked.stderr  # Hostile steps before initialization
        loaders[how] = set(record.read_text().split())
    assert loaders["isolated"] == {str(isolation.build_worker())}
    assert str(isolation.build_worker()) not in loaders["in process"] and loaders["in process"]


def check_command(scratch, *arguments, **environment):
    """``orchestrate check`` in a subprocess, its scratch folders (the extracted FMU the workers
    load) in ``scratch``."""
    scratch.mkdir(exist_ok=True)
    return subprocess.run([sys.executable, "-m", "orchestrate", "check", *map(str, arguments)],
                          capture_output=True, text=True, timeout=300,
                          env=dict(os.environ, TMPDIR=str(scratch), **{k: str(v) for k, v in environment.items()}))


@pytest.mark.slow
@pytest.mark.parametrize("mode, said", [
    (EXIT, "isolated FMU 'call_sequence' ended its worker process with exit status 0 (exit() called) in fmi2DoStep"),
    (ABORT, "isolated FMU 'call_sequence' crashed: its worker process was killed by signal 6 (SIGABRT, it aborted) "
            "in fmi2DoStep"),
    (NULL_WRITE, "isolated FMU 'call_sequence' crashed: its worker process was killed by signal 11 (SIGSEGV, an "
                 "invalid memory access) in fmi2DoStep"),
    (SPIN, "isolated FMU 'call_sequence' did not return within the call timeout of 5 s (the worker was killed) in "
           "fmi2DoStep")])
def test_an_fmu_misbehaving_in_do_step_checked_isolated_is_a_finding_naming_what_its_worker_did(tmp_path, mode, said):
    fmu = hostile_fmu(tmp_path, mode)
    scratch = tmp_path / "scratch"
    checked = check_command(scratch, "--isolate", "--time-limit", 10, "--checks", "call-sequence,start-values-kept", fmu)
    assert checked.returncode == 1, checked.stdout + checked.stderr  # one failed check: the call sequence
    (finding,) = [line for line in checked.stdout.splitlines() if line.startswith("  FAIL  call sequence")]
    assert "doStep from t = 0.5 s by 0.01 s returned status fatal: " + said in finding, checked.stdout
    # the check's scratch, and the worker's log in it, are gone: the finding names no file
    assert "output is in" not in checked.stdout and missing_paths(checked.stdout) == []
    assert "  pass  start values kept" in checked.stdout  # what takes no step still runs
    assert "  pass  binary exports" in checked.stdout
    assert processes_mentioning(str(scratch)) == []  # no worker left running
    assert list(scratch.iterdir()) == []


@pytest.mark.slow
def test_an_fmi3_fmu_crashing_in_do_step_checked_isolated_names_fmi3_do_step(tmp_path):
    fmu = hostile_fmu(tmp_path, NULL_WRITE, "Hostile3")
    checked = check_command(tmp_path / "scratch", "--isolate", "--checks", "call-sequence", fmu)
    assert checked.returncode == 1, checked.stdout + checked.stderr
    assert ("returned status fatal: isolated FMU 'call_sequence' crashed: its worker process was killed by signal 11 "
            "(SIGSEGV, an invalid memory access) in fmi3DoStep") in checked.stdout


@pytest.mark.slow
@pytest.mark.parametrize("mode", [EXIT, NULL_WRITE])
def test_a_misbehaving_fmu_fails_the_same_checks_isolated_and_in_process(tmp_path, mode):
    fmu = hostile_fmu(tmp_path, mode)
    isolated, in_process = check_fmu(fmu, GENEROUS_TIME_LIMIT, isolate=True), check_fmu(fmu, GENEROUS_TIME_LIMIT)
    assert_same_verdicts(isolated, in_process)
    assert "fail" in verdicts(isolated).values()


@pytest.mark.parametrize("mode, said", [
    (NULL_WRITE, "crashed: its worker process was killed by signal 11 (SIGSEGV, an invalid memory access)"),
    (EXIT, "ended its worker process with exit status 0 (exit() called)")], ids=["crash", "exit"])
def test_a_model_exchange_fmu_misbehaving_in_its_derivatives_checked_isolated_is_a_finding_naming_what_its_worker_did(
        tmp_path, mode, said):
    """The Reference FMU Dahlquist (FMI 3.0) rebuilt to print a line and then write through a
    null pointer or exit in its derivatives: the Model Exchange call sequence, through the
    worker, fails naming the call, what the worker did and its last output line, as the
    co-simulation checks' findings do, and no file (the worker's log was the check's scratch);
    the checker's process lives on and no worker is left."""
    from test_isolation import dahlquist3_misbehaving_in_derivatives
    fmu = dahlquist3_misbehaving_in_derivatives(mode, tmp_path, from_time=0.0, says="Dahlquist gives up")
    scratch = tmp_path / "scratch"
    checked = check_command(scratch, "--isolate", "--checks", "me-call-sequence", fmu)
    assert checked.returncode == 1, checked.stdout + checked.stderr
    (finding,) = [line for line in checked.stdout.splitlines() if line.startswith("  FAIL  ME call sequence")]
    assert finding.endswith("fmi3GetContinuousStateDerivatives at t = 0 s returned status fatal: isolated FMU "
                            f"'check' {said} in fmi3GetContinuousStateDerivatives; its last output: Dahlquist "
                            "gives up"), checked.stdout
    assert missing_paths(checked.stdout) == []
    assert processes_mentioning(str(scratch)) == []  # no worker left running
    assert list(scratch.iterdir()) == []
