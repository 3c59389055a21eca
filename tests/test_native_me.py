"""Model Exchange in the native FMUs: each FMU, FMI 2.0 and 3.0, simulated as ME by fmpy agrees
with its co-simulation; its derivatives are the Python model core's at random states; its
ModelStructure's dependencies are the ones a perturbation shows; the noise's hold is a time
event per hold; the yaw error's wrap is its controllers' one state event; get/set and
serialized FMU state restore an ME instance; the plant and a controller, both ME, solved as
one ODE equal the independent monolithic closed loop."""

import ctypes
import math
import random
import sys
from ctypes import POINTER, c_double
from pathlib import Path

import fmpy
from fmpy.fmi1 import FMICallException
import numpy as np
import pytest
from fmpy.fmi2 import FMU2Model
from fmpy.fmi3 import FMU3Model
from fmpy.validation import validate_fmu
from scipy.integrate import solve_ivp

from auv_core.actuators import saturated_torque
from auv_core.anti_windup import applied_torque_eso_rate, back_calculated_estimate_rate
from auv_core.backstepping import backstepping_torques
from auv_core.guidance import follow_path, wrap_angle, yaw_error_wrap_indicator
from auv_core.parameters import (ACTUATORS, BACKSTEPPING_GAINS, CONTROLLER_NUMERICS, DISTURBANCES, INITIAL_STATE,
                                 MODEL, PATH, SP_ANTI_WINDUP, SP_GAINS, defaults)
from auv_core.plant import STATE_NAMES, kinetics_constants, noise_values, plant_derivatives
from auv_core.sp_controller import pitch_cross_gain, sp_torques, yaw_cross_gain
from auv_cosim import registry

sys.path.insert(0, str(Path(__file__).parent))
from reference_closed_loop import closed_loop_rhs  # noqa: E402

MODELS = ("AuvPlant", "SpController", "BacksteppingController", "SpAntiWindupController",
          "BacksteppingAntiWindupController")
CONTROLLERS = MODELS[1:]
VERSIONS = (2, 3)
MEASURED = ("x", "y", "z", "theta", "psi", "u", "v", "w", "q", "r")


def fmu_path(fmus, name, version):
    return fmus[name + registry.NATIVE_SUFFIX[version]]


_UNZIPPED = {}
_DESCRIPTIONS = {}


def description_of(path):
    if path not in _DESCRIPTIONS:
        _DESCRIPTIONS[path] = fmpy.read_model_description(str(path))
    return _DESCRIPTIONS[path]


def unzipped(path):
    """The FMU extracted once per test session (each instance loads its binary from there)."""
    if path not in _UNZIPPED:
        _UNZIPPED[path] = fmpy.extract(str(path))
    return _UNZIPPED[path]


def _pointer(array):
    return array.ctypes.data_as(POINTER(c_double))


class MeInstance:
    """One native FMU instantiated for Model Exchange through fmpy's low-level classes, FMI
    2.0 or 3.0 alike: ``start`` values set in initialization mode, then the initial event
    iteration, then continuous-time mode."""

    def __init__(self, path, start=None, start_time=0.0):
        self.description = description_of(path)
        self.fmi3 = self.description.fmiVersion.startswith("3")
        self.variables = {v.name: v for v in self.description.modelVariables}
        self.states = [d.variable.derivative.name for d in self.description.derivatives]
        self.count = len(self.states)
        self.indicator_count = self.description.numberOfEventIndicators
        model_class = FMU3Model if self.fmi3 else FMU2Model
        self.fmu = model_class(guid=self.description.guid, unzipDirectory=unzipped(path),
                               modelIdentifier=self.description.modelExchange.modelIdentifier,
                               instanceName="me")
        self.fmu.instantiate()
        if self.fmi3:
            self.fmu.enterInitializationMode(startTime=start_time)
        else:
            self.fmu.setupExperiment(startTime=start_time)
            self.fmu.enterInitializationMode()
        for name, value in (start or {}).items():
            self.set(name, value)
        self.fmu.exitInitializationMode()
        self.next_event = self.update()
        self.fmu.enterContinuousTimeMode()

    def set(self, name, value):
        variable = self.variables[name]
        kind = {"Real": "Float64", "Float64": "Float64", "Integer": "Int32", "Int32": "Int32",
                "Boolean": "Boolean"}[variable.type]
        if not self.fmi3:
            kind = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean"}[kind]
        getattr(self.fmu, "set" + kind)([variable.valueReference], [value])

    def get(self, name):
        reference = [self.variables[name].valueReference]
        return (self.fmu.getFloat64(reference) if self.fmi3 else self.fmu.getReal(reference))[0]

    def update(self):
        """The discrete-state update of event mode: the next time event, or None."""
        flags = self.fmu.updateDiscreteStates() if self.fmi3 else self.fmu.newDiscreteStates()
        return flags[5] if flags[4] else None  # nextEventTimeDefined, nextEventTime

    def event(self, time):
        self.fmu.setTime(time)
        self.fmu.enterEventMode()
        self.next_event = self.update()
        self.fmu.enterContinuousTimeMode()

    def continuous_states(self):
        states = np.zeros(self.count)
        self.fmu.getContinuousStates(_pointer(states), self.count)
        return states

    def set_continuous_states(self, states):
        states = np.ascontiguousarray(states, dtype=float)
        self.fmu.setContinuousStates(_pointer(states), self.count)

    def derivatives(self):
        derivatives = np.zeros(self.count)
        if self.fmi3:
            self.fmu.getContinuousStateDerivatives(_pointer(derivatives), self.count)
        else:
            self.fmu.getDerivatives(_pointer(derivatives), self.count)
        return derivatives

    def indicators(self):
        indicators = np.zeros(self.indicator_count)
        self.fmu.getEventIndicators(_pointer(indicators), self.indicator_count)
        return indicators

    def nominals(self):
        nominals = np.zeros(self.count)
        self.fmu.getNominalsOfContinuousStates(_pointer(nominals), self.count)
        return nominals

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


@pytest.fixture(scope="module")
def me_fmus(host_native_fmus):
    return host_native_fmus


# ------------------------------------------------------------------ the interface
@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("name", MODELS)
def test_each_native_fmu_offers_model_exchange_beside_co_simulation_and_validates(me_fmus, name, version):
    path = fmu_path(me_fmus, name, version)
    assert validate_fmu(str(path)) == []
    description = fmpy.read_model_description(str(path))
    assert description.modelExchange is not None and description.coSimulation is not None
    declared = registry.MODELS[name].native
    assert [d.variable.derivative.name for d in description.derivatives] == [s.name for s in declared.continuous_states]
    assert description.numberOfEventIndicators == len(declared.event_indicators)
    instance = MeInstance(path)
    assert all(instance.nominals() > 0)
    assert list(instance.nominals()) == [s.nominal for s in declared.continuous_states]
    instance.close()


# ------------------------------------------------------------------ ME runs as CS runs
@pytest.mark.parametrize("version", VERSIONS)
def test_the_plant_with_constant_torques_and_the_noise_on_converges_to_its_co_simulation(me_fmus, version):
    """ME at rtol 1e-10 and CS with RK4 substeps of 1 ms: the same trajectory through 200 noise
    holds (a missed hold would put a wrong noise value on a whole 0.1 s)."""
    path = fmu_path(me_fmus, "AuvPlant", version)
    torques = np.array([(0.0, 1.0, -0.5)], dtype=[("time", float), ("tau_q", float), ("tau_r", float)])
    outputs = ["x", "y", "z", "theta", "psi", "q", "r", "d_q"]
    start = {"disturbance_enabled": True, "noise_enabled": True}
    model_exchange = fmpy.simulate_fmu(str(path), fmi_type="ModelExchange", stop_time=20.0, relative_tolerance=1e-10,
                                       input=torques, output=outputs, output_interval=1.0, start_values=start)
    co_simulation = fmpy.simulate_fmu(str(path), fmi_type="CoSimulation", stop_time=20.0, input=torques,
                                      output=outputs, output_interval=0.01,
                                      start_values=dict(start, integration_step=0.001))
    for name in outputs[:-1]:
        assert model_exchange[name][-1] == pytest.approx(co_simulation[name][-1], rel=1e-6, abs=1e-6), name
    assert abs(model_exchange["x"][-1] - co_simulation["x"][-1]) < 1e-6


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("name", CONTROLLERS)
def test_a_controller_with_held_inputs_gives_its_co_simulation_outputs(me_fmus, name, version):
    """Inputs at their start values: the law's rates are constant, which the co-simulation's
    forward Euler integrates exactly, so ME and CS agree to the solver's tolerance."""
    path = fmu_path(me_fmus, name, version)
    outputs = ["tau_q", "tau_r", "e_v", "e_h", "theta_e", "psi_e"]
    model_exchange = fmpy.simulate_fmu(str(path), fmi_type="ModelExchange", stop_time=5.0, relative_tolerance=1e-10,
                                       output=outputs, output_interval=1.0)
    co_simulation = fmpy.simulate_fmu(str(path), fmi_type="CoSimulation", stop_time=5.0, output=outputs,
                                      output_interval=0.01)
    for output in outputs:
        assert model_exchange[output][-1] == pytest.approx(co_simulation[output][-1], rel=1e-8, abs=1e-9), output


def me_closed_loop(plant_path, controller_path, stop_time, tolerance):
    """The plant and a controller, both ME, as one ODE (scipy's DOP853): the controller's inputs
    are the plant's outputs and the plant's torques the controller's at every right-hand side;
    each accepted second ends with completedIntegratorStep. Disturbances off."""
    plant = MeInstance(plant_path, {"disturbance_enabled": False})
    controller = MeInstance(controller_path, {name: plant.get(name) for name in MEASURED})

    def connect():
        for name in MEASURED:
            controller.set(name, plant.get(name))
        plant.set("tau_q", controller.get("tau_q"))
        plant.set("tau_r", controller.get("tau_r"))

    def rhs(time, states):
        plant.fmu.setTime(time)
        controller.fmu.setTime(time)
        plant.set_continuous_states(states[:plant.count])
        controller.set_continuous_states(states[plant.count:])
        connect()
        return np.concatenate([plant.derivatives(), controller.derivatives()])

    # the controller engaged at the plant's initial outputs: its initial event has latched them
    states = np.concatenate([plant.continuous_states(), controller.continuous_states()])
    for start in range(int(stop_time)):
        solution = solve_ivp(rhs, (start, start + 1.0), states, method="DOP853", rtol=tolerance, atol=tolerance)
        assert solution.success, solution.message
        states = solution.y[:, -1]
        rhs(start + 1.0, states)
        plant.fmu.completedIntegratorStep()
        controller.fmu.completedIntegratorStep()
    return states[:plant.count]


@pytest.mark.slow  # some 3 s each
@pytest.mark.parametrize("version", VERSIONS)
def test_the_me_plant_and_sp_controller_as_one_ode_are_the_continuous_closed_loop(me_fmus, version):
    """The continuous-time closed loop of docs/model.md, solved independently
    (tests/reference_closed_loop.py), and the two ME FMUs solved together: the same vehicle
    to 1e-6 m after 60 s."""
    p = defaults(MODEL, INITIAL_STATE, PATH, SP_GAINS)
    rhs, phi_start = closed_loop_rhs(p)
    start = [p.x0, p.y0, p.z0, p.theta0, p.psi0, p.v0, p.w0, p.q0, p.r0, 0.0, 0.0, phi_start]
    reference = solve_ivp(rhs, (0.0, 60.0), start, method="DOP853", rtol=1e-11, atol=1e-11).y[:9, -1]
    plant = me_closed_loop(fmu_path(me_fmus, "AuvPlant", version), fmu_path(me_fmus, "SpController", version),
                           60.0, 1e-10)
    assert np.max(np.abs(plant[:3] - reference[:3])) < 1e-6
    assert np.max(np.abs(plant[:3] - reference[:3])) > 0.0  # two solvers, not one computation


# ------------------------------------------------------------------ derivatives: C and Python
def plant_truth(start, time, states, tau_q, tau_r):
    p = defaults(MODEL, DISTURBANCES, ACTUATORS)
    vars(p).update(start)
    if p.torque_limit_enabled:
        tau_q, tau_r = saturated_torque(tau_q, p.max_pitch_torque), saturated_torque(tau_r, p.max_yaw_torque)
    noise = noise_values(p.noise_distribution, p.noise_seed, 0) if p.disturbance_enabled and p.noise_enabled else (0, 0)
    return plant_derivatives(p, kinetics_constants(p), tau_q, tau_r, *noise, time, tuple(states))


def law_truth(name, inputs, states):
    """The law's rates from the Python core at ``inputs``, engaged there (q(t0), r(t0) latched)."""
    tables = {"SpController": (SP_GAINS,), "SpAntiWindupController": (SP_GAINS, SP_ANTI_WINDUP),
              "BacksteppingController": (BACKSTEPPING_GAINS,),
              "BacksteppingAntiWindupController": (BACKSTEPPING_GAINS, SP_ANTI_WINDUP)}[name]
    c = defaults(MODEL, PATH, CONTROLLER_NUMERICS, *tables)
    measured = [inputs[n] for n in MEASURED]
    point, errors, _ = follow_path(c, *measured)
    x, y, z, theta, psi, u, v, w, q, r = measured
    if name in ("BacksteppingController", "BacksteppingAntiWindupController"):
        torques = backstepping_torques(c, kinetics_constants(c), theta, u, v, w, q, r, errors, point, *states)
        if name == "BacksteppingController":
            return [torques.d_q_estimate_rate, torques.d_r_estimate_rate]
        return [back_calculated_estimate_rate(torques.d_q_estimate_rate,
                                              saturated_torque(torques.tau_q, c.pitch_torque_limit), torques.tau_q,
                                              c.pitch_integral_frequency),
                back_calculated_estimate_rate(torques.d_r_estimate_rate,
                                              saturated_torque(torques.tau_r, c.yaw_torque_limit), torques.tau_r,
                                              c.yaw_integral_frequency)]
    k8 = pitch_cross_gain(c.m11, c.m33, c.m55, c.surge_speed)
    k10 = yaw_cross_gain(c.m11, c.m22, c.m66, c.surge_speed)
    torques = sp_torques(c, kinetics_constants(c), k8, k10, theta, u, v, w, q, r, errors, point, *states, q, r)
    if name == "SpController":
        return [torques.xi_q_rate, torques.xi_r_rate]
    return [applied_torque_eso_rate(torques.xi_q_rate, saturated_torque(torques.tau_q, c.pitch_torque_limit),
                                    torques.tau_q, c.m55),
            applied_torque_eso_rate(torques.xi_r_rate, saturated_torque(torques.tau_r, c.yaw_torque_limit),
                                    torques.tau_r, c.m66)]


def random_inputs(generator):
    """A measured state off the helix axis, inside the law's region."""
    return {"x": generator.uniform(-40, 40), "y": generator.uniform(5, 40), "z": generator.uniform(-5, 15),
            "theta": generator.uniform(-0.4, 0.4), "psi": generator.uniform(-3, 3), "u": 1.0,
            "v": generator.uniform(-0.2, 0.2), "w": generator.uniform(-0.2, 0.2),
            "q": generator.uniform(-0.2, 0.2), "r": generator.uniform(-0.2, 0.2)}


@pytest.mark.parametrize("version", VERSIONS)
def test_the_plant_derivatives_are_the_python_cores_at_random_states(me_fmus, version):
    generator = random.Random(25)
    for sample in range(20):
        start = {"disturbance_enabled": True, "noise_enabled": sample % 2 == 0, "torque_limit_enabled": sample % 3 == 0}
        plant = MeInstance(fmu_path(me_fmus, "AuvPlant", version), start)
        states = [generator.uniform(-30, 30), generator.uniform(-30, 30), generator.uniform(-10, 10),
                  generator.uniform(-1, 1), generator.uniform(-6, 6), *(generator.uniform(-0.3, 0.3) for _ in range(4))]
        time, tau_q, tau_r = generator.uniform(0, 0.099), generator.uniform(-30, 30), generator.uniform(-30, 30)
        plant.fmu.setTime(time)
        plant.set_continuous_states(states)
        plant.set("tau_q", tau_q)
        plant.set("tau_r", tau_r)
        assert plant.derivatives() == pytest.approx(plant_truth(start, time, states, tau_q, tau_r), rel=1e-12, abs=1e-14)
        assert [plant.get(f"der({name})") for name in STATE_NAMES] == list(plant.derivatives())
        plant.close()


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("name", CONTROLLERS)
def test_a_controllers_derivatives_are_the_python_laws_rates_at_random_states(me_fmus, name, version):
    generator = random.Random(2025)
    for _ in range(10):
        inputs = random_inputs(generator)
        controller = MeInstance(fmu_path(me_fmus, name, version), inputs)
        states = [generator.uniform(-0.05, 0.05), generator.uniform(-0.05, 0.05)]
        if name in ("BacksteppingController", "BacksteppingAntiWindupController"):
            states = [generator.uniform(-3, 3), generator.uniform(-3, 3)]
        controller.set_continuous_states(states)
        assert controller.derivatives() == pytest.approx(law_truth(name, inputs, states), rel=1e-12, abs=1e-14)
        controller.close()


# ------------------------------------------------------------------ ModelStructure
def observed_dependencies(path, start, states, inputs, probe):
    """{unknown: the states and inputs whose perturbation changes it}, for ``probe(instance)``
    giving {unknown: value} at ``states`` and ``inputs``."""
    def evaluate(state_values, input_values):
        instance = MeInstance(path, dict(start, **inputs))  # engaged (references latched) at ``inputs``
        for name, value in input_values.items():
            instance.set(name, value)
        instance.set_continuous_states(state_values)
        values = probe(instance)
        instance.close()
        return values

    base = evaluate(states, inputs)
    names = MeInstance(path, start).states
    found = {unknown: set() for unknown in base}
    for i, name in enumerate(names):
        moved = list(states)
        moved[i] += 1e-6 * max(1.0, abs(moved[i]))
        for unknown, value in evaluate(moved, inputs).items():
            if value != base[unknown]:
                found[unknown].add(name)
    for name in inputs:
        moved = dict(inputs, **{name: inputs[name] + 1e-6 * max(1.0, abs(inputs[name]))})
        for unknown, value in evaluate(states, moved).items():
            if value != base[unknown]:
                found[unknown].add(name)
    return found


def declared_dependencies(path, listing):
    description = fmpy.read_model_description(str(path))
    return {unknown.variable.name: {v.name for v in unknown.dependencies}
            for unknown in getattr(description, listing)}


def probe_derivatives(instance):
    return dict(zip((f"der({name})" for name in instance.states), instance.derivatives()))


def probe_outputs(instance):
    return {name: instance.get(name) for name, v in instance.variables.items() if v.causality == "output"}


@pytest.mark.parametrize("version", VERSIONS)
def test_the_plants_declared_dependencies_are_what_perturbing_states_and_inputs_shows(me_fmus, version):
    path = fmu_path(me_fmus, "AuvPlant", version)
    start = {"disturbance_enabled": True, "noise_enabled": True}
    states = [3.0, 22.0, 1.5, 0.2, 0.7, 0.05, -0.04, 0.03, -0.02]
    inputs = {"tau_q": 2.5, "tau_r": -1.5}
    for listing, probe in (("derivatives", probe_derivatives), ("outputs", probe_outputs)):
        assert observed_dependencies(path, start, states, inputs, probe) == declared_dependencies(path, listing)


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("name", CONTROLLERS)
def test_a_controllers_declared_dependencies_are_what_perturbing_states_and_inputs_shows(me_fmus, name, version):
    """Over a point near the path, below the torque limits, and one far from it, above them
    (the saturation-aware ESO reads its own state only while the command is limited, and the
    rest of the law only while it is not)."""
    path = fmu_path(me_fmus, name, version)
    near = {"x": 0.05, "y": 29.95, "z": 10.02, "theta": 0.001, "psi": 0.002, "u": 1.0, "v": 0.001, "w": -0.001,
            "q": 0.0005, "r": -0.0334}  # r: turning with the helix
    far = {"x": 3.0, "y": 24.0, "z": 2.0, "theta": 0.1, "psi": 0.3, "u": 1.0, "v": 0.05, "w": -0.04,
           "q": 0.02, "r": -0.03}
    if name == "BacksteppingAntiWindupController":
        # on the path's pitch (-0.05 rad here): 0.05 rad off it the backstepping law already asks
        # for 17.6 N m of pitch torque, beyond the 13 N m limit
        near = dict(near, theta=-0.05)
    found = {}
    for inputs, states in ((near, [1e-6, -2e-6]), (far, [0.4, -0.5])):
        for listing, probe in (("derivatives", probe_derivatives), ("outputs", probe_outputs)):
            for unknown, dependencies in observed_dependencies(path, {}, states, inputs, probe).items():
                found.setdefault(listing, {}).setdefault(unknown, set()).update(dependencies)
    for listing in ("derivatives", "outputs"):
        assert found[listing] == declared_dependencies(path, listing), listing


# ------------------------------------------------------------------ events
@pytest.mark.parametrize("version", VERSIONS)
def test_with_the_noise_on_every_hold_ends_in_a_time_event(me_fmus, version):
    """Each event takes the slot of its time (the next event is that slot's end) and the
    derivatives keep the slot's noise up to its end, not the next slot's."""
    slot = 0.1
    plant = MeInstance(fmu_path(me_fmus, "AuvPlant", version),
                       {"disturbance_enabled": True, "noise_enabled": True, "noise_slot": slot,
                        "sinusoid_enabled": False, "bias_enabled": False, "damping_error_enabled": False})
    assert plant.next_event == pytest.approx(slot)
    for k in range(1, 30):
        end = plant.next_event
        assert end == pytest.approx(k * slot, rel=1e-12)
        plant.fmu.setTime(end)  # the slot's end, before its event: still the slot's noise
        held = plant.derivatives()[7]
        assert held * 80.0 == pytest.approx(noise_values(1, 1, k - 1)[0], rel=1e-9)
        plant.event(end)
        assert plant.derivatives()[7] * 80.0 == pytest.approx(noise_values(1, 1, k)[0], rel=1e-9)
    plant.close()


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("name", CONTROLLERS)
def test_a_controllers_event_indicator_changes_sign_where_the_yaw_error_jumps(me_fmus, name, version):
    controller = MeInstance(fmu_path(me_fmus, name, version))
    before, after = {}, {}
    for psi, seen in ((math.pi - 1e-6, before), (math.pi + 1e-6, after)):  # psi_p = 0 at the start point
        controller.set("psi", psi)
        seen.update(indicator=controller.indicators()[0], psi_e=controller.get("psi_e"), tau_r=controller.get("tau_r"))
    assert before["indicator"] > 0 > after["indicator"]
    assert before["psi_e"] - after["psi_e"] == pytest.approx(2 * math.pi, rel=1e-6)
    assert abs(before["tau_r"] - after["tau_r"]) > 1.0  # the torque jumps with it
    for psi in (0.0, 1.0, 3.0, -3.0, 3.2):
        controller.set("psi", psi)
        assert controller.indicators()[0] == pytest.approx(yaw_error_wrap_indicator(psi), abs=1e-15)
        assert wrap_angle(psi) == pytest.approx(controller.get("psi_e"), abs=1e-15)
    controller.close()


# ------------------------------------------------------------------ FMU state, refusals
@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("name", MODELS)
def test_get_set_and_serialized_fmu_state_restore_a_model_exchange_instance(me_fmus, name, version):
    path = fmu_path(me_fmus, name, version)
    instance = MeInstance(path)
    first = instance.continuous_states() + 0.01 * instance.nominals()
    instance.fmu.setTime(1.25)
    instance.set_continuous_states(first)

    def seen(some):  # what the state decides: states, derivatives, outputs
        return [*some.continuous_states(), *some.derivatives(), *probe_outputs(some).values()]

    expected = seen(instance)
    state = instance.fmu.getFMUState()
    serialized = instance.fmu.serializeFMUState(state)
    instance.fmu.setTime(3.5)
    instance.set_continuous_states(first + 0.05 * instance.nominals())
    assert seen(instance) != expected
    instance.fmu.setFMUState(state)
    assert seen(instance) == expected
    other = MeInstance(path)
    restored = other.fmu.deserializeFMUState(serialized)
    other.fmu.setFMUState(restored)
    assert seen(other) == expected
    instance.fmu.freeFMUState(state)
    other.fmu.freeFMUState(restored)
    instance.close()
    other.close()


@pytest.mark.parametrize("version", VERSIONS)
def test_the_plant_refuses_its_rate_limit_in_model_exchange_with_why(me_fmus, version, capfd):
    with pytest.raises(FMICallException):
        fmpy.simulate_fmu(str(fmu_path(me_fmus, "AuvPlant", version)), fmi_type="ModelExchange", stop_time=1.0,
                          start_values={"rate_limit_enabled": True})
    captured = capfd.readouterr()  # fmpy's logger, or the one a test before installed
    assert "initialization: rate_limit_enabled is true, and the rate limit ramps" in captured.out + captured.err


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("name", MODELS)
def test_initial_unknowns_depend_on_no_start_value_or_input_they_do_not_declare(me_fmus, name, version):
    """In initialization mode, moving a parameter or an input moves only the initial unknowns
    that declare it (the declarations list every parameter for all but the states, so this
    pins the states, whose initial values depend on their start parameters alone, and the
    inputs)."""
    path = fmu_path(me_fmus, name, version)
    description = fmpy.read_model_description(str(path))
    declared = {u.variable.name: {v.name for v in u.dependencies} for u in description.initialUnknowns}
    knowns = [v for v in description.modelVariables
              if v.type in ("Real", "Float64") and (v.causality == "input" or (v.causality == "parameter"
                                                                                  and v.variability != "constant"))]

    def initial_values(moved=None):
        instance = MeInstance.__new__(MeInstance)
        instance.description, instance.fmi3 = description, version == 3
        instance.variables = {v.name: v for v in description.modelVariables}
        model_class = FMU3Model if instance.fmi3 else FMU2Model
        instance.fmu = model_class(guid=description.guid, unzipDirectory=unzipped(path),
                                   modelIdentifier=description.modelExchange.modelIdentifier, instanceName="init")
        instance.fmu.instantiate()
        if instance.fmi3:
            instance.fmu.enterInitializationMode()
        else:
            instance.fmu.setupExperiment(startTime=0.0)
            instance.fmu.enterInitializationMode()
        if moved is not None:
            start = float(moved.start or 0.0)
            instance.set(moved.name, start + 1e-3 * max(1.0, abs(start)) if moved.max is None else start - 1e-4)
        values = {unknown: instance.get(unknown) for unknown in declared}
        instance.fmu.freeInstance()
        return values

    base = initial_values()
    for known in knowns:
        for unknown, value in initial_values(known).items():
            if value != base[unknown]:
                assert known.name in declared[unknown], (unknown, known.name)


@pytest.mark.parametrize("version", VERSIONS)
def test_a_call_of_the_other_interface_is_refused_saying_which_the_instance_has(me_fmus, version, capfd):
    """fmi2DoStep / fmi3DoStep on a Model Exchange instance, and getting derivatives from a
    co-simulation one: Error, naming both interfaces."""
    path = fmu_path(me_fmus, "AuvPlant", version)
    error = 3  # fmi2Error, fmi3Error
    model_exchange = MeInstance(path)
    do_step = getattr(model_exchange.fmu.dll, f"fmi{version}DoStep")
    do_step.restype = ctypes.c_int
    do_step.argtypes = [ctypes.c_void_p, c_double, c_double, ctypes.c_int] if version == 2 else [
        ctypes.c_void_p, c_double, c_double, ctypes.c_bool, *[ctypes.c_void_p] * 4]
    arguments = (0.0, 0.01, 1) + ((None,) * 4 if version == 3 else ())
    assert do_step(model_exchange.fmu.component, *arguments) == error
    model_exchange.fmu.freeInstance()
    co_simulation = fmpy.instantiate_fmu(unzipped(path), description_of(path), fmi_type="CoSimulation")
    if version == 3:
        co_simulation.enterInitializationMode()
    else:
        co_simulation.setupExperiment(startTime=0.0)
        co_simulation.enterInitializationMode()
    co_simulation.exitInitializationMode()
    function = "fmi3GetContinuousStateDerivatives" if version == 3 else "fmi2GetDerivatives"
    get_derivatives = getattr(co_simulation.dll, function)
    get_derivatives.restype = ctypes.c_int
    get_derivatives.argtypes = [ctypes.c_void_p, POINTER(c_double), ctypes.c_size_t]
    derivatives = np.zeros(9)
    assert get_derivatives(co_simulation.component, _pointer(derivatives), 9) == error
    co_simulation.freeInstance()
    captured = capfd.readouterr()
    text = captured.out + captured.err
    assert f"fmi{version}DoStep is a co-simulation call, and the instance was instantiated for Model Exchange" in text
    assert f"{function} is a Model Exchange call, and the instance was instantiated for co-simulation" in text
