"""Actuator limits of the plant: the torque the vehicle applies for the torque commanded.

Not in the paper, whose torques are unbounded; off by default (``parameters.ACTUATORS``).
Two laws, one function each, the same for the pitch and the yaw channel:

- saturation: the applied torque is the command clipped to [-tau_max, tau_max] (N m);
- rate limit: the applied torque changes at most at max_rate (N m/s): it moves toward the
  (saturated) command at that rate and holds it once there.

How the rate limit meets the communication and RK4 steps. The master holds the command c
constant over a communication step [t, t + h] (zero-order hold). Over the step the limiter
is solved exactly, not sampled: from its value a at t the applied torque ramps toward c at
the full rate and holds c from t + |c - a| / max_rate on. So the applied torque is a
continuous, piecewise linear function of time; the communication step changes it only
through the command samples (a step of 0.01 s or of 1 s with the same held command gives the
same torque), and it is not a staircase whose steps depend on h. The end of a ramp is a kink
of the plant's right-hand side: ``torque_kinks`` gives the integrator the moments to cut the
step at, so each RK4 piece is smooth and keeps its fourth order. The limiter's state carried
from step to step (and saved with the FMU state) is the applied torque at the communication
point; it starts at 0, the paper's tau_q(0) = tau_r(0) = 0. Without the rate limit the
applied torque is the saturated command of the moment, with no state.

``a`` is any object with the attributes of ``parameters.ACTUATORS`` (a namespace, an FMU).
"""

#: A kink closer than this fraction of the step to an end of the step, or to the other
#: channel's kink, is not cut at: no sliver pieces from rounding (a ramp that ended at the
#: communication point leaves a - c of a rounding error).
KINK_TOLERANCE = 1e-9


def saturated_torque(command, max_torque):
    """The torque (N m) an actuator of capability +/- ``max_torque`` (N m) delivers for
    ``command`` (N m): the command clipped to [-max_torque, max_torque]."""
    return min(max(command, -max_torque), max_torque)


def rate_limited_torque(start, target, max_rate, elapsed):
    """The torque (N m) ``elapsed`` s after a moment where it was ``start``, moving toward a
    held ``target`` at most at ``max_rate`` (N m/s):

        start + clip(target - start, -max_rate elapsed, max_rate elapsed)

    a ramp at the full rate that reaches the target at |target - start| / max_rate s
    (``rate_limit_kink``) and holds it from then on."""
    reach = max_rate * elapsed
    return start + min(max(target - start, -reach), reach)


def rate_limit_kink(start, target, max_rate):
    """When (s after its start) the ramp of ``rate_limited_torque`` reaches its target."""
    return abs(target - start) / max_rate


def actuator_targets(a, command_q, command_r):
    """The torques (N m) the actuators head for: the commands, saturated if the limit is on."""
    if not a.torque_limit_enabled:
        return command_q, command_r
    return saturated_torque(command_q, a.max_pitch_torque), saturated_torque(command_r, a.max_yaw_torque)


def applied_torques(a, start_q, start_r, command_q, command_r, elapsed):
    """tau_q, tau_r applied (N m) ``elapsed`` s into a communication step over which the
    commands ``command_q``, ``command_r`` are held, the applied torques having been
    ``start_q``, ``start_r`` at its start (used only with the rate limit on)."""
    target_q, target_r = actuator_targets(a, command_q, command_r)
    if not a.rate_limit_enabled:
        return target_q, target_r
    return (rate_limited_torque(start_q, target_q, a.max_pitch_torque_rate, elapsed),
            rate_limited_torque(start_r, target_r, a.max_yaw_torque_rate, elapsed))


def torque_kinks(a, start_q, start_r, command_q, command_r, step):
    """The moments (s after the step's start, ascending, inside (0, step)) where an applied
    torque of ``applied_torques`` has a kink: where a rate-limited ramp reaches its target.
    None without the rate limit; kinks within KINK_TOLERANCE * step of an end of the step or
    of each other count once or not at all."""
    if not a.rate_limit_enabled:
        return ()
    target_q, target_r = actuator_targets(a, command_q, command_r)
    tolerance = KINK_TOLERANCE * step
    kinks = []
    for kink in sorted((rate_limit_kink(start_q, target_q, a.max_pitch_torque_rate),
                        rate_limit_kink(start_r, target_r, a.max_yaw_torque_rate))):
        if tolerance < kink < step - tolerance and (not kinks or kink - kinks[-1] > tolerance):
            kinks.append(kink)
    return tuple(kinks)
