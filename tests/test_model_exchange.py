"""Model Exchange in the master (orchestrate.master.model_exchange): the Reference FMUs in ME
through `orchestrate run` agree with fmpy's own ME simulation at the same tolerance, events
at the same times; connected ME FMUs are one ODE equal to an independent scipy solution;
an algebraic loop among them is named; ME beside co-simulation runs with the ME part held
over each communication step; and bad input ends in one line."""

import math
import re

import fmpy
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import orchestrate
from orchestrate import api
from c_fixtures import build_c_fixture
from conftest import run_cli, write_ssd
from orchestrate import paths
from orchestrate.errors import OrchestrateError

CORPUS = paths.reference_fmus_dir()
needs_corpus = pytest.mark.skipif(not CORPUS.is_dir(), reason=f"no Reference FMUs corpus at {CORPUS} "
                                                              f"(set {paths.REFERENCE_FMUS_VARIABLE})")
LAG = [("u", "input"), ("x", "output"), ("y", "output")]
TOLERANCE = 1e-6
#: the master's and fmpy's CVODE differ in where they stop (the master at every point and
#: time event, fmpy past them): each solution is within its global error of the truth, a few
#: hundred times the relative tolerance on these models
AGREEMENT = 300


@pytest.fixture(scope="module")
def lags(tmp_path_factory):
    folder = tmp_path_factory.mktemp("lags")
    return {name: build_c_fixture(name, folder) for name in ("LagME2", "LagME2_nan_derivative", "Lag2")}



def results(folder):
    import csv
    with open(folder / "results.csv", newline="") as file:
        reader = csv.reader(file)
        names = next(reader)
        values = np.array([[float(cell) for cell in row] for row in reader])
    return {name: values[:, i] for i, name in enumerate(names)}


# ------------------------------------------------------------------------------ Reference FMUs
@needs_corpus
@pytest.mark.parametrize("version", ["fmi2", "fmi3"])
@pytest.mark.parametrize("model", ["BouncingBall", "VanDerPol", "Dahlquist", "Stair"])
def test_reference_fmu_in_model_exchange_matches_fmpy_at_the_same_tolerance(tmp_path, version, model):
    path = CORPUS / version / f"{model}.fmu"
    step = float(fmpy.read_model_description(str(path)).defaultExperiment.stepSize)
    run = orchestrate.run(path, output=tmp_path, interface="ModelExchange", relative_tolerance=TOLERANCE)
    assert run.status in ("ok", "terminated"), run.error
    ours = results(tmp_path)
    theirs = fmpy.simulate_fmu(str(path), fmi_type="ModelExchange", relative_tolerance=TOLERANCE,
                               output_interval=step)
    # fmpy writes an event's time twice (before and after): its rows at our points are the last
    regular = np.r_[np.diff(theirs["time"]) > 1e-12, True]
    reference = theirs[regular]
    at = np.searchsorted(reference["time"], ours["time"] - 1e-9)
    assert np.allclose(reference["time"][at], ours["time"], rtol=0, atol=1e-9)
    for name in (n for n in theirs.dtype.names if n != "time"):
        column = f"{model}.{name}"
        expected = reference[name][at]
        bound = AGREEMENT * TOLERANCE * (1 + np.max(np.abs(expected)))
        assert np.max(np.abs(ours[column] - expected)) <= bound, name
    reached = ours["time"][-1]
    fmpy_events = [t for t, dt in zip(theirs["time"][:-1], np.diff(theirs["time"])) if dt <= 1e-12 and t <= reached]
    our_events = [t for t in run.statistics["event_times"] if t <= reached]
    assert len(our_events) == len(fmpy_events)
    assert np.allclose(our_events, fmpy_events, rtol=0, atol=AGREEMENT * TOLERANCE)
    if model == "Stair":  # a time event every second: exact, whatever the tolerance
        assert our_events == [float(k) for k in range(1, len(our_events) + 1)]
    if model == "BouncingBall":
        assert len(our_events) >= 5


@needs_corpus
@pytest.mark.parametrize("tolerance", [1e-5, 1e-8])
def test_dahlquist_in_model_exchange_is_the_exponential_within_its_tolerance(tmp_path, tolerance):
    """x' = -k x, x(0) = 1, k = 1: x = exp(-t), the truth, not another solver."""
    run = orchestrate.run(CORPUS / "fmi2" / "Dahlquist.fmu", output=tmp_path, interface="ModelExchange",
                          relative_tolerance=tolerance)
    assert run.ok
    ours = results(tmp_path)
    assert np.max(np.abs(ours["Dahlquist.x"] - np.exp(-ours["time"]))) <= 30 * tolerance


@needs_corpus
def test_an_fmu_with_both_interfaces_is_co_simulated_unless_model_exchange_is_chosen(tmp_path, capsys):
    path = CORPUS / "fmi2" / "BouncingBall.fmu"
    with api.planned(path) as plan:
        assert plan.model_exchange is None
    with api.planned(path, interface="ModelExchange") as plan:
        assert plan.model_exchange.components == ["BouncingBall"]
    code, out, err = run_cli(capsys, "run", path, "--interface", "ModelExchange", "--output", tmp_path / "me",
                             "--no-plot", "--relative-tolerance", "1e-7")
    assert code == 0, err
    assert (tmp_path / "me" / "results.csv").is_file()


# ------------------------------------------------------------------------------ connected ME FMUs
def lag_chain(folder, lags, reverse=False):
    """A -> B -> C through the lags' outputs y = x + k u (feedthrough), and B's state back to A:
    the order the derivatives need is B.x -> A.u, A.y -> B.u, B.y -> C.u; ``reverse`` lists the
    connections the other way round in the SSD, so only the master's ordering gets it right."""
    connections = [("B.x", "A.u"), ("A.y", "B.u"), ("B.y", "C.u")]
    return write_ssd(folder, {"LagME2": lags["LagME2"]}, {name: ("LagME2", LAG) for name in "ABC"},
                     connections[::-1] if reverse else connections, experiment=(0, 2, 0.05),
                     implementations={name: "ModelExchange" for name in "ABC"})


CHAIN = {"A.k": 0.5, "A.T": 0.2, "A.x0": 1.0, "B.k": 2.0, "B.T": 0.3, "B.x0": -0.5, "C.k": 1.0, "C.T": 0.05,
         "C.x0": 0.0}


def chain_truth(times):
    """The chain's ODE from the lag's equations, solved by scipy at rtol 1e-12."""
    p = CHAIN

    def rhs(t, x):
        xa, xb, xc = x
        ua = xb
        ub = xa + p["A.k"] * ua
        uc = xb + p["B.k"] * ub
        return [(ua - xa) / p["A.T"], (ub - xb) / p["B.T"], (uc - xc) / p["C.T"]]
    solution = solve_ivp(rhs, (times[0], times[-1]), [p["A.x0"], p["B.x0"], p["C.x0"]], t_eval=times,
                         rtol=1e-12, atol=1e-14, method="LSODA")
    return solution.y


@pytest.mark.parametrize("reverse", [False, True])
def test_connected_model_exchange_fmus_are_one_ode_equal_to_scipy(tmp_path, lags, reverse):
    system = lag_chain(tmp_path / "ssp", lags, reverse)
    run = orchestrate.run(system, output=tmp_path / "out", start_values=CHAIN, relative_tolerance=1e-9,
                          variables=["A.x", "B.x", "C.x"])
    assert run.ok, run.error
    ours = results(tmp_path / "out")
    truth = chain_truth(ours["time"])
    for i, name in enumerate("ABC"):
        assert np.max(np.abs(ours[f"{name}.x"] - truth[i])) <= 1e-6, name


def test_an_algebraic_loop_among_model_exchange_fmus_is_named(tmp_path, lags):
    system = write_ssd(tmp_path, {"LagME2": lags["LagME2"]}, {name: ("LagME2", LAG) for name in "AB"},
                       [("A.y", "B.u"), ("B.y", "A.u")], experiment=(0, 1, 0.1))
    with pytest.raises(OrchestrateError) as refused:
        with api.planned(system):
            pass
    message = str(refused.value)
    assert "algebraic loop among the Model Exchange components" in message
    assert "A.y -> B.u" in message and "\n" not in message


def test_model_exchange_beside_co_simulation_holds_its_inputs_over_each_step(tmp_path, lags):
    """A: the co-simulation lag (exact over a step), B: the ME lag fed by A's y, held over each
    communication step; B is then the exact lag response to a staircase, computed here."""
    system = write_ssd(tmp_path / "ssp", {"Lag2": lags["Lag2"], "LagME2": lags["LagME2"]},
                       {"A": ("Lag2", LAG), "B": ("LagME2", LAG)}, [("A.y", "B.u")], experiment=(0, 1, 0.1))
    run = orchestrate.run(system, output=tmp_path / "out", relative_tolerance=1e-10, loop="auto")
    assert run.ok, run.error
    ours = results(tmp_path / "out")
    t, h, T = ours["time"], 0.1, 0.3
    ya = 1 + (0.5 - 1) * np.exp(-t / T) + 2 * 1.0  # A: x -> u = 1 from x0 = 0.5, y = x + k u
    xb = [0.5]
    for k in range(len(t) - 1):
        xb.append(ya[k] + (xb[-1] - ya[k]) * math.exp(-h / T))
    assert np.max(np.abs(ours["B.x"] - np.array(xb))) <= 1e-7
    with pytest.raises(OrchestrateError, match="does not integrate Model Exchange"):
        orchestrate.run(system, output=tmp_path / "compiled", loop="compiled")


# ------------------------------------------------------------------------------ bad input
def test_a_model_exchange_only_fmu_runs_the_same_path_and_refuses_schemes_that_cannot_apply(tmp_path, lags, capsys):
    path = lags["LagME2"]
    code, out, err = run_cli(capsys, "run", path, "--output", tmp_path / "ok", "--no-plot")
    assert code == 0, err
    ours = results(tmp_path / "ok")
    assert np.allclose(ours["LagME2.x"], 1 - 0.5 * np.exp(-ours["time"] / 0.3), atol=1e-5)
    for algorithm in ("jacobi", "adaptive", "gauss-seidel"):
        code, out, err = run_cli(capsys, "run", path, "--algorithm", algorithm, "--output", tmp_path / algorithm)
        assert code != 0
        assert f"--algorithm {algorithm} cannot apply" in err and "LagME2" in err
        assert "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_an_interface_the_fmu_does_not_offer_is_refused(tmp_path, lags, capsys):
    code, out, err = run_cli(capsys, "run", lags["Lag2"], "--interface", "ModelExchange", "--output", tmp_path)
    assert code != 0 and "--interface ModelExchange, but the FMU offers CoSimulation only" in err
    code, out, err = run_cli(capsys, "run", lags["Lag2"], "--relative-tolerance", "1e-6", "--output", tmp_path)
    assert code != 0 and "--relative-tolerance is for Model Exchange components" in err


def test_nan_derivatives_fail_the_run_naming_component_call_and_time(tmp_path, lags, capsys):
    code, out, err = run_cli(capsys, "run", lags["LagME2_nan_derivative"], "--output", tmp_path, "--no-plot")
    assert code != 0
    assert "Traceback" not in err
    message = err + out
    assert "FMU 'LagME2'" in message and "fmi2GetDerivatives" in message and "'der(x)' = nan" in message
    failed_at = float(re.search(r"'der\(x\)' = nan at t = ([0-9.e+-]+) s", message).group(1))
    assert 0.5 <= failed_at < 0.7  # NaN from 0.5 s: CVODE's first evaluation there or after
    written = results(tmp_path)  # the rows before it are kept
    assert 0.4 < written["time"][-1] <= failed_at


# ------------------------------------------------------------------------------ the AUV in Model Exchange
def auv_run(path, folder, **options):
    run = orchestrate.run(path, output=folder, parameter_set="paper", **options)
    assert run.ok, run.error
    return run, results(folder)


@pytest.mark.slow
@pytest.mark.parametrize("system", ["auv_sp_native_me", "auv_sp_fmi3_me"])
def test_the_all_model_exchange_auv_loop_is_the_independent_continuous_closed_loop(native_ssps, tmp_path, system):
    """Plant and controller one ODE, the default 600 s scenario with its disturbances, the
    noise off: within 1e-5 m of docs/model.md's closed loop solved by scipy at rtol 1e-10."""
    from reference_closed_loop import reference_positions
    _, ours = auv_run(native_ssps[system], tmp_path, relative_tolerance=1e-8, output_interval=1.0,
                      start_values={"plant.noise_enabled": False})
    x, y, z = reference_positions(ours["time"], 1e-10, disturbed=True)
    error = np.sqrt((ours["plant.x"] - x) ** 2 + (ours["plant.y"] - y) ** 2 + (ours["plant.z"] - z) ** 2)
    assert ours["time"][-1] == 600.0
    assert error.max() <= 1e-5


@pytest.mark.slow
def test_the_model_exchange_plant_beside_the_sampled_controller_is_the_co_simulation_loop(native_ssps, tmp_path):
    """Plant integrated, controller sampled every 10 ms: the co-simulation's loop, millimetres
    from the continuous closed loop (docs/numerics.md), not the all-ME system's 1e-6 m, and
    within CVODE's tolerance of the co-simulated plant."""
    from reference_closed_loop import reference_positions
    _, ours = auv_run(native_ssps["auv_sp_native_me_plant"], tmp_path / "me", relative_tolerance=1e-10,
                      output_interval=1.0, start_values={"plant.noise_enabled": False}, stop_time=100.0)
    _, co_simulated = auv_run(native_ssps["auv_sp_native"], tmp_path / "cs", output_interval=1.0,
                              start_values={"plant.noise_enabled": False}, stop_time=100.0)
    x, y, z = reference_positions(ours["time"], 1e-10, disturbed=True)
    to_truth = np.sqrt((ours["plant.x"] - x) ** 2 + (ours["plant.y"] - y) ** 2 + (ours["plant.z"] - z) ** 2)
    to_co_simulation = np.abs(ours["plant.x"] - co_simulated["plant.x"]).max()
    assert 1e-4 < to_truth.max() < 1e-2
    # CVODE restarts at every point (the torques jump there): its error adds up over the
    # 10^4 restarts, some rtol x |x| each; the plant's own RK4 is exact to 1e-9 m here
    assert to_co_simulation < 5e-5


@pytest.mark.slow
def test_the_noise_holds_are_time_events_of_the_model_exchange_plant(native_ssps, tmp_path):
    run, _ = auv_run(native_ssps["auv_sp_native_me"], tmp_path, stop_time=10.0)
    holds = [round(t, 9) for t in run.statistics["event_times"]]
    assert holds == [round(0.1 * k, 9) for k in range(1, len(holds) + 1)]
    assert len(holds) >= 99


@pytest.mark.slow
@pytest.mark.parametrize("model", [f"{name}{suffix}" for name in ("AuvPlant", "SpController", "BacksteppingController",
                                                                   "SpAntiWindupController")
                                   for suffix in ("_native", "_fmi3")])
def test_fmpy_and_the_master_simulate_each_auv_fmu_alike_in_model_exchange(native_fmus, tmp_path, model):
    path = native_fmus[model]
    run = orchestrate.run(path, output=tmp_path, interface="ModelExchange", relative_tolerance=1e-8, stop_time=20.0,
                          output_interval=0.1)
    assert run.ok, run.error
    ours = results(tmp_path)
    theirs = fmpy.simulate_fmu(str(path), fmi_type="ModelExchange", relative_tolerance=1e-8, stop_time=20.0,
                               output_interval=0.1)
    regular = theirs[np.r_[np.diff(theirs["time"]) > 1e-12, True]]
    at = np.searchsorted(regular["time"], ours["time"] - 1e-9)
    assert np.allclose(regular["time"][at], ours["time"], atol=1e-9)
    compared = 0
    for column in ours:
        name = column.split(".", 1)[-1]
        if column == "time" or name not in regular.dtype.names:
            continue
        expected = regular[name][at]
        assert np.max(np.abs(ours[column] - expected)) <= 1e-5 * (1 + np.max(np.abs(expected))), column
        compared += 1
    assert compared >= 2


@needs_corpus
def test_the_ssp_writer_names_each_component_s_interface_and_the_run_follows_it(tmp_path):
    """VanDerPol integrated, Dahlquist stepping, in one system: the archive says so per
    component (SSP 1.0's implementation), and each runs as its SSD says."""
    from orchestrate.ssp.writer import SystemDescription, write_ssp
    archive = write_ssp(SystemDescription(
        name="mixed", components={"oscillator": CORPUS / "fmi2" / "VanDerPol.fmu",
                                  "decay": CORPUS / "fmi2" / "Dahlquist.fmu"},
        connections=[], stop_time=2.0, step_size=0.01, implementations={"oscillator": "ModelExchange"}),
        tmp_path / "mixed.ssp")
    with api.planned(archive) as plan:
        assert plan.model_exchange.components == ["oscillator"]
        assert not plan.components["decay"].model_exchange
    run = orchestrate.run(archive, output=tmp_path / "out", relative_tolerance=1e-9)
    assert run.ok, run.error
    ours = results(tmp_path / "out")
    alone = fmpy.simulate_fmu(str(CORPUS / "fmi2" / "VanDerPol.fmu"), fmi_type="ModelExchange",
                              relative_tolerance=1e-9, stop_time=2.0, output_interval=0.01)
    assert np.max(np.abs(ours["oscillator.x0"] - np.interp(ours["time"], alone["time"], alone["x0"]))) <= 1e-5


def test_pack_writes_a_chain_of_model_exchange_fmus_that_runs_as_one_ode(tmp_path, lags, capsys):
    """`orchestrate pack --implementation`: the lag chain as an archive (an FMU with Model
    Exchange only), then run, equal to the scipy solution."""
    archive = tmp_path / "chain.ssp"
    parameters = [f"--parameter=chain:{name}={value}" for name, value in CHAIN.items()]
    code, out, err = run_cli(capsys, "pack", archive, *(f"--component={name}={lags['LagME2']}" for name in "ABC"),
                             "--connect=B.x=A.u", "--connect=A.y=B.u", "--connect=B.y=C.u", *parameters,
                             *(f"--implementation={name}=ModelExchange" for name in "ABC"),
                             "--stop-time=2", "--step-size=0.05")
    assert code == 0, err
    run = orchestrate.run(archive, output=tmp_path / "out", relative_tolerance=1e-9)
    assert run.ok, run.error
    ours = results(tmp_path / "out")
    truth = chain_truth(ours["time"])
    assert np.max(np.abs(ours["C.x"] - truth[2])) <= 1e-6
    code, out, err = run_cli(capsys, "pack", tmp_path / "bad.ssp", f"--component=A={lags['LagME2']}",
                             "--implementation=A=CoSimulation")
    assert code != 0 and "implementation 'CoSimulation', but" in err and "offers ModelExchange" in err
