"""The monolithic reference: the closed loop of docs/model.md (plant + controller) as one ODE,
solved by scipy's ``solve_ivp`` at tight tolerance.

Built from the same model core as the FMUs (``auv_core``, through the controller's
``reference_law`` in the registry), but with the controller acting
continuously instead of sampled, and without any FMI in between: the co-simulation converges
to it as the communication step goes to zero, which is what the convergence study measures.
The noise is piecewise constant over its slots, so the ODE is integrated slot by slot (each
piece smooth) with that slot's noise values.
"""

import math

import numpy as np
from scipy.integrate import solve_ivp

from auv_core.guidance import follow_path, helix_angle
from auv_core.parameters import (CONTROLLER_NUMERICS, DISTURBANCES, HELIX, INITIAL_STATE, MODEL,
                                 PATH, PLANT_NUMERICS, defaults)
from auv_core.plant import (STATE_NAMES, kinetics_constants, noise_slot_index, plant_derivatives, plant_disturbances,
                            uniform_noise)

from . import registry

RECORDED = (*STATE_NAMES, "tau_q", "tau_r", "e_v", "e_h", "theta_e", "psi_e", "d_q", "d_r",
            "disturbance_estimate_q", "disturbance_estimate_r")


def _namespace(tables, values):
    namespace = defaults(*tables)
    for name, value in (values or {}).items():
        if not hasattr(namespace, name):
            raise KeyError(f"unknown parameter {name!r}")
        setattr(namespace, name, value)
    return namespace


def reference_closed_loop(controller="SpController", plant_values=None, controller_values=None,
                          start_time=0.0, stop_time=600.0, output_step=0.01, tolerance=1e-10):
    """Solve the closed loop; returns {name: array} of RECORDED and 'time' at t0 + k output_step.

    ``controller``: a registered controller's name; its ``reference_law`` and ``gains`` are
    the law solved (registry). ``plant_values`` and ``controller_values`` override the
    parameter table's defaults for the plant and the controller (names as in the FMUs).
    """
    model = registry.MODELS.get(controller)
    if model is None or model.reference_law is None:
        with_law = [m.name for m in registry.controllers() if m.reference_law is not None]
        raise ValueError(f"controller {controller!r}: expected one of {', '.join(with_law)} "
                         "(the registered controllers with a reference law)")
    if not (math.isfinite(output_step) and output_step > 0 and stop_time > start_time):
        raise ValueError(f"need start < stop and a positive output step, got start {start_time}, "
                         f"stop {stop_time}, step {output_step}")
    p = _namespace((MODEL, INITIAL_STATE, DISTURBANCES, PLANT_NUMERICS), plant_values)
    c = _namespace((MODEL, PATH, CONTROLLER_NUMERICS, *model.gains), controller_values)
    start_state = [float(getattr(p, name + "0")) for name in STATE_NAMES]
    kinetics = kinetics_constants(p)
    law = model.reference_law(c, p)
    phi_0 = helix_angle(c, p.x0, p.y0) if c.path_type == HELIX else 0.0
    noise_on = p.disturbance_enabled and p.noise_enabled

    def evaluate(time, y, noise):
        plant_state, (law_q, law_r, phi) = tuple(y[:9]), y[9:]
        x, y_, z, theta, psi, v, w, q, r = plant_state
        point, errors, _ = follow_path(c, x, y_, z, theta, psi, p.surge_speed, v, w, q, r,
                                       phi, phi_0)
        tau_q, tau_r, rate_q, rate_r, estimate_q, estimate_r = law(
            theta, p.surge_speed, v, w, q, r, errors, point, law_q, law_r)
        return plant_state, point, errors, tau_q, tau_r, rate_q, rate_r, estimate_q, estimate_r

    def rhs_with(noise):
        def rhs(time, y):
            plant_state, point, _, tau_q, tau_r, rate_q, rate_r, _, _ = evaluate(time, y, noise)
            return (*plant_derivatives(p, kinetics, tau_q, tau_r, *noise, time, plant_state),
                    rate_q, rate_r, point.psi_rate)
        return rhs

    count = round((stop_time - start_time) / output_step)
    times = start_time + output_step * np.arange(count + 1)
    pieces = _pieces(start_time, times[-1], p.noise_slot if noise_on else None)
    recorded = {name: np.empty(len(times)) for name in RECORDED}
    state = np.array(start_state + [0.0, 0.0, phi_0])
    for piece_start, piece_end in pieces:
        noise = (0.0, 0.0)
        if noise_on:
            slot = noise_slot_index(0.5 * (piece_start + piece_end), p.noise_slot)
            noise = (uniform_noise(p.noise_seed, 0, slot), uniform_noise(p.noise_seed, 1, slot))
        # output times in [piece_start, piece_end), the last piece also takes its end;
        # piece_end is always evaluated too: it is where the next piece starts
        last = piece_end == pieces[-1][1]
        inside = np.nonzero((times >= piece_start - 1e-12) &
                            ((times < piece_end - 1e-12) | last))[0]
        evaluation_times = np.unique(np.append(np.clip(times[inside], piece_start, piece_end),
                                               piece_end))
        solution = solve_ivp(rhs_with(noise), (piece_start, piece_end), state, method="DOP853",
                             t_eval=evaluation_times, rtol=tolerance, atol=tolerance)
        if not solution.success:
            raise RuntimeError(f"reference solve failed in [{piece_start}, {piece_end}] s: "
                               f"{solution.message}")
        for column, index in enumerate(inside):
            _record(recorded, index, times[index], solution.y[:, column], evaluate, p, kinetics, noise)
        state = solution.y[:, -1]
    recorded["time"] = times
    return recorded


def _record(recorded, index, time, y, evaluate, p, kinetics, noise):
    plant_state, _, errors, tau_q, tau_r, _, _, estimate_q, estimate_r = evaluate(time, y, noise)
    for name, value in zip(STATE_NAMES, plant_state):
        recorded[name][index] = value
    recorded["tau_q"][index], recorded["tau_r"][index] = tau_q, tau_r
    recorded["e_v"][index], recorded["e_h"][index] = errors.e_v, errors.e_h
    recorded["theta_e"][index], recorded["psi_e"][index] = errors.theta_e, errors.psi_e
    recorded["d_q"][index], recorded["d_r"][index] = plant_disturbances(p, kinetics, time, plant_state, *noise)
    recorded["disturbance_estimate_q"][index] = estimate_q
    recorded["disturbance_estimate_r"][index] = estimate_r


def _pieces(start, stop, slot_length):
    """[start, stop] cut at the noise-slot boundaries (None: one piece)."""
    if slot_length is None:
        return [(start, stop)]
    first = noise_slot_index(start, slot_length) + 1
    last = noise_slot_index(stop, slot_length)
    cuts = [start] + [k * slot_length for k in range(first, last + 1)
                      if start < k * slot_length < stop] + [stop]
    return list(zip(cuts, cuts[1:]))
