"""The 5-DOF underactuated AUV: kinematics [1], kinetics [2], damping and disturbances
(spec section 2). SI units throughout: m, s, rad, m/s, rad/s, kg, kg m^2, N m.

``p`` is any object with the attributes of ``parameters.MODEL`` (a namespace, or an FMU).
The state is the tuple (x, y, z, theta, psi, v, w, q, r); the surge speed u is constant.
"""

import math

from .parameters import NOISE_GAUSSIAN, NOISE_UNIFORM

STATE_NAMES = ("x", "y", "z", "theta", "psi", "v", "w", "q", "r")

_MASK64 = (1 << 64) - 1


def quadratic_damping(linear, quadratic, velocity):
    """Damping coefficient d = -X - X_|x| |velocity| (spec section 2: d22, d33, d55, d66).

    ``linear`` and ``quadratic`` are the (negative) hydrodynamic derivatives, e.g. Y_v in kg/s
    and Y_vv in kg/m for d22 in kg/s. Returns the positive coefficient multiplying velocity.
    """
    return -linear - quadratic * abs(velocity)


def kinematics(u, v, w, q, r, theta, psi):
    """Rates of x, y, z (m/s), theta, psi (rad/s) from body velocities, eq. [1] (roll = 0)."""
    cos_theta, sin_theta = math.cos(theta), math.sin(theta)
    cos_psi, sin_psi = math.cos(psi), math.sin(psi)
    x_dot = u * cos_psi * cos_theta - v * sin_psi + w * cos_psi * sin_theta
    y_dot = u * sin_psi * cos_theta + v * cos_psi + w * sin_psi * sin_theta
    z_dot = -u * sin_theta + w * cos_theta
    return x_dot, y_dot, z_dot, q, r / cos_theta


def sway_acceleration(p, u, v, r):
    """v_dot (m/s^2) = (-m11 u r - d22 v) / m22, eq. [2]."""
    d22 = quadratic_damping(p.Y_v, p.Y_vv, v)
    return (-p.m11 * u * r - d22 * v) / p.m22


def heave_acceleration(p, u, w, q):
    """w_dot (m/s^2) = (m11 u q - d33 w) / m33, eq. [2]."""
    d33 = quadratic_damping(p.Z_w, p.Z_ww, w)
    return (p.m11 * u * q - d33 * w) / p.m33


def pitch_acceleration(p, theta, u, w, q, torque, d55=None):
    """q_dot (rad/s^2) = (-m g zg sin(theta) + (m33 - m11) u w - d55 q + torque) / m55, eq. [2].

    ``torque`` (N m) is everything applied: tau_q + d_q in the plant, tau_q1 in the ESO's
    model part [12], which uses the same equation on the nominal parameters. ``d55``: the
    damping coefficient at this q if the caller has it already (``quadratic_damping``).
    """
    if d55 is None:
        d55 = quadratic_damping(p.M_q, p.M_qq, q)
    return (-p.m * p.g * p.zg * math.sin(theta) + (p.m33 - p.m11) * u * w - d55 * q + torque) / p.m55


def yaw_acceleration(p, u, v, r, torque, d66=None):
    """r_dot (rad/s^2) = ((m11 - m22) u v - d66 r + torque) / m66, eq. [2] (see pitch_acceleration)."""
    if d66 is None:
        d66 = quadratic_damping(p.N_r, p.N_rr, r)
    return ((p.m11 - p.m22) * u * v - d66 * r + torque) / p.m66


def uniform_noise(seed, channel, slot):
    """Noise value on [-1, 1) for a noise slot: a counter-based generator (splitmix64).

    It depends only on (seed, channel, slot index), never on call order, so the disturbance
    is a function of absolute time and the seed (spec section 2's reproducible ``rand``).
    """
    z = (seed * 0x9E3779B97F4A7C15 + (slot * 2 + channel) * 0xBF58476D1CE4E5B9 + 1) & _MASK64
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK64
    z ^= z >> 31
    return (z >> 11) * (2.0 / 9007199254740992.0) - 1.0


def gaussian_noise_pair(seed, slot):
    """n_q, n_r for a noise slot, independent Gaussians of mean 0 and variance 1/3 (the
    variance of ``uniform_noise``, so A_n means the same noise power in both distributions).

    The Box-Muller transform of the slot's two uniform values: with
    U1 = (1 - uniform_noise(seed, 0, slot)) / 2 in (0, 1] and
    U2 = (1 + uniform_noise(seed, 1, slot)) / 2 in [0, 1),

        n_q = sqrt(-2 ln(U1) / 3) cos(2 pi U2),   n_r = sqrt(-2 ln(U1) / 3) sin(2 pi U2).

    Like ``uniform_noise`` a function of (seed, slot) alone.
    """
    radius = math.sqrt(-2.0 * math.log(0.5 - 0.5 * uniform_noise(seed, 0, slot)) / 3.0)
    angle = 2.0 * math.pi * (0.5 + 0.5 * uniform_noise(seed, 1, slot))
    return radius * math.cos(angle), radius * math.sin(angle)


def noise_values(distribution, seed, slot):
    """n_q, n_r of a noise slot: ``distribution`` is parameters.NOISE_UNIFORM (each uniform
    on [-1, 1), spec section 2) or NOISE_GAUSSIAN (``gaussian_noise_pair``)."""
    if distribution == NOISE_UNIFORM:
        return uniform_noise(seed, 0, slot), uniform_noise(seed, 1, slot)
    if distribution == NOISE_GAUSSIAN:
        return gaussian_noise_pair(seed, slot)
    raise ValueError(f"noise_distribution = {distribution!r}: expected {NOISE_UNIFORM} (uniform) "
                     f"or {NOISE_GAUSSIAN} (Gaussian)")


#: Slots this far from t = 0 are no longer told apart by the float times in them (and C's int64
#: slot index is not much further): there the noise is refused, not drawn from a wrong slot.
MAX_NOISE_SLOTS = 2.0 ** 53


def noise_slot_problem(time, slot_length):
    """Why ``time`` (s) has no noise slot of ``slot_length`` (s) to index, or None."""
    if abs(time) / slot_length < MAX_NOISE_SLOTS:
        return None
    return (f"t = {time:g} s is {abs(time) / slot_length:.3g} noise slots of {slot_length:g} s "
            "from t = 0, beyond 2^53, where the slots cannot be told apart")


def noise_slot_index(time, slot_length):
    """Index of the noise slot holding ``time`` (s); slot k is [k L, (k+1) L)."""
    # A communication point on a boundary computed as k*h may fall a rounding error short.
    return math.floor(time / slot_length + 1e-9)


def disturbance_torques(d, time, q, r, d55, d66, noise_q, noise_r):
    """d_q, d_r (N m), spec section 5:

        d_q = A_n n_q + A_s sin(omega t) + b + f d55 q
        d_r = A_n n_r + A_s cos(omega t) + b + f d66 r

    ``d`` has the attributes of ``parameters.DISTURBANCES``; ``noise_q``, ``noise_r`` are the
    noise values of the current slot (``noise_values``); d55, d66 (the true damping) in N m s/rad.
    """
    if not d.disturbance_enabled:
        return 0.0, 0.0
    d_q = d_r = 0.0
    if d.noise_enabled:
        d_q += d.noise_amplitude * noise_q
        d_r += d.noise_amplitude * noise_r
    if d.sinusoid_enabled:
        d_q += d.sinusoid_amplitude * math.sin(d.sinusoid_frequency * time)
        d_r += d.sinusoid_amplitude * math.cos(d.sinusoid_frequency * time)
    if d.bias_enabled:
        d_q += d.bias
        d_r += d.bias
    if d.damping_error_enabled:
        d_q += d.damping_error_fraction * d55 * q
        d_r += d.damping_error_fraction * d66 * r
    return d_q, d_r


def plant_disturbances(p, time, state, noise_q, noise_r):
    """The disturbance torques acting on the plant in ``state`` at ``time`` (N m)."""
    q, r = state[7], state[8]
    d55 = quadratic_damping(p.M_q, p.M_qq, q)
    d66 = quadratic_damping(p.N_r, p.N_rr, r)
    return disturbance_torques(p, time, q, r, d55, d66, noise_q, noise_r)


def plant_derivatives(p, time, state, tau_q, tau_r, noise_q, noise_r):
    """Time derivative of the plant state, eqs. [1] and [2] with the disturbances applied
    (the pitch and yaw damping computed once for both)."""
    x, y, z, theta, psi, v, w, q, r = state
    u = p.surge_speed
    d55 = quadratic_damping(p.M_q, p.M_qq, q)
    d66 = quadratic_damping(p.N_r, p.N_rr, r)
    d_q, d_r = disturbance_torques(p, time, q, r, d55, d66, noise_q, noise_r)
    return (*kinematics(u, v, w, q, r, theta, psi),
            sway_acceleration(p, u, v, r),
            heave_acceleration(p, u, w, q),
            pitch_acceleration(p, theta, u, w, q, tau_q + d_q, d55),
            yaw_acceleration(p, u, v, r, tau_r + d_r, d66))
