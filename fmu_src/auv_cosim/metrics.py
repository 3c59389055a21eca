"""Path-following metrics of a run, from its time series: how well and at what cost a
controller follows the path (the paper's comparison, Lei, Li & Pang 2021 section 5).

Plain functions of numpy arrays. Integrals are trapezoidal over the samples, so the metrics
are the same for a uniform grid and for the uneven rows of an adaptive run; an RMS is
sqrt(integral of e^2 / duration).

``path_following_metrics(time, columns)`` gives them all; ``columns`` maps the variable
names (``e_v``, ``e_h``, ``tau_q``, ``tau_r``, and optionally ``d_q``, ``d_r`` with the
controller's estimates ``disturbance_estimate_q``, ``disturbance_estimate_r``) to arrays.
``run_metrics`` computes them for an AUV run (auv_cosim.runs), with the estimates its
controller declares in the registry.
"""

import numpy as np

#: Default start of the steady state, s. From the paper's initial condition (10 m off the
#: helix in z and sideways) both controllers bring e_v and e_h into the 0.1 m band by about
#: 110 s (docs/results.md, 2026-12-14: 108.8 s SP, 108.4 s backstepping). 200 s leaves almost
#: as much again, so the steady-state metrics do not pick up the tail of the approach. The
#: 400 s left of the paper's 600 s hold about 0.64 of a period of its slow sinusoidal
#: disturbance (3 sin(0.01 t): 0.01 rad/s, period 628 s), from its crest to past its trough.
TRANSIENT = 200.0
#: The band of the settling time and of "converged", m.
SETTLING_BAND = 0.1
ERRORS = ("e_v", "e_h")
TORQUES = ("tau_q", "tau_r")
AXES = ("q", "r")


def integral(time, values):
    """Trapezoidal integral of ``values`` over ``time``."""
    time, values = np.asarray(time, float), np.asarray(values, float)
    if len(time) < 2:
        return 0.0
    return float(np.sum(0.5 * (values[1:] + values[:-1]) * np.diff(time)))


def after(time, values, start):
    """The samples at or after ``start``."""
    time, values = np.asarray(time, float), np.asarray(values, float)
    keep = time >= start
    return time[keep], values[keep]


def rms(time, values):
    """sqrt(integral of values^2 / duration); a single sample: its magnitude."""
    time, values = np.asarray(time, float), np.asarray(values, float)
    if len(time) == 1:
        return float(abs(values[0]))
    return float(np.sqrt(integral(time, values ** 2) / (time[-1] - time[0])))


def iae(time, values):
    """Integral of |values| dt."""
    return integral(time, np.abs(values))


def settling_time(time, values, band=SETTLING_BAND):
    """The time from which |values| stays within ``band`` to the end: the sample after the
    last one outside (the last time |e| leaves the band, to the resolution of the samples);
    the first sample's time if it never leaves; None if the last sample is outside."""
    time, values = np.asarray(time, float), np.asarray(values, float)
    outside = np.nonzero(~(np.abs(values) <= band))[0]  # NaN counts as outside
    if len(outside) == 0:
        return float(time[0])
    if outside[-1] == len(values) - 1:
        return None
    return float(time[outside[-1] + 1])


def total_variation(values):
    """Sum of |v_i+1 - v_i|: how much a torque moves (actuator wear, chattering)."""
    return float(np.sum(np.abs(np.diff(np.asarray(values, float)))))


#: The share of its largest excursion a signal has come back to at its response time: 1/e,
#: so that a first-order decay x0 exp(-t / T) responds in its time constant T.
RESPONSE_FRACTION = float(np.exp(-1.0))
#: An applied torque this close to its limit (relative) counts as at the limit.
SATURATION_TOLERANCE = 1e-9


def response_time(time, values, steady_from, fraction=RESPONSE_FRACTION):
    """How fast a signal responds: the time from which its distance to its final value (its
    mean from ``steady_from`` on) stays within ``fraction`` of the largest distance (the
    sample after the last one outside, as ``settling_time``); None if it is still outside
    at the end. For x0 exp(-t / T) it is T, to the resolution of the samples."""
    time, values = np.asarray(time, float), np.asarray(values, float)
    distance = np.abs(values - np.mean(values[time >= steady_from]))
    return settling_time(time, distance, fraction * float(np.max(distance)))


def saturation_time(time, applied, limit):
    """How long (s) the applied torque sits at its limit: the sum of the sample intervals
    [t_i, t_i+1) that start with |applied| >= limit (1 - SATURATION_TOLERANCE)."""
    time, applied = np.asarray(time, float), np.asarray(applied, float)
    at_limit = np.abs(applied[:-1]) >= limit * (1.0 - SATURATION_TOLERANCE)
    return float(np.sum(np.diff(time)[at_limit]))


def actuator_metrics(time, command, applied, limit):
    """How a channel copes with an actuator of capability +/- ``limit`` (N m): the time its
    applied torque sits at the limit (s, and the share of the run), and the largest |command|
    (N m) with its ratio to the limit (far above 1: the law winds up, asking for torque it
    never gets)."""
    time = np.asarray(time, float)
    saturated = saturation_time(time, applied, limit)
    largest = float(np.max(np.abs(np.asarray(command, float))))
    return {"saturation_time": saturated, "saturation_share": saturated / (time[-1] - time[0]),
            "max_command": largest, "command_to_limit": largest / limit}


#: The unit of every metric ``path_following_metrics`` gives, as FMI writes units ("1":
#: dimensionless; ``converged`` is a yes/no).
METRIC_UNITS = {
    **{f"{kind}_{name}": unit for name in ERRORS
       for kind, unit in (("rms", "m"), ("iae", "m.s"), ("max", "m"), ("settling_time", "s"))},
    "settling_time": "s",
    **{f"integral_{name}_squared": "N2.m2.s" for name in TORQUES},
    **{f"total_variation_{name}": "N.m" for name in TORQUES},
    **{f"rms_disturbance_estimate_error_{axis}": "N.m" for axis in AXES},
    "converged": "1",
}


def metric_columns(run):
    """{name: array} of an AuvRun for ``path_following_metrics``: the errors, torques and
    applied disturbances, and the controller's estimates where it declares them."""
    columns = {name: run[name] for name in (*ERRORS, *TORQUES)}
    for axis in AXES:
        if run.has(f"d_{axis}"):
            columns[f"d_{axis}"] = run[f"d_{axis}"]
        estimate = run.estimate(axis)
        if estimate is not None:
            columns[f"disturbance_estimate_{axis}"] = estimate[0]
    return columns


def metric_names():
    """The names ``path_following_metrics`` gives, the disturbance estimate errors included
    (asked of the function itself, so a metric added there is named here)."""
    zeros = np.zeros(2)
    columns = {name: zeros for name in (*ERRORS, *TORQUES, *(f"d_{a}" for a in AXES),
                                        *(f"disturbance_estimate_{a}" for a in AXES))}
    return list(path_following_metrics(np.array([0.0, 1.0]), columns, transient=0.0))


def path_following_metrics(time, columns, transient=TRANSIENT, band=SETTLING_BAND):
    """The reproduction metrics of one run, a flat {name: float or None or bool}:

    - ``rms_e_v``, ``iae_e_v``, ``max_e_v`` (and ``_e_h``): after ``transient`` seconds;
    - ``settling_time_e_v``, ``settling_time_e_h``, ``settling_time``: to ``band``, the
      latter for both errors together (None if not settled by the end);
    - ``integral_tau_q_squared``, ``total_variation_tau_q`` (and ``_tau_r``): the whole run,
      the approach included, since that is where the controllers differ in effort;
    - ``rms_disturbance_estimate_error_q`` (and ``_r``): after ``transient``, when the
      columns have ``d_q`` and ``disturbance_estimate_q``;
    - ``converged``: every error finite, and |e_v|, |e_h| within ``band`` after ``transient``.
    """
    time = np.asarray(time, float)
    if len(time) == 0 or time[-1] < transient:
        raise ValueError(f"the run ends at {time[-1] if len(time) else 'its start'} s, before "
                         f"the transient of {transient} s is over")
    metrics = {}
    for name in ERRORS:
        steady_time, steady = after(time, columns[name], transient)
        metrics[f"rms_{name}"] = rms(steady_time, steady)
        metrics[f"iae_{name}"] = iae(steady_time, steady)
        metrics[f"max_{name}"] = float(np.max(np.abs(steady)))
        metrics[f"settling_time_{name}"] = settling_time(time, columns[name], band)
    both = np.maximum(np.abs(columns["e_v"]), np.abs(columns["e_h"]))
    metrics["settling_time"] = settling_time(time, both, band)
    for name in TORQUES:
        metrics[f"integral_{name}_squared"] = integral(time, np.asarray(columns[name], float) ** 2)
        metrics[f"total_variation_{name}"] = total_variation(columns[name])
    for axis in AXES:
        estimate, applied = columns.get(f"disturbance_estimate_{axis}"), columns.get(f"d_{axis}")
        if estimate is not None and applied is not None:
            steady_time, error = after(time, np.asarray(estimate, float) - applied, transient)
            metrics[f"rms_disturbance_estimate_error_{axis}"] = rms(steady_time, error)
    finite = all(np.all(np.isfinite(columns[name])) for name in ERRORS)
    metrics["converged"] = bool(finite and metrics["max_e_v"] <= band and metrics["max_e_h"] <= band)
    return metrics
