"""The master algorithm on toy systems whose results are known in closed form."""

import math

import numpy as np
import pytest
from fmpy import extract
from fmpy.fmi2 import FMU2Slave
from fmpy.model_description import read_model_description

from conftest import GAIN, parameter_bindings_xml, write_ssd
from orchestrate.errors import OrchestrateError
from orchestrate.master import FmuFailed, simulate
from orchestrate.master.plan import make_plan
from orchestrate.results import file_writer, read_results
from orchestrate.ssp.reader import open_system

ACCUMULATOR = [("u", "input", "m/s"), ("x", "output", "m")]
RAMP = [("s", "output", "m")]


def run(folder, **options):
    """Run the SSD in ``folder``; returns (columns, rows) read back from the CSV."""
    target = folder / "results.csv"
    with open_system(folder) as system:
        plan = make_plan(system, **options)
        writer = file_writer(target)
        try:
            simulate(plan, writer)
        finally:
            writer.close()
    return read_results(target)


def column(columns, data, name):
    return data[:, columns.index(name)]


# ------------------------------------------------------------------------------ default scheme
@pytest.fixture
def feedback_system(tmp_path, toy_fmus):
    """x' = k x as an Accumulator fed back through a Gain: acc.x -> gain.u, gain.y -> acc.u."""
    bindings = parameter_bindings_xml(inline=[("decay", {"gain.k": -0.5, "acc.x0": 2.0})])
    return write_ssd(tmp_path / "feedback", toy_fmus,
                     {"acc": ("Accumulator", ACCUMULATOR), "gain": ("Gain", GAIN)},
                     [("acc.x", "gain.u"), ("gain.y", "acc.u")],
                     experiment=(0.0, 2.0, 0.1), system_bindings=bindings)


def hand_written_loop(toy_fmus, tmp_path, steps, h):
    """The same system stepped by hand with fmpy's high-level calls, in the default order:
    move acc.x to gain.u, then gain.y to acc.u, record, step both."""
    instances = {}
    for name, fmu_name in (("acc", "Accumulator"), ("gain", "Gain")):
        path = str(toy_fmus[fmu_name])
        md = read_model_description(path)
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path, unzipdir=tmp_path / f"hand_{name}"),
                        modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        fmu.instantiate()
        instances[name] = (fmu, {v.name: v.valueReference for v in md.modelVariables})
    (acc, acc_vr), (gain, gain_vr) = instances["acc"], instances["gain"]
    gain.setReal([gain_vr["k"]], [-0.5])
    acc.setReal([acc_vr["x0"]], [2.0])
    for fmu, _ in instances.values():
        fmu.setupExperiment(startTime=0.0, stopTime=steps * h)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
    rows = []
    for k in range(steps + 1):
        t = k * h
        gain.setReal([gain_vr["u"]], acc.getReal([acc_vr["x"]]))
        acc.setReal([acc_vr["u"]], gain.getReal([gain_vr["y"]]))
        rows.append([t] + acc.getReal([acc_vr["u"], acc_vr["x"]]) + gain.getReal([gain_vr["u"], gain_vr["y"]]))
        if k < steps:
            acc.doStep(t, h)
            gain.doStep(t, h)
    for fmu, _ in instances.values():
        fmu.terminate()
        fmu.freeInstance()
    return np.array(rows)


def test_default_scheme_equals_a_hand_written_fmpy_loop_exactly(feedback_system, toy_fmus, tmp_path):
    columns, data = run(feedback_system, record_all=True)  # the hand-written loop records every connector
    assert columns == ["time", "acc.u", "acc.x", "gain.u", "gain.y"]
    expected = hand_written_loop(toy_fmus, tmp_path, steps=20, h=0.1)
    assert data.shape == expected.shape
    assert np.array_equal(data, expected)
    # and it is the delay-free explicit Euler solution x_k = x0 (1 + k h)^k of x' = k x
    assert column(columns, data, "acc.x")[-1] == pytest.approx(2.0 * 0.95 ** 20, rel=1e-12)


def test_communication_points_are_t0_plus_k_h_without_accumulated_drift(feedback_system):
    columns, data = run(feedback_system, start_time=0.3, stop_time=10.3, step_size=0.1)
    k = np.arange(101)
    assert np.array_equal(data[:, 0], 0.3 + k * 0.1)
    # summing h instead would drift: the test would see it
    assert not np.array_equal(np.concatenate([[0.3], 0.3 + np.cumsum(np.full(100, 0.1))]), data[:, 0])


def test_stop_time_must_be_whole_steps_from_start(feedback_system):
    with open_system(feedback_system) as system, pytest.raises(OrchestrateError, match="whole number of steps"):
        make_plan(system, stop_time=1.05, step_size=0.1)


# ------------------------------------------------------------------------------ coupling schemes
@pytest.fixture
def open_chain(tmp_path, toy_fmus):
    """ramp -> gain (feedthrough) -> accumulator: s_k = c t_k, u_k = g s_k and
    x_K = sum_{k<K} h u_k = g c h^2 K (K - 1) / 2 in the delay-free default scheme."""
    bindings = parameter_bindings_xml(inline=[("chain", {"ramp.slope": 1.5, "gain.k": 3.0})])
    return write_ssd(tmp_path / "chain", toy_fmus,
                     {"ramp": ("Ramp", RAMP), "gain": ("Gain", GAIN), "acc": ("Accumulator", ACCUMULATOR)},
                     [("ramp.s", "gain.u"), ("gain.y", "acc.u")],
                     experiment=(0.0, 3.0, 0.1), system_bindings=bindings)


def chain_closed_form(K, shift, g=3.0, c=1.5, h=0.1):
    """x_K when the accumulator sees u_k = g s_{k + shift} (s clamped at s_0 = 0 for k + shift < 0)."""
    n = K + shift  # the sum runs over s indices max(0, shift) .. K - 1 + shift
    return g * c * h * h * sum(max(0, i) for i in range(shift, n))


def test_default_scheme_is_delay_free_in_closed_form(open_chain):
    columns, data = run(open_chain)
    x = column(columns, data, "acc.x")
    expected = [3.0 * 1.5 * 0.01 * K * (K - 1) / 2 for K in range(len(x))]
    assert np.allclose(x, expected, rtol=1e-12, atol=1e-15)


def test_jacobi_lags_the_default_by_one_step_through_the_feedthrough(open_chain):
    columns, default = run(open_chain)
    _, jacobi = run(open_chain, algorithm="jacobi")
    x_default, x_jacobi = column(columns, default, "acc.x"), column(columns, jacobi, "acc.x")
    # the gain's output is read before its input is updated: acc sees g s_{k-1}
    assert np.array_equal(x_jacobi[1:], x_default[:-1])
    assert np.allclose(x_jacobi, [chain_closed_form(K, -1) for K in range(len(x_jacobi))], rtol=1e-12)
    assert not np.array_equal(x_jacobi, x_default)


def test_gauss_seidel_in_derived_order_leads_the_default_by_one_step(open_chain):
    columns, default = run(open_chain)
    _, seidel = run(open_chain, algorithm="gauss-seidel")
    x_default, x_seidel = column(columns, default, "acc.x"), column(columns, seidel, "acc.x")
    # ramp steps first, so gain and acc see s_{k+1}
    assert np.array_equal(x_seidel[:-1], x_default[1:])
    assert np.allclose(x_seidel, [chain_closed_form(K, +1) for K in range(len(x_seidel))], rtol=1e-12)


def test_gauss_seidel_in_reverse_order_lags_like_jacobi(open_chain):
    columns, jacobi = run(open_chain, algorithm="jacobi")
    _, reverse = run(open_chain, algorithm="gauss-seidel", order=["acc", "gain", "ramp"])
    assert np.array_equal(column(columns, reverse, "acc.x"), column(columns, jacobi, "acc.x"))


def test_gauss_seidel_order_must_name_every_component(open_chain):
    with open_system(open_chain) as system, pytest.raises(OrchestrateError, match="every component"):
        make_plan(system, algorithm="gauss-seidel", order=["acc", "ramp"])


# ------------------------------------------------------------------------------ algebraic loops
@pytest.fixture
def linear_loop(tmp_path, toy_fmus):
    """y1 = 0.5 y2 + 1 and y2 = 0.4 y1 + 2 through two feedthrough gains: y1 = 2.5, y2 = 3."""
    bindings = parameter_bindings_xml(inline=[("loop", {"g1.k": 0.5, "g1.b": 1.0, "g2.k": 0.4, "g2.b": 2.0})])
    return write_ssd(tmp_path / "loop", toy_fmus, {"g1": ("Gain", GAIN), "g2": ("Gain", GAIN)},
                     [("g1.y", "g2.u"), ("g2.y", "g1.u")], experiment=(0.0, 0.3, 0.1),
                     system_bindings=bindings)


def test_feedthrough_cycle_is_reported_as_an_algebraic_loop_naming_its_variables(linear_loop):
    with open_system(linear_loop) as system:
        with pytest.raises(OrchestrateError) as error:
            make_plan(system)
    message = str(error.value)
    assert "algebraic loop" in message and "--iterate-loops" in message
    for variable in ("g1.u", "g1.y", "g2.u", "g2.y"):
        assert variable in message


def test_iterated_linear_loop_converges_to_its_analytic_value(linear_loop):
    columns, data = run(linear_loop, iterate_loops=True)
    y1 = (1.0 + 0.5 * 2.0) / (1.0 - 0.5 * 0.4)
    assert np.allclose(column(columns, data, "g1.y"), y1, rtol=1e-10)
    assert np.allclose(column(columns, data, "g2.y"), 0.4 * y1 + 2.0, rtol=1e-10)


def test_diverging_loop_iteration_stops_with_the_loop_named(tmp_path, toy_fmus):
    bindings = parameter_bindings_xml(inline=[("gain", {"g1.k": 2.0, "g2.k": 1.5, "g1.b": 1.0})])
    folder = write_ssd(tmp_path / "diverging", toy_fmus, {"g1": ("Gain", GAIN), "g2": ("Gain", GAIN)},
                       [("g1.y", "g2.u"), ("g2.y", "g1.u")], experiment=(0.0, 0.3, 0.1),
                       system_bindings=bindings)
    with pytest.raises(FmuFailed, match=r"did not converge .* at t = 0 s"):
        run(folder, iterate_loops=True)


# ------------------------------------------------------------------------------ connections
def test_linear_transformation_and_deg_to_rad_conversion_are_applied(tmp_path, toy_fmus):
    """ramp.angle [deg] -> sink.theta [rad] with factor 2, offset 0.1: SSP converts the unit
    first, then applies the transformation in the target unit."""
    bindings = parameter_bindings_xml(inline=[("ramp", {"ramp.slope": 30.0, "ramp.s0": 10.0})])
    folder = write_ssd(tmp_path / "angles", toy_fmus,
                       {"ramp": ("Ramp", [("angle", "output", "deg")]),
                        "sink": ("AngleSink", [("theta", "input", "rad"), ("y", "output", "rad")])},
                       [("ramp.angle", "sink.theta", 2.0, 0.1)], experiment=(0.0, 1.0, 0.25),
                       system_bindings=bindings)
    columns, data = run(folder)
    angle_deg = column(columns, data, "ramp.angle")
    assert np.array_equal(angle_deg, 10.0 + 30.0 * data[:, 0])
    assert np.allclose(column(columns, data, "sink.y"), 2.0 * np.radians(angle_deg) + 0.1, rtol=1e-14)


def test_incompatible_units_are_an_error_before_the_run(tmp_path, toy_fmus):
    folder = write_ssd(tmp_path / "metres_to_radians", toy_fmus,
                       {"ramp": ("Ramp", RAMP), "sink": ("AngleSink", [("theta", "input", "rad")])},
                       [("ramp.s", "sink.theta")], experiment=(0.0, 1.0, 0.5))
    with open_system(folder) as system, pytest.raises(OrchestrateError) as error:
        make_plan(system)
    assert "ramp.s -> sink.theta" in str(error.value) and "'m'" in str(error.value) and "'rad'" in str(error.value)


def test_connector_unit_differing_from_the_fmu_variable_is_an_error(tmp_path, toy_fmus):
    folder = write_ssd(tmp_path / "wrong_unit", toy_fmus, {"ramp": ("Ramp", [("s", "output", "deg")])},
                       [], experiment=(0.0, 1.0, 0.5))
    with open_system(folder) as system, pytest.raises(OrchestrateError, match="declares unit 'deg'.*'m'"):
        make_plan(system)


def test_connection_must_run_from_an_output_to_an_input(tmp_path, toy_fmus):
    folder = write_ssd(tmp_path / "backwards", toy_fmus,
                       {"acc": ("Accumulator", ACCUMULATOR), "gain": ("Gain", GAIN)},
                       [("gain.u", "acc.x")], experiment=(0.0, 1.0, 0.5))
    with open_system(folder) as system, pytest.raises(OrchestrateError, match="start must be an output"):
        make_plan(system)


# ------------------------------------------------------------------------------ failures
def test_non_finite_output_stops_the_run_naming_fmu_variable_and_time(tmp_path, toy_fmus):
    """s = 1e308 t overflows to inf at t = 2 s."""
    bindings = parameter_bindings_xml(inline=[("huge", {"ramp.slope": 1e308, "gain.k": 0.5})])
    folder = write_ssd(tmp_path / "overflow", toy_fmus, {"ramp": ("Ramp", RAMP), "gain": ("Gain", GAIN)},
                       [("ramp.s", "gain.u")], experiment=(0.0, 5.0, 1.0), system_bindings=bindings)
    with pytest.raises(FmuFailed, match=r"FMU 'ramp': 's' is inf at t = 2 s") as error:
        run(folder)
    assert error.value.time == 2.0
    columns, data = read_results(folder / "results.csv")
    assert list(data[:, 0]) == [0.0, 1.0]  # rows up to the failure are on disk


def test_parameter_for_an_unknown_variable_is_an_error(tmp_path, toy_fmus):
    bindings = parameter_bindings_xml(inline=[("typo", {"gain.kk": 1.0})])
    folder = write_ssd(tmp_path / "typo", toy_fmus, {"gain": ("Gain", GAIN)}, [],
                       experiment=(0.0, 1.0, 0.5), system_bindings=bindings)
    with open_system(folder) as system, pytest.raises(OrchestrateError, match="no variable 'kk'"):
        make_plan(system)


def test_unit_of_a_parameter_value_is_converted_to_the_fmu_unit(tmp_path, toy_fmus):
    binding = ('<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>'
               '<ssv:ParameterSet version="1.0" name="km"><ssv:Parameters>'
               '<ssv:Parameter name="acc.x0"><ssv:Real value="1.5" unit="km"/></ssv:Parameter>'
               '</ssv:Parameters><ssv:Units><ssc:Unit name="km"><ssc:BaseUnit m="1" factor="1000"/>'
               '</ssc:Unit></ssv:Units></ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding>'
               '</ssd:ParameterBindings>')
    units = '<ssd:Units><ssc:Unit name="km"><ssc:BaseUnit m="1" factor="1000"/></ssc:Unit></ssd:Units>'
    folder = write_ssd(tmp_path / "km", toy_fmus, {"acc": ("Accumulator", ACCUMULATOR)}, [],
                       experiment=(0.0, 1.0, 0.5), system_bindings=binding, units=units)
    columns, data = run(folder)
    assert math.isclose(column(columns, data, "acc.x")[0], 1500.0)


def test_start_value_for_a_calculated_output_is_an_error(tmp_path, toy_fmus):
    bindings = parameter_bindings_xml(inline=[("output", {"gain.y": 1.0})])
    folder = write_ssd(tmp_path / "output_start", toy_fmus, {"gain": ("Gain", GAIN)}, [],
                       experiment=(0.0, 1.0, 0.5), system_bindings=bindings)
    with open_system(folder) as system, pytest.raises(OrchestrateError, match="cannot be given a start value"):
        make_plan(system)


@pytest.mark.slow
def test_fmi3_fmu_runs_beside_fmi2_fmus_with_the_same_numbers(tmp_path, toy_fmus):
    """The open chain with its FMI 2 gain replaced by the C FMI 3 FMU Gain3 (y = k u)."""
    def chain(folder, gain_fmu):
        bindings = parameter_bindings_xml(inline=[("chain", {"ramp.slope": 1.5, "gain.k": 3.0})])
        return write_ssd(tmp_path / folder, toy_fmus,
                         {"ramp": ("Ramp", RAMP), "gain": (gain_fmu, GAIN), "acc": ("Accumulator", ACCUMULATOR)},
                         [("ramp.s", "gain.u"), ("gain.y", "acc.u")],
                         experiment=(0.0, 1.0, 0.1), system_bindings=bindings)
    columns, fmi2 = run(chain("fmi2", "Gain"))
    for algorithm in ("default", "jacobi", "gauss-seidel"):
        assert np.array_equal(run(chain("fmi2", "Gain"), algorithm=algorithm)[1],
                              run(chain("fmi3", "Gain3"), algorithm=algorithm)[1])
    assert column(columns, fmi2, "acc.x")[-1] == pytest.approx(3.0 * 1.5 * 0.01 * 10 * 9 / 2, rel=1e-12)
