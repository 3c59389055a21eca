"""The compiled stepping kernel (orchestrate/master/kernel/step_loop.c) against the master's Python
loop: the same results file byte for byte, the same rows and error line when an FMU fails or
a value becomes NaN or infinite, for each fixed-step scheme."""

import subprocess

import pytest

from conftest import FAILING, GAIN, parameter_bindings_xml, write_ssd
from orchestrate.master import loop as master
from orchestrate.master import kernel
from auv_cosim.systems import write_auv_ssp
from orchestrate import compiled
from orchestrate.errors import OrchestrateError
from orchestrate.master import FmuFailed, simulate
from orchestrate.master.plan import make_plan
from orchestrate.master.schemes import SCHEMES as COUPLING_SCHEMES
from orchestrate.results import file_writer, read_results
from orchestrate.ssp.reader import open_system

ACCUMULATOR = [("u", "input", "m/s"), ("x", "output", "m")]
RAMP = [("s", "output", "m")]
#: The fixed-step schemes of the registry: the kernel runs their points.
SCHEMES = [scheme.name for scheme in COUPLING_SCHEMES if scheme.own_loop is None]

pytestmark = pytest.mark.skipif(not kernel.available(), reason=f"{kernel.unavailable_reason()}")


def run(folder, loop, results, **options):
    """(results file bytes, the FmuFailed message or None) of one run with ``loop``."""
    message = None
    with open_system(folder) as system:
        plan = make_plan(system, **options)
        writer = file_writer(results)
        try:
            simulate(plan, writer, loop=loop)
        except FmuFailed as error:
            message = (str(error), error.time)
        finally:
            writer.close()
    return results.read_bytes(), message


def both_loops(folder, tmp_path, **options):
    """Run with the Python loop and the kernel; assert the same file and error; return them."""
    python = run(folder, "python", tmp_path / "python.csv", **options)
    compiled = run(folder, "compiled", tmp_path / "compiled.csv", **options)
    assert compiled[0] == python[0]
    assert compiled[1] == python[1]
    return python


@pytest.fixture
def open_chain(tmp_path, toy_fmus):
    """ramp -> gain (feedthrough) -> accumulator, with a transformation on the second link."""
    bindings = parameter_bindings_xml(inline=[("chain", {"ramp.slope": 1.5, "gain.k": 3.0})])
    return write_ssd(tmp_path / "chain", toy_fmus,
                     {"ramp": ("Ramp", RAMP), "gain": ("Gain", GAIN), "acc": ("Accumulator", ACCUMULATOR)},
                     [("ramp.s", "gain.u"), ("gain.y", "acc.u", 0.7, 0.1)],
                     experiment=(0.0, 3.0, 0.1), system_bindings=bindings)


@pytest.mark.parametrize("algorithm", SCHEMES)
def test_kernel_writes_the_python_loops_results_byte_for_byte(open_chain, tmp_path, algorithm):
    data, error = both_loops(open_chain, tmp_path, algorithm=algorithm)
    assert error is None and data.count(b"\n") == 32


@pytest.mark.parametrize("algorithm", SCHEMES)
def test_kernel_equals_python_with_feedback_fmi3_and_an_output_interval(tmp_path, toy_fmus, algorithm):
    """x' = k x through the C FMI 3 gain: the kernel's FMI 3 calls, rows every 3rd point."""
    bindings = parameter_bindings_xml(inline=[("decay", {"gain.k": -0.5, "acc.x0": 2.0})])
    folder = write_ssd(tmp_path / "feedback", toy_fmus,
                       {"acc": ("Accumulator", ACCUMULATOR), "gain": ("Gain3", GAIN)},
                       [("acc.x", "gain.u"), ("gain.y", "acc.u")],
                       experiment=(0.0, 2.0, 0.1), system_bindings=bindings)
    data, _ = both_loops(folder, tmp_path, algorithm=algorithm, output_interval=0.3)
    columns, rows = read_results(tmp_path / "compiled.csv")
    assert list(rows[:, 0]) == [k * 0.1 for k in (0, 3, 6, 9, 12, 15, 18, 20)]


def test_kernel_runs_blocks_longer_than_its_row_buffer(tmp_path, toy_fmus):
    bindings = parameter_bindings_xml(inline=[("chain", {"ramp.slope": 1.5, "gain.k": 3.0})])
    folder = write_ssd(tmp_path / "long", toy_fmus, {"ramp": ("Ramp", RAMP), "gain": ("Gain3", GAIN)},
                       [("ramp.s", "gain.u")], experiment=(0.0, 2.5, 0.001), system_bindings=bindings)
    data, _ = both_loops(folder, tmp_path)
    assert data.count(b"\n") == 1 + 2501 > 2 * kernel.BLOCK_ROWS


def test_short_auv_runs_are_bit_identical(tmp_path, project_fmus):
    ssp = write_auv_ssp("auv_sp", project_fmus, tmp_path / "auv_sp.ssp")
    data, error = both_loops(ssp, tmp_path, stop_time=3.0)
    assert error is None and data.count(b"\n") == 302


@pytest.mark.slow
def test_short_native_auv_runs_are_bit_identical(tmp_path):
    from auv_cosim.native_build import build_native_fmus
    fmus = {name.rsplit("_", 1)[0]: path for name, path in build_native_fmus(
        tmp_path / "fmu", fmi_versions=(3,), names=["AuvPlant", "SpController"]).items()}
    ssp = write_auv_ssp("auv_sp", fmus, tmp_path / "auv_sp_fmi3.ssp")
    for algorithm in SCHEMES:
        data, error = both_loops(ssp, tmp_path, stop_time=20.0, algorithm=algorithm)
        assert error is None and data.count(b"\n") == 2002


# ------------------------------------------------------------------------------ failures
@pytest.mark.parametrize("algorithm", SCHEMES)
def test_failing_fmu_leaves_rows_up_to_3_s_and_the_same_error(tmp_path, toy_fmus, capfd, algorithm):
    folder = write_ssd(tmp_path / "failing", toy_fmus,
                       {"failing": ("Failing", FAILING), "gain": ("Gain", GAIN)},
                       [("failing.y", "gain.u")], experiment=(0.0, 10.0, 0.5))
    _, (message, time) = both_loops(folder, tmp_path, algorithm=algorithm)
    assert message.startswith("FMU 'failing': fmi2DoStep returned fmi2Error at t = 3 s")
    assert time == 3.0
    _, rows = read_results(tmp_path / "compiled.csv")
    assert list(rows[:, 0]) == [0.5 * k for k in range(7)]
    # the FMU's log, printed while the kernel runs, is there for each loop
    assert capfd.readouterr().err.count("[failing] Error: fmi2DoStep: failing on purpose") == 2


def test_a_discarded_step_is_reported_as_by_python(tmp_path, toy_fmus):
    bindings = parameter_bindings_xml(inline=[("discard", {"failing.fail_status": 2, "failing.fail_time": 1.0})])
    folder = write_ssd(tmp_path / "discard", toy_fmus, {"failing": ("Failing", FAILING)}, [],
                       experiment=(0.0, 10.0, 0.5), system_bindings=bindings)
    _, (message, _) = both_loops(folder, tmp_path)
    assert "FMU 'failing': fmi2DoStep returned fmi2Discard at t = 1 s" in message


@pytest.mark.parametrize("algorithm", SCHEMES)
def test_non_finite_output_moved_stops_both_loops_alike(tmp_path, toy_fmus, algorithm):
    """s = 1e308 t is inf at t = 2 s, found when moved to the gain; in Gauss-Seidel the ramp
    steps first and its s(2 s) is moved at t = 1 s."""
    bindings = parameter_bindings_xml(inline=[("huge", {"ramp.slope": 1e308, "gain.k": 0.5})])
    folder = write_ssd(tmp_path / "overflow", toy_fmus, {"ramp": ("Ramp", RAMP), "gain": ("Gain", GAIN)},
                       [("ramp.s", "gain.u")], experiment=(0.0, 5.0, 1.0), system_bindings=bindings)
    _, (message, time) = both_loops(folder, tmp_path, algorithm=algorithm)
    expected = 1.0 if algorithm == "gauss-seidel" else 2.0
    assert time == expected and f"'s' is inf at t = {expected:g} s" in message


def test_value_overflowing_through_its_transformation_is_named(tmp_path, toy_fmus):
    bindings = parameter_bindings_xml(inline=[("huge", {"ramp.slope": 1e308})])
    folder = write_ssd(tmp_path / "transform", toy_fmus, {"ramp": ("Ramp", RAMP), "gain": ("Gain", GAIN)},
                       [("ramp.s", "gain.u", 10.0, 0.0)], experiment=(0.0, 5.0, 1.0),
                       system_bindings=bindings)
    _, (message, time) = both_loops(folder, tmp_path)
    assert message == ("FMU 'ramp': 's' = 1e+308 overflows to inf through its connection's unit "
                       "conversion and transformation at t = 1 s") and time == 1.0


def test_non_finite_recorded_output_keeps_its_row(tmp_path, toy_fmus):
    """An output connected to nothing is found non-finite when recorded; that row is kept."""
    bindings = parameter_bindings_xml(inline=[("huge", {"ramp.slope": 1e308})])
    folder = write_ssd(tmp_path / "recorded", toy_fmus, {"ramp": ("Ramp", RAMP)}, [],
                       experiment=(0.0, 5.0, 1.0), system_bindings=bindings)
    _, (message, _) = both_loops(folder, tmp_path)
    assert message == "FMU 'ramp': 's' is inf at t = 2 s"
    _, rows = read_results(tmp_path / "compiled.csv")
    assert list(rows[:, 0]) == [0.0, 1.0, 2.0]


# ------------------------------------------------------------------------------ selection, build
def test_the_loop_is_chosen_automatically(open_chain, monkeypatch):
    with open_system(open_chain) as system:
        plan = make_plan(system)
    assert master.use_compiled_loop(plan)
    monkeypatch.setenv("ORCHESTRATE_LOOP", "python")
    assert not master.use_compiled_loop(plan)
    assert master.use_compiled_loop(plan, "compiled")
    with pytest.raises(OrchestrateError, match="unknown loop"):
        master.use_compiled_loop(plan, "fortran")


def test_without_a_compiler_the_python_loop_runs(open_chain, tmp_path, monkeypatch):
    monkeypatch.setattr(kernel.LIBRARY, "_loaded", None)  # restored after the test
    monkeypatch.setattr(kernel.LIBRARY, "_unavailable", None)
    monkeypatch.setenv("CC", str(tmp_path / "no-such-compiler"))
    monkeypatch.setenv("PATH", str(tmp_path))
    assert not kernel.available() and "no C compiler" in kernel.unavailable_reason()
    with open_system(open_chain) as system:
        plan = make_plan(system)
    assert not master.use_compiled_loop(plan)
    with pytest.raises(OrchestrateError, match="no C compiler"):
        master.use_compiled_loop(plan, "compiled")
    data, error = run(open_chain, "auto", tmp_path / "auto.csv")
    assert error is None and data.count(b"\n") == 32


def test_iterated_algebraic_loops_stay_in_python(tmp_path, toy_fmus):
    bindings = parameter_bindings_xml(inline=[("loop", {"g1.k": 0.5, "g1.b": 1.0, "g2.k": 0.4, "g2.b": 2.0})])
    folder = write_ssd(tmp_path / "loop", toy_fmus, {"g1": ("Gain", GAIN), "g2": ("Gain", GAIN)},
                       [("g1.y", "g2.u"), ("g2.y", "g1.u")], experiment=(0.0, 0.3, 0.1),
                       system_bindings=bindings)
    with open_system(folder) as system:
        plan = make_plan(system, iterate_loops=True)
        assert not master.use_compiled_loop(plan)
        with pytest.raises(OrchestrateError, match="does not iterate"):
            master.use_compiled_loop(plan, "compiled")
        # without iteration, Jacobi runs a loop as a one-step delay: the kernel can
        assert master.use_compiled_loop(make_plan(system, algorithm="jacobi"))


def test_the_adaptive_scheme_refuses_the_compiled_loop_instead_of_running_python(open_chain):
    """ORCHESTRATE_LOOP=compiled (or loop="compiled") asks for the kernel: a scheme that
    chooses its steps in Python says so rather than running in Python unasked."""
    with open_system(open_chain) as system:
        plan = make_plan(system, algorithm="adaptive")
    assert not master.use_compiled_loop(plan)
    with pytest.raises(OrchestrateError, match="adaptive scheme chooses its steps in Python"):
        master.use_compiled_loop(plan, "compiled")


def test_kernel_compiles_without_a_warning(tmp_path):
    result = subprocess.run([kernel.compiler(), *kernel.FLAGS, str(kernel.SOURCE), "-o",
                             str(tmp_path / "step_loop.so")], capture_output=True, text=True)
    assert result.returncode == 0 and result.stderr == ""


def test_kernel_build_is_cached_per_source_flags_and_compiler(tmp_path, monkeypatch):
    monkeypatch.setenv("ORCHESTRATE_BUILD_DIR", str(tmp_path))
    built = kernel.build()
    assert built.is_file() and built.parent == tmp_path / "kernel"
    first = built.stat().st_mtime_ns

    def no_compiler(*arguments, **options):
        raise AssertionError("the cached kernel was compiled again")
    monkeypatch.setattr(compiled.subprocess, "run", no_compiler)
    assert kernel.build() == built and built.stat().st_mtime_ns == first
    # other flags (or another compiler, or an edited source) make another library
    monkeypatch.setattr(kernel, "FLAGS", (*kernel.FLAGS, "-DOTHER"))
    assert kernel.library_path(kernel.compiler()) != built
    assert kernel.library_path("/usr/bin/other-cc") != built
    with pytest.raises(AssertionError, match="compiled again"):
        kernel.build()
