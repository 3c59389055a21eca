"""The saturation-aware SP controller (docs/model.md#saturation-aware-sp-controller): the SP
law [11]-[45] unchanged, its command limited to what the actuators can apply, and its ESO fed
the torque the actuators apply instead of the one the law asks for.

Why the ESO must see the applied torque: its integral term estimates the disturbance as
whatever makes the measured rate differ from what the nominal model expects under the
torque. Told the commanded torque while the fins deliver a saturated one, it reads the
shortfall as a disturbance, adds it to the command, which the fins again cannot deliver:
the integral runs away (windup). Fed the applied torque, the ESO's error equation is the
unsaturated one, lambda tau_2' = -(tau_2 + d) / m55, whatever the limits do. This is the
observer form of anti-windup (Astrom & Rundqwist 1989; Astrom & Murray, "Feedback Systems",
2008, section 10.4): the controller carries a model of the actuator and drives its observer
with that model's output. Written as a correction of the ESO rate, it is back-calculation
with the tracking time constant the ESO's own structure fixes, m55 (m66 in yaw).

Below the limits the applied torque is the command itself, the correction is exactly 0 and
the law is the SP controller's bit for bit.

The backstepping baseline (docs/model.md#saturation-aware-backstepping-controller) has no
observer of the torque to feed: its disturbance estimates integrate the rate errors alone,
d_q_estimate' = m55 w_q^2 z_q. The same command limiting and actuator model carry over; the
estimate is corrected by back-calculation (Astrom & Murray 2008, section 10.4),
d_q_estimate' + (command - applied) / T_t, with the tracking time T_t = 1 / w_q of the
estimate's own loop (under the bandwidth criterion of ``baseline_gains`` the SP ESO's
lambda_q m55). Below the limits the correction is exactly 0 again.

Units: N m, N m/s, s, kg m^2, rad/s^2.
"""

import math

from .actuators import saturated_torque


def expected_applied_torque(start, target, max_rate, step):
    """The torque (N m) a rate-limited actuator applies at the end of a ``step`` (s) over which
    it heads for a held ``target`` (N m) from ``start`` (N m) at most at ``max_rate`` (N m/s):
    the target itself when the ramp reaches it within the step (returned as it is, so that a
    command within the limits is the applied torque exactly), else ``start`` moved by
    ``max_rate`` ``step`` toward it."""
    reach = max_rate * step
    if abs(target - start) <= reach:
        return target
    return start + math.copysign(reach, target - start)


def applied_torque_eso_rate(eso_rate, applied, command, inertia):
    """The ESO state's rate (rad/s^2) fed the applied torque: the SP rate
    (F + tau_1) / m55 plus (applied - command) / m55, i.e. (F + applied - tau_2) / m55, the
    nominal model [2] under the applied torque less the ESO's own part. ``inertia``: m55 for
    pitch, m66 for yaw (kg m^2)."""
    return eso_rate + (applied - command) / inertia


def limited_torque_step(command, start, eso_rate, max_torque, max_rate, inertia, step):
    """One channel over a communication step of ``step`` s: the SP law's ``command`` (N m)
    saturated at +/- ``max_torque``, the torque the actuator is expected to apply at the
    step's end from ``start`` (N m), and the ESO rate fed with it. Returns (applied, rate)."""
    applied = expected_applied_torque(start, saturated_torque(command, max_torque), max_rate, step)
    return applied, applied_torque_eso_rate(eso_rate, applied, command, inertia)


def back_calculated_estimate_rate(estimate_rate, applied, command, integral_frequency):
    """The backstepping disturbance estimate's rate (N m/s) with back-calculation: its own
    rate plus w (command - applied), a tracking time of 1 / ``integral_frequency`` w (1/s):
    where the actuator falls short of the command the estimate moves the command back to it."""
    return estimate_rate + integral_frequency * (command - applied)


def limited_estimate_step(command, start, estimate_rate, max_torque, max_rate, integral_frequency, step):
    """One backstepping channel over a communication step of ``step`` s: the law's ``command``
    (N m) saturated at +/- ``max_torque``, the torque the actuator is expected to apply at the
    step's end from ``start`` (N m), and the estimate's back-calculated rate. Returns (applied,
    rate)."""
    applied = expected_applied_torque(start, saturated_torque(command, max_torque), max_rate, step)
    return applied, back_calculated_estimate_rate(estimate_rate, applied, command, integral_frequency)
