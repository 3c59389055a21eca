"""pythonfmu 0.7.0's binary reads freed memory when a process that loaded it exits, which now
and then makes glibc abort that process ("corrupted double-linked list") after all its work is
done. orchestrate.python_fmu.exit_guard clears the state while it is valid; these tests pin the bug and the
cure under valgrind, which sees every read of freed memory, not only the unlucky ones."""

import re
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from orchestrate.python_fmu.exit_guard import loaded_fmu_binaries

HOST = Path(__file__).parent / "exit_host" / "ctypes_host.py"
REPOSITORY = Path(__file__).parents[1]

PLAIN_PYTHONFMU_SCRIPT = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class Plain(Fmi2Slave):
    """A pythonfmu FMU that knows nothing of this project."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.y = 1.0
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        return True
'''


@pytest.fixture(scope="module")
def plain_pythonfmu_fmu(tmp_path_factory):
    from orchestrate.fmi.pythonfmu_build import build_python_fmu
    folder = tmp_path_factory.mktemp("plain")
    script = folder / "Plain.py"
    script.write_text(textwrap.dedent(PLAIN_PYTHONFMU_SCRIPT))
    return build_python_fmu(script, folder)


def freed_memory_reads_at_exit(fmu, host_mode):
    """Run the ctypes host on ``fmu`` under valgrind; the number of valgrind errors raised in
    finalizePythonInterpreter (pythonfmu's library destructor)."""
    if shutil.which("valgrind") is None:
        pytest.fail("valgrind is needed (Debian package valgrind; `make test` installs it)")
    result = subprocess.run(
        ["valgrind", "--error-limit=no", sys.executable, str(HOST), str(fmu), host_mode],
        capture_output=True, text=True, timeout=600,
        env={"PATH": "/usr/bin:/bin", "PYTHONMALLOC": "malloc", "PYTHONPATH": str(REPOSITORY)})
    assert result.returncode == 0, result.stderr[-3000:]
    # valgrind separates its reports with a line holding only its "==pid==" prefix
    reports = re.split(r"^==\d+== *$", result.stderr, flags=re.MULTILINE)
    return sum("finalizePythonInterpreter" in report for report in reports)


@pytest.mark.slow
def test_a_pythonfmu_binary_reads_freed_memory_at_exit_when_nobody_guards_it(plain_pythonfmu_fmu):
    """The control: if this ever fails, pythonfmu has fixed its destructor and the guard can go."""
    assert freed_memory_reads_at_exit(plain_pythonfmu_fmu, "plain") >= 1


@pytest.mark.slow
def test_a_guarded_host_exits_cleanly_with_any_pythonfmu_fmu(plain_pythonfmu_fmu):
    assert freed_memory_reads_at_exit(plain_pythonfmu_fmu, "guarded") == 0


@pytest.mark.slow
def test_the_project_fmus_guard_an_unguarded_host(toy_fmus):
    # Gain is a TableSlave like AuvPlant and the controllers; the host does nothing special
    assert freed_memory_reads_at_exit(toy_fmus["Gain"], "plain") == 0


MAPS = """\
7f0000000000-7f0000001000 r--p 00000000 08:01 11 /tmp/x/binaries/linux64/Plant.so
7f0000001000-7f0000005000 r-xp 00001000 08:01 11 /tmp/x/binaries/linux64/Plant.so
7f0000005000-7f0000006000 rw-p 00005000 08:01 11 /tmp/x/binaries/linux64/Plant.so
7f1000000000-7f1000002000 r-xp 00000000 08:01 12 /tmp/gone/binaries/linux64/Ctrl.so (deleted)
7f2000000000-7f2000003000 r-xp 00000000 08:01 13 /usr/lib/x86_64-linux-gnu/libm.so.6
7f3000000000-7f3000001000 rw-p 00000000 00:00 0
7ffc00000000-7ffc00021000 rw-p 00000000 00:00 0 [stack]
"""


def test_only_fmu_binaries_are_found_each_with_its_whole_address_range():
    assert loaded_fmu_binaries(MAPS) == {
        "/tmp/x/binaries/linux64/Plant.so": (0x7f0000000000, 0x7f0000006000),
        "/tmp/gone/binaries/linux64/Ctrl.so": (0x7f1000000000, 0x7f1000002000),
    }


def test_install_after_one_load_looks_at_that_binary_only_and_at_each_binary_once(monkeypatch):
    """Hundreds of FMUs loaded one after another: each install opens the binary just loaded,
    never the earlier ones again (all of them per load would make loading quadratic)."""
    import ctypes

    from orchestrate.python_fmu import exit_guard as guard
    assert loaded_fmu_binaries(MAPS, only="/tmp/gone/binaries/linux64/Ctrl.so") == {
        "/tmp/gone/binaries/linux64/Ctrl.so": (0x7f1000000000, 0x7f1000002000)}
    opened = []

    def no_finalizer(path, mode):
        opened.append(path)
        raise OSError("not a pythonfmu binary")
    monkeypatch.setattr(guard, "_maps_text", lambda: MAPS)
    monkeypatch.setattr(guard, "_finalizers", {})
    monkeypatch.setattr(guard, "_examined", {})
    monkeypatch.setattr(ctypes, "CDLL", no_finalizer)
    guard.remember_pythonfmu_binaries(only="/tmp/x/binaries/linux64/Plant.so")
    guard.remember_pythonfmu_binaries(only="/tmp/x/binaries/linux64/Plant.so")
    guard.remember_pythonfmu_binaries()
    assert opened == ["/tmp/x/binaries/linux64/Plant.so", "/tmp/gone/binaries/linux64/Ctrl.so"]


def test_at_exit_only_the_finalizers_resolved_at_install_of_binaries_still_mapped_are_called(monkeypatch):
    """The handler may run while another thread's dlclose holds the loader's lock (INTO-CPS
    Maestro unloading two pythonfmu FMUs hung so): it must not call the loader, and a binary
    unloaded since install has no function to call any more."""
    import ctypes

    from orchestrate.python_fmu import exit_guard as guard
    called = []
    monkeypatch.setattr(guard, "_finalizers", {
        "/tmp/x/binaries/linux64/Plant.so": (0x7f0000000000, 0x7f0000006000, lambda: called.append("Plant")),
        "/tmp/y/binaries/linux64/Unloaded.so": (0x7f5000000000, 0x7f5000001000, lambda: called.append("Unloaded")),
        "/tmp/gone/binaries/linux64/Ctrl.so": (0x7f1000000000, 0x7f1000001000, lambda: called.append("moved"))})
    monkeypatch.setattr(guard, "_maps_text", lambda: MAPS)

    def no_loader(*arguments, **keywords):
        raise AssertionError("the exit handler called the dynamic loader")
    monkeypatch.setattr(ctypes, "CDLL", no_loader)
    assert guard.release_pythonfmu_states() == ["/tmp/x/binaries/linux64/Plant.so"]
    assert called == ["Plant"]


def test_an_interpreter_a_host_embeds_installs_no_exit_handler(monkeypatch):
    from orchestrate.python_fmu import exit_guard as guard
    monkeypatch.setattr(guard.sys, "orig_argv", [])
    monkeypatch.setattr(guard, "_installed", False)
    monkeypatch.setattr(guard, "remember_pythonfmu_binaries", lambda: pytest.fail("resolved in an embedded interpreter"))
    monkeypatch.setattr(guard.atexit, "register", lambda handler: pytest.fail("registered in an embedded interpreter"))
    guard.install()
