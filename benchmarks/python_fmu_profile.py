"""Where a step of the Python AUV FMUs goes, function by function (not a test).

The FMU classes (plant_fmu/AuvPlant.py, controller_fmu/SpController.py) are instantiated in
this process from the sources, without pythonfmu's C++ wrapper, and called as the master
calls them at every communication step (the plant's outputs read, the controller's inputs
set and its outputs read, the plant's commands set, both stepped). Three figures per step:

- the closed loop of the two FMUs, and of the same two classes with ``compute_outputs`` and
  ``advance`` doing nothing (the FMI mapping of orchestrate.python_fmu.TableSlave alone);
- each FMU alone, fed the inputs the closed loop gave it (the sum is less than the closed
  loop: two FMUs in turn miss more of the processor's caches);
- each model function alone (timeit, best of REPEAT), on a state of the closed loop, beside
  the plant's derivative with its callees written out in one function (the same floating
  point operations in the same order): the price of one function per equation.

    python benchmarks/python_fmu_profile.py [STEPS] [REPEAT]
"""

import math
import os
import platform
import statistics
import sys
import time
import timeit
from functools import partial
from pathlib import Path

REPOSITORY = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(REPOSITORY / folder) for folder in ("fmu_src", "plant_fmu", "controller_fmu")]

from AuvPlant import AuvPlant  # noqa: E402
from SpController import SpController  # noqa: E402
from auv_core import guidance, integrator, plant, sp_controller  # noqa: E402
from auv_core.actuators import applied_torques  # noqa: E402
from path_controller import measured_inputs  # noqa: E402

STEP = 0.01
MEASURED = ("x", "y", "z", "theta", "psi", "u", "v", "w", "q", "r")
PLANT_OUTPUTS = MEASURED + ("d_q", "d_r")
CONTROLLER_OUTPUTS = ("tau_q", "tau_r", "e_v", "e_h", "theta_e", "psi_e", "tau_q2", "tau_r2")


class MappingPlant(AuvPlant):
    """The plant's FMI mapping without its model."""

    def compute_outputs(self):
        pass

    def advance(self, time, step):
        pass


class MappingController(SpController):
    """The controller's FMI mapping without its model."""

    def compute_outputs(self):
        pass

    def advance(self, time, step):
        pass


def initialized(cls, name):
    """(an FMU of ``cls`` in step mode, {variable name: value reference})."""
    fmu = cls(instance_name=name, resources=None)
    fmu.log = lambda *arguments, **keywords: None
    fmu.setup_experiment(0.0, None, None)
    fmu.enter_initialization_mode()
    fmu.exit_initialization_mode()
    return fmu, {variable.name: reference for reference, variable in fmu.vars.items()}


def closed_loop(steps, plant_class=AuvPlant, controller_class=SpController, record=None):
    """CPU seconds of ``steps`` communication steps of the pair."""
    vehicle, plant_refs = initialized(plant_class, "plant")
    control, control_refs = initialized(controller_class, "controller")
    plant_out = [plant_refs[n] for n in PLANT_OUTPUTS]
    plant_in = [plant_refs["tau_q"], plant_refs["tau_r"]]
    control_in = [control_refs[n] for n in MEASURED]
    control_out = [control_refs[n] for n in CONTROLLER_OUTPUTS]
    started = time.process_time()
    for k in range(steps):
        measured = vehicle.get_real(plant_out)[:10]
        control.set_real(control_in, measured)
        commands = control.get_real(control_out)[:2]
        vehicle.set_real(plant_in, commands)
        if not (vehicle.do_step(k * STEP, STEP) and control.do_step(k * STEP, STEP)):
            raise RuntimeError(f"step {k} refused: {vehicle._refusal or control._refusal}")
        if record is not None:
            record.append((measured, commands))
    return time.process_time() - started, vehicle, control


def plant_alone(commands):
    vehicle, refs = initialized(AuvPlant, "plant")
    outputs, inputs = [refs[n] for n in PLANT_OUTPUTS], [refs["tau_q"], refs["tau_r"]]
    started = time.process_time()
    for k, command in enumerate(commands):
        vehicle.get_real(outputs)
        vehicle.set_real(inputs, command)
        vehicle.do_step(k * STEP, STEP)
    return time.process_time() - started


def controller_alone(measurements):
    control, refs = initialized(SpController, "controller")
    inputs, outputs = [refs[n] for n in MEASURED], [refs[n] for n in CONTROLLER_OUTPUTS]
    started = time.process_time()
    for k, measured in enumerate(measurements):
        control.set_real(inputs, measured)
        control.get_real(outputs)
        control.do_step(k * STEP, STEP)
    return time.process_time() - started


def written_out_derivatives(p, kinetics, tau_q, tau_r, noise_q, noise_r, time, state):
    """plant.plant_derivatives with damping_coefficients, external_disturbances,
    disturbance_torques, rotated_kinematics and body_accelerations written out in it (for
    the default switches: every disturbance term on): the same operations, one frame."""
    sin, cos = math.sin, math.cos
    x, y, z, theta, psi, v, w, q, r = state
    u = p.surge_speed
    cos_theta, sin_theta, cos_psi, sin_psi = cos(theta), sin(theta), cos(psi), sin(psi)
    (minus_m11, m11, restoring, m33_minus_m11, m11_minus_m22, m22, m33, m55, m66,
     minus_Y_v, Y_vv, minus_Z_w, Z_ww, minus_M_q, M_qq, minus_N_r, N_rr) = kinetics
    d22, d33 = minus_Y_v - Y_vv * abs(v), minus_Z_w - Z_ww * abs(w)
    d55, d66 = minus_M_q - M_qq * abs(q), minus_N_r - N_rr * abs(r)
    d_q = (p.noise_amplitude * noise_q + p.sinusoid_amplitude * sin(p.sinusoid_frequency * time) + p.bias
           + p.damping_error_fraction * d55 * q)
    d_r = (p.noise_amplitude * noise_r + p.sinusoid_amplitude * cos(p.sinusoid_frequency * time) + p.bias
           + p.damping_error_fraction * d66 * r)
    return (u * cos_psi * cos_theta - v * sin_psi + w * cos_psi * sin_theta,
            u * sin_psi * cos_theta + v * cos_psi + w * sin_psi * sin_theta,
            -u * sin_theta + w * cos_theta, q, r / cos_theta,
            (minus_m11 * u * r - d22 * v) / m22, (m11 * u * q - d33 * w) / m33,
            (restoring * sin_theta + m33_minus_m11 * u * w - d55 * q + (tau_q + d_q)) / m55,
            (m11_minus_m22 * u * v - d66 * r + (tau_r + d_r)) / m66)


def function_costs(vehicle, control, repeat):
    """[(label, us per call)] of the model functions, each alone."""
    number = 20000
    now = vehicle._time
    state, kinetics, slot = vehicle._state, vehicle._kinetics, vehicle._slot
    noise = vehicle._noise(now, slot)
    derivatives = partial(plant.plant_derivatives, vehicle, kinetics, 1.0, 2.0, *noise)
    written_out = partial(written_out_derivatives, vehicle, kinetics, 1.0, 2.0, *noise)
    assert derivatives(now, state) == written_out(now, state)  # the same bits
    rk4 = integrator.rk4_stepper(len(state))
    point, errors, phi = guidance.follow_path(control, *measured_inputs(control), control._phi_previous,
                                             control._phi_0)
    theta, psi, v, w, q, r = state[3:]
    damping = plant.damping_coefficients(kinetics, v, w, q, r)
    rows = [
        ("plant: advance (one communication step)", lambda: vehicle.advance(now, STEP)),
        ("  one RK4 step (4 plant_derivatives + stage sums)", lambda: rk4(derivatives, now, state, STEP)),
        ("  the same, derivatives written out in one function", lambda: rk4(written_out, now, state, STEP)),
        ("  the stage sums alone (a constant derivative)", lambda: rk4(lambda t, s: state, now, state, STEP)),
        ("  plant_derivatives (one evaluation)", lambda: derivatives(now, state)),
        ("  the same, written out in one function", lambda: written_out(now, state)),
        ("    damping_coefficients", lambda: plant.damping_coefficients(kinetics, v, w, q, r)),
        ("    external_disturbances", lambda: plant.external_disturbances(vehicle, now, *noise)),
        ("    disturbance_torques", lambda: plant.disturbance_torques(vehicle, noise, q, r, 60.0, 70.0)),
        ("    rotated_kinematics", lambda: plant.rotated_kinematics(1.0, v, w, q, r, 0.9, 0.1, 0.9, 0.1)),
        ("    body_accelerations", lambda: plant.body_accelerations(kinetics, 1.0, v, w, q, r, 0.1, damping, 1.0, 2.0)),
        ("  integrate_state around one RK4 step (constant derivative)",
         lambda: integrator.integrate_state(state, lambda start, length: (lambda t, s: s), now, STEP, STEP, slot)),
        ("  the noise of a piece (AuvPlant._noise)", lambda: vehicle._noise(now, slot)),
        ("  applied_torques", lambda: applied_torques(vehicle, 0.0, 0.0, 1.0, 2.0, 0.0)),
        ("plant: outputs after a step", lambda: (setattr(vehicle, "_outputs_of", None), vehicle.compute_outputs())),
        ("  plant_disturbances", lambda: plant.plant_disturbances(vehicle, kinetics, now, state, *noise)),
        ("plant: outputs after a new command (applied torques)", vehicle.compute_outputs),
        ("controller: outputs (guidance and law)", control.compute_outputs),
        ("  follow_path", lambda: guidance.follow_path(control, *measured_inputs(control), control._phi_previous,
                                                      control._phi_0)),
        ("    kinematics", lambda: plant.kinematics(1.0, v, w, q, r, theta, psi)),
        ("    helix_angle + unwrap_angle", lambda: guidance.unwrap_angle(phi, guidance.helix_angle(control, control.x,
                                                                                                 control.y))),
        ("    helix_path_point", lambda: guidance.helix_path_point(control, control.x, control.y, 0.1, 0.2, phi, 0.0)),
        ("    path_following_errors", lambda: guidance.path_following_errors(
            control.x, control.y, control.z, control.theta, control.psi, control.u, control.v, control.w, point)),
        ("  sp_torques", lambda: sp_controller.sp_torques(
            control, control._kinetics, control.k8, control.k10, control.theta, control.u, control.v, control.w,
            control.q, control.r, errors, point, 0.0, 0.0, 0.0, 0.0)),
        ("controller: advance", lambda: control.advance(now, STEP)),
    ]
    return [(label, 1e6 * min(timeit.repeat(call, number=number, repeat=repeat)) / number)
            for label, call in rows]


def main():
    steps = int(sys.argv[1]) if len(sys.argv) > 1 else 20000
    repeat = int(sys.argv[2]) if len(sys.argv) > 2 else 5
    load_before = os.getloadavg()[0]
    record = []
    _, vehicle, control = closed_loop(steps, record=record)
    figures = {"closed loop": [], "closed loop, FMI mapping only": [], "plant alone": [], "controller alone": []}
    for _ in range(repeat):
        figures["closed loop"].append(closed_loop(steps)[0])
        figures["closed loop, FMI mapping only"].append(closed_loop(steps, MappingPlant, MappingController)[0])
        figures["plant alone"].append(plant_alone([commands for _, commands in record]))
        figures["controller alone"].append(controller_alone([measured for measured, _ in record]))
    costs = function_costs(vehicle, control, repeat)
    print(f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {platform.node()}: {os.cpu_count()} CPUs, "
          f"{platform.processor() or platform.machine()}, Python {platform.python_version()}; load average "
          f"{load_before:.2f} before, {os.getloadavg()[0]:.2f} after")
    print(f"Per communication step (h = {STEP} s, {steps} steps, CPU time, median of {repeat}), FMU classes "
          "called directly (no pythonfmu C++ wrapper, no master):")
    for label, runs in figures.items():
        print(f"  {label:<58} {1e6 * statistics.median(runs) / steps:7.2f} us")
    print(f"Per call, each alone (timeit, best of {repeat}):")
    for label, cost in costs:
        print(f"  {label:<58} {cost:7.3f} us")


if __name__ == "__main__":
    main()
