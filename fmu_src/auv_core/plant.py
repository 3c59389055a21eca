"""The 5-DOF underactuated AUV: kinematics [1], kinetics [2], damping and disturbances
(docs/model.md#kinetics). SI units throughout: m, s, rad, m/s, rad/s, kg, kg m^2, N m.

``p`` is any object with the attributes of ``parameters.MODEL`` (a namespace, or an FMU).
The state is the tuple (x, y, z, theta, psi, v, w, q, r); the surge speed u is constant.
"""

import math
from collections import namedtuple

from .parameters import NOISE_GAUSSIAN, NOISE_UNIFORM

STATE_NAMES = ("x", "y", "z", "theta", "psi", "v", "w", "q", "r")

_MASK64 = (1 << 64) - 1


def damping_coefficients(kinetics, v, w, q, r):
    """d22, d33 (kg/s), d55, d66 (kg m^2/s), the diagonal of D(nu) (eq. [2]):

        d22 = -Y_v - Y_vv |v|,  d33 = -Z_w - Z_ww |w|,  d55 = -M_q - M_qq |q|,  d66 = -N_r - N_rr |r|

    from the (negative) hydrodynamic derivatives in ``kinetics`` (``kinetics_constants``) and
    the body velocities v, w (m/s) and rates q, r (rad/s): the positive coefficients
    multiplying each velocity in eq. [2].
    """
    _, _, _, _, _, _, _, _, _, minus_Y_v, Y_vv, minus_Z_w, Z_ww, minus_M_q, M_qq, minus_N_r, N_rr = kinetics
    return (minus_Y_v - Y_vv * abs(v), minus_Z_w - Z_ww * abs(w), minus_M_q - M_qq * abs(q), minus_N_r - N_rr * abs(r))


def kinematics(u, v, w, q, r, theta, psi):
    """Rates of x, y, z (m/s), theta, psi (rad/s) from body velocities, eq. [1] (roll = 0)."""
    return rotated_kinematics(u, v, w, q, r, math.cos(theta), math.sin(theta), math.cos(psi), math.sin(psi))


def rotated_kinematics(u, v, w, q, r, cos_theta, sin_theta, cos_psi, sin_psi):
    """Eq. [1] as ``kinematics``, given the cosines and sines of theta and psi:

        x' = u cos(psi) cos(theta) - v sin(psi) + w cos(psi) sin(theta)
        y' = u sin(psi) cos(theta) + v cos(psi) + w sin(psi) sin(theta)
        z' = -u sin(theta) + w cos(theta),  theta' = q,  psi' = r / cos(theta)
    """
    return (u * cos_psi * cos_theta - v * sin_psi + w * cos_psi * sin_theta,
            u * sin_psi * cos_theta + v * cos_psi + w * sin_psi * sin_theta,
            -u * sin_theta + w * cos_theta, q, r / cos_theta)


KineticsConstants = namedtuple("KineticsConstants", "minus_m11 m11 restoring m33_minus_m11 m11_minus_m22 "
                               "m22 m33 m55 m66 minus_Y_v Y_vv minus_Z_w Z_ww minus_M_q M_qq minus_N_r N_rr")
KineticsConstants.__doc__ = """The parameters' factors of eq. [2] and of the damping
(``kinetics_constants``): -m11, m11, -m g zg (kg m), m33 - m11, m11 - m22, m22, m33 (kg),
m55, m66 (kg m^2), then -Y_v (kg/s), Y_vv (kg/m), -Z_w, Z_ww, -M_q (kg m^2/s), M_qq (kg m^2),
-N_r, N_rr."""


def kinetics_constants(p):
    """The factors of eq. [2] and of ``damping_coefficients`` that depend on the parameters
    alone (``KineticsConstants``), computed once per parameter set: each is the leading
    factor of its term, evaluated in the order written there, so that the equations give the
    same bits as from the parameters themselves."""
    return KineticsConstants(-p.m11, p.m11, -p.m * p.g * p.zg, p.m33 - p.m11, p.m11 - p.m22,
                             p.m22, p.m33, p.m55, p.m66,
                             -p.Y_v, p.Y_vv, -p.Z_w, p.Z_ww, -p.M_q, p.M_qq, -p.N_r, p.N_rr)


def body_accelerations(kinetics, u, v, w, q, r, sin_theta, damping, torque_q, torque_r):
    """v', w' (m/s^2), q', r' (rad/s^2), eq. [2]:

        v' = (-m11 u r - d22 v) / m22
        w' = (m11 u q - d33 w) / m33
        q' = (-m g zg sin(theta) + (m33 - m11) u w - d55 q + torque_q) / m55
        r' = ((m11 - m22) u v - d66 r + torque_r) / m66

    ``kinetics``: the parameters' factors (``kinetics_constants``); ``damping``: (d22, d33,
    d55, d66) at this state (``damping_coefficients``); the torques (N m) are everything
    applied: tau + d in the plant, tau_1 in the ESO's model part [12], which uses the same
    equation on the nominal parameters.
    """
    d22, d33, d55, d66 = damping
    minus_m11, m11, restoring, m33_minus_m11, m11_minus_m22, m22, m33, m55, m66, _, _, _, _, _, _, _, _ = kinetics
    return ((minus_m11 * u * r - d22 * v) / m22,
            (m11 * u * q - d33 * w) / m33,
            (restoring * sin_theta + m33_minus_m11 * u * w - d55 * q + torque_q) / m55,
            (m11_minus_m22 * u * v - d66 * r + torque_r) / m66)


def uniform_noise(seed, channel, slot):
    """Noise value on [-1, 1) for a noise slot: a counter-based generator (splitmix64).

    It depends only on (seed, channel, slot index), never on call order, so the disturbance
    is a function of absolute time and the seed (the reproducible ``rand`` of docs/model.md#noise).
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
    on [-1, 1), docs/model.md#noise) or NOISE_GAUSSIAN (``gaussian_noise_pair``)."""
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


def external_disturbances(d, time, noise_q, noise_r):
    """The parts of d_q, d_r (N m) that depend on time alone, the paper's section 5:

        A_n n_q + A_s sin(omega t) + b,   A_n n_r + A_s cos(omega t) + b

    each term as switched on in ``d`` (the attributes of ``parameters.DISTURBANCES``);
    ``noise_q``, ``noise_r``: the noise values of the current slot (``noise_values``).
    ``disturbance_torques`` adds the damping error.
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
    return d_q, d_r


def disturbance_torques(d, external, q, r, d55, d66):
    """d_q, d_r (N m), the paper's section 5 (docs/model.md#disturbances):

        d_q = A_n n_q + A_s sin(omega t) + b + f d55 q
        d_r = A_n n_r + A_s cos(omega t) + b + f d66 r

    ``external``: the first three terms (``external_disturbances``); the last, the damping
    error, from the true damping d55, d66 (N m s/rad) and q, r (rad/s).
    """
    d_q, d_r = external
    if d.disturbance_enabled and d.damping_error_enabled:
        d_q += d.damping_error_fraction * d55 * q
        d_r += d.damping_error_fraction * d66 * r
    return d_q, d_r


def plant_disturbances(p, kinetics, time, state, noise_q, noise_r):
    """The disturbance torques acting on the plant in ``state`` at ``time`` (N m);
    ``kinetics`` is ``kinetics_constants(p)``."""
    q, r = state[7], state[8]
    _, _, d55, d66 = damping_coefficients(kinetics, state[5], state[6], q, r)
    return disturbance_torques(p, external_disturbances(p, time, noise_q, noise_r), q, r, d55, d66)


def plant_derivatives(p, kinetics, tau_q, tau_r, noise_q, noise_r, time, state):
    """Time derivative of the plant state at ``time`` (s), eqs. [1] and [2] with the
    disturbances applied, for the torques tau_q, tau_r (N m) and the noise values of the slot
    (the leading arguments, with ``kinetics_constants(p)``, so that ``functools.partial`` can
    hold them over a piece)."""
    x, y, z, theta, psi, v, w, q, r = state
    u = p.surge_speed
    cos_theta, sin_theta = math.cos(theta), math.sin(theta)
    damping = damping_coefficients(kinetics, v, w, q, r)
    d_q, d_r = disturbance_torques(p, external_disturbances(p, time, noise_q, noise_r), q, r, damping[2], damping[3])
    return (rotated_kinematics(u, v, w, q, r, cos_theta, sin_theta, math.cos(psi), math.sin(psi))
            + body_accelerations(kinetics, u, v, w, q, r, sin_theta, damping, tau_q + d_q, tau_r + d_r))
