"""The edges of the number types (docs/guarantees.md): a value is checked against its FMI type
before it crosses into an FMU, times must be representable at the step, and step counts
must be in range; each refusal names the reason."""

from types import SimpleNamespace

import numpy as np
import pytest

from conftest import FAILING, GAIN, gain_system, write_ssd
from orchestrate.cli import main
from orchestrate.errors import OrchestrateError
from orchestrate.master import kernel
from orchestrate.master.plan import make_plan
from orchestrate.results import read_results
from orchestrate.ssp.reader import open_system

INT32_MAX = 2 ** 31 - 1
EXPERIMENT = {"parameter_set": None, "stop_time": 5.0, "step_size": 0.5, "output_interval": None,
              "application": None, "metric_options": {}, "metrics": []}


@pytest.fixture
def failing(tmp_path, toy_fmus):
    """The C FMU 'Failing': fmi2DoStep returns the Integer parameter fail_status from t = 3 s."""
    return write_ssd(tmp_path / "failing", toy_fmus, {"failing": ("Failing", FAILING)}, [],
                     experiment=(0.0, 5.0, 0.5))


def test_an_integer_sweep_value_above_int32_is_refused_not_truncated(tmp_path, failing):
    pytest.importorskip("pyarrow")
    from orchestrate.sweep.runner import run_one, run_sweep
    # 2^32 + 2 reaches a C int as 2: fmi2Discard from t = 3 s, recorded as 4294967298
    as_truncated = run_one(str(failing), EXPERIMENT, {"failing.fail_status": 2})
    assert as_truncated["status"] == "diverged" and "fmi2Discard at t = 3 s" in as_truncated["error"]
    refused = run_one(str(failing), EXPERIMENT, {"failing.fail_status": 2 ** 32 + 2})
    assert refused["status"] == "failed" and refused["time_reached"] is None
    assert ("run parameter 'failing.fail_status': 4294967298 is outside the range of the Integer "
            f"variable 'fail_status' (-2147483648 .. {INT32_MAX})") in refused["error"]
    study = tmp_path / "study.toml"
    study.write_text(f'stop_time = 5.0\nstep_size = 0.5\n[parameters]\n'
                     f'"failing.fail_status" = {{ values = [0, {2 ** 32 + 2}] }}\n')
    with pytest.raises(OrchestrateError, match=r"value 4294967298: 4294967298 is outside the range of the "
                                               r"Integer variable 'fail_status'"):
        run_sweep(failing, study, workers=1, output=tmp_path / "sweep")
    assert not (tmp_path / "sweep").exists()
    # the largest int32 goes through unchanged
    assert run_one(str(failing), EXPERIMENT, {"failing.fail_status": INT32_MAX})["status"] == "failed"


def test_seeds_running_past_int32_are_refused_before_any_run(tmp_path, failing):
    pytest.importorskip("pyarrow")
    from orchestrate.sweep.runner import run_sweep
    study = tmp_path / "seeds.toml"
    study.write_text(f'stop_time = 5.0\nstep_size = 0.5\n[sampling]\nmethod = "random"\nruns = 10\n'
                     f'[parameters]\n"failing.fail_status" = {{ seeds_from = {INT32_MAX - 5} }}\n')
    with pytest.raises(OrchestrateError, match=f"seed: {INT32_MAX + 4} is outside the range"):
        run_sweep(failing, study, workers=1, output=tmp_path / "sweep")


@pytest.mark.parametrize("options, message", [
    # unrefused, this grid would write 1001 rows with 81 distinct time stamps
    (["--start-time", "1e15", "--stop-time", "1000000000000010", "--step-size", "0.01"],
     "step size 0.01 is too fine for times up to 1000000000000010.0 s: doubles there are 0.125 s apart"),
    (["--stop-time", "1e308"], "step size 0.5 is too fine for times up to 1e+308 s"),
    (["--step-size", "5e-324"], "step size 5e-324 is too fine for times up to 5.0 s"),
    # 2^63 steps of 1 s: the compiled loop's counter would never reach the end
    (["--stop-time", "9.223372036854775807e18", "--step-size", "1"], "step size 1.0 is too fine"),
    (["--output-interval", "1e308"], "output interval 1e+308 is more than 9007199254740992 steps of 0.5"),
    (["--algorithm", "adaptive", "--min-step", "1e-300"], "minimum step 1e-300 is too fine"),
], ids=["start 1e15", "stop 1e308", "step 5e-324", "2^63 steps", "interval 1e308", "adaptive min step"])
def test_times_that_doubles_cannot_resolve_are_refused_with_the_reason(capsys, tmp_path, toy_fmus, options,
                                                                      message):
    gain = write_ssd(tmp_path / "gain", toy_fmus, {"a": ("Gain", GAIN)}, [], experiment=(0.0, 5.0, 0.5))
    code = main(["run", str(gain), "--no-plot", "--output", str(tmp_path / "out"), *options])
    err = capsys.readouterr().err
    assert code == 1 and len(err.strip().splitlines()) == 1 and message in err, err
    assert not (tmp_path / "out").exists()


def test_a_late_start_the_doubles_resolve_runs_on_exact_distinct_points(capsys, tmp_path, toy_fmus):
    folder = gain_system(tmp_path / "late", toy_fmus)
    start, step = 1e6, 0.01  # doubles 1.2e-10 s apart: 1.2e-8 of a step
    code = main(["run", str(folder), "--no-plot", "--output", str(tmp_path / "out"), "--start-time",
                 repr(start), "--stop-time", repr(start + 10.0), "--step-size", repr(step)])
    assert code == 0, capsys.readouterr().err
    _, data = read_results(tmp_path / "out" / "results.csv")
    assert len(data) == 1001 and len(np.unique(data[:, 0])) == 1001
    assert np.array_equal(data[:, 0], start + np.arange(1001) * step)


def test_the_compiled_loop_refuses_a_step_count_it_cannot_count_to():
    plan = SimpleNamespace(steps=2 ** 63, start_time=0.0, step_size=1.0, record_every=1)
    with pytest.raises(OrchestrateError, match="9223372036854775808 steps: the compiled loop runs 0 .. "):
        kernel.CompiledLoop(plan, [], [], [])


def test_a_parameter_set_value_is_checked_against_its_type(tmp_path, toy_fmus):
    from conftest import parameter_bindings_xml
    # a unit conversion can carry a finite value past the largest double
    units = ('<ssd:Units><ssc:Unit name="huge"><ssc:BaseUnit s="1" factor="1e300"/></ssc:Unit></ssd:Units>')
    bindings = parameter_bindings_xml(inline=[("base", {"failing.fail_time": 1e10})]).replace(
        '<ssv:Real value="10000000000.0"/>', '<ssv:Real value="1e10" unit="huge"/>')
    folder = write_ssd(tmp_path / "overflow", toy_fmus, {"failing": ("Failing", FAILING)}, [],
                       experiment=(0.0, 5.0, 0.5), system_bindings=bindings, units=units)
    with open_system(folder) as system, pytest.raises(OrchestrateError, match="inf is not a finite Real value "
                                                                              "for 'fail_time'"):
        make_plan(system)
