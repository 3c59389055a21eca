"""Path projection and path-following errors, eqs. [3]-[9] (docs/model.md#guidance).

The path point followed is the orthogonal projection of the vehicle onto the path. Two path
types: the cylindrical helix (the default) and a straight line. ``path`` is any object with
the attributes of ``parameters.PATH``. Units: m, rad, m/s, rad/s.
"""

import math
from collections import namedtuple

from .parameters import HELIX, STRAIGHT_LINE
from .plant import kinematics

PathPoint = namedtuple("PathPoint", "x y z psi z_dot psi_rate pitch_rate")
PathPoint.__doc__ = """The path point followed: position (m), tangent angle psi_p (rad), its
depth rate zdot_p (m/s), and the path-angle rates r_p = psi_p' and q_p = theta_p' (rad/s)."""

PathErrors = namedtuple("PathErrors", "e_v e_h theta_e psi_e alpha beta_h theta_p U_1 U_2")
PathErrors.__doc__ = """Depth and cross-track errors (m), pitch and yaw errors (rad), angle of
attack alpha, sideslip beta_h and path pitch theta_p (rad), speeds U_1, U_2 (m/s)."""


#: Builds a named tuple from a tuple of its fields in one C call (the class's own __new__ is a
#: Python function: three of them a step cost the controller some 0.4 us).
new_record = tuple.__new__


class GuidanceError(ValueError):
    """The vehicle is where the path point is undefined (e.g. on the helix axis)."""


def wrap_angle(angle):
    """``angle`` (rad) wrapped into (-pi, pi]."""
    wrapped = math.remainder(angle, 2.0 * math.pi)
    return math.pi if wrapped == -math.pi else wrapped


def yaw_error_wrap_indicator(difference):
    """cos(difference / 2) (1) of the unwrapped yaw difference psi - psi_p (rad): zero, changing
    sign, exactly where ``wrap_angle(difference)`` jumps by 2 pi (difference an odd multiple of
    pi), and nowhere else. The event indicator of that jump in the yaw error psi_e [9]."""
    return math.cos(0.5 * difference)


def unwrap_angle(previous, raw):
    """The angle equal to ``raw`` modulo 2 pi that is nearest to ``previous`` (rad)."""
    return previous + wrap_angle(raw - previous)


def on_helix_axis(path, x, y):
    """True if the vehicle is within 1e-9 R of the helix axis, where phi is undefined."""
    return math.hypot(x - path.path_center_x, y - path.path_center_y) < 1e-9 * path.path_radius


def path_point_undefined(path, x, y, u, w):
    """Why the guidance has no path point for this state, or None if it has one.

    Two degenerate inputs: on the helix axis the projection (phi) is undefined, and at zero
    speed U_v = hypot(u, w) = 0 the path pitch theta_p of eq. [5] divides by zero. A
    controller uses this before it has engaged, to tell "not measured yet" from a refusal.
    """
    reasons = []
    if path.path_type == HELIX and on_helix_axis(path, x, y):
        reasons.append(f"vehicle on the helix axis at x = {x:g} m, y = {y:g} m")
    if math.hypot(u, w) == 0.0:
        reasons.append("speed 0 m/s")
    return ", ".join(reasons) or None


def helix_angle(path, x, y):
    """Polar angle phi (rad, not unwrapped) of the vehicle about the helix axis."""
    dx, dy = x - path.path_center_x, y - path.path_center_y
    if on_helix_axis(path, x, y):
        raise GuidanceError(f"the vehicle at x = {x:g} m, y = {y:g} m is on the helix axis, "
                            "where the path point is undefined")
    return math.atan2(dy, dx)


def helix_path_point(path, x, y, x_dot, y_dot, phi, phi_0):
    """Projection onto the helix (docs/model.md#path-projection), ``phi`` unwrapped in time:

        x_p = x_c + R cos(phi),  y_p = y_c + R sin(phi),  psi_p = phi + sigma pi/2
        phi' = ((x - x_c) y' - (y - y_c) x') / rho^2
        s = sigma R (phi - phi_0),  z_p = z_p0 + slope s,  zdot_p = slope sigma R phi'
        r_p = phi',  q_p = 0
    """
    dx, dy = x - path.path_center_x, y - path.path_center_y
    phi_rate = (dx * y_dot - dy * x_dot) / (dx * dx + dy * dy)
    sigma, radius = path.path_direction, path.path_radius
    arc_length = sigma * radius * (phi - phi_0)
    return new_record(PathPoint, (
        path.path_center_x + radius * math.cos(phi),  # x
        path.path_center_y + radius * math.sin(phi),  # y
        path.path_start_depth + path.path_slope * arc_length,  # z
        phi + sigma * 0.5 * math.pi,  # psi
        path.path_slope * sigma * radius * phi_rate,  # z_dot
        phi_rate,  # psi_rate
        0.0,  # pitch_rate
    ))


def line_path_point(path, x, y, x_dot, y_dot):
    """Projection onto the straight line through (line_x, line_y, line_z) with azimuth psi_p:

        s = (x - x_l) cos(psi_p) + (y - y_l) sin(psi_p),  z_p = z_l + slope s,
        zdot_p = slope (x' cos(psi_p) + y' sin(psi_p)),  r_p = q_p = 0
    """
    cos_a, sin_a = math.cos(path.line_azimuth), math.sin(path.line_azimuth)
    along = (x - path.line_x) * cos_a + (y - path.line_y) * sin_a
    return PathPoint(
        x=path.line_x + along * cos_a,
        y=path.line_y + along * sin_a,
        z=path.line_z + path.path_slope * along,
        psi=path.line_azimuth,
        z_dot=path.path_slope * (x_dot * cos_a + y_dot * sin_a),
        psi_rate=0.0,
        pitch_rate=0.0,
    )


def path_point(path, x, y, x_dot, y_dot, phi, phi_0):
    """The path point of the configured path type (``phi``, ``phi_0`` used by the helix)."""
    if path.path_type == HELIX:
        return helix_path_point(path, x, y, x_dot, y_dot, phi, phi_0)
    if path.path_type == STRAIGHT_LINE:
        return line_path_point(path, x, y, x_dot, y_dot)
    raise GuidanceError(f"path_type = {path.path_type!r}: expected {HELIX} (helix) "
                        f"or {STRAIGHT_LINE} (straight line)")


def depth_error(z, z_p):
    """e_v = z - z_p (m), eq. [3]."""
    return z - z_p


def cross_track_error(x, y, x_p, y_p, psi_p):
    """e_h = -(x - x_p) sin(psi_p) + (y - y_p) cos(psi_p) (m), eq. [7]."""
    return -(x - x_p) * math.sin(psi_p) + (y - y_p) * math.cos(psi_p)


def vertical_plane_speeds(u, w, theta, z_dot_p):
    """U_v, alpha, U_1 (m/s, rad, m/s) and the path pitch theta_p (rad), eq. [5]:

        U_v = sqrt(u^2 + w^2),  alpha = atan2(w, u)
        U_1 = sqrt(U_v^2 + (zdot_p / cos(theta - alpha))^2)
        theta_p = -atan(zdot_p / (U_v cos(theta - alpha)))
    """
    speed = math.hypot(u, w)
    alpha = math.atan2(w, u)
    cos_pitch = math.cos(theta - alpha)
    U_1 = math.hypot(speed, z_dot_p / cos_pitch)
    theta_p = -math.atan(z_dot_p / (speed * cos_pitch))
    return speed, alpha, U_1, theta_p


def horizontal_plane_speeds(U_v, v, theta, alpha):
    """U_2 (m/s) and the sideslip beta_h (rad) of eq. [8]:

        U_2 = sqrt(U_v^2 cos^2(theta - alpha) + v^2),  beta_h = atan2(v, U_v cos(theta - alpha))
    """
    forward = U_v * math.cos(theta - alpha)
    return math.hypot(forward, v), math.atan2(v, forward)


def depth_error_rate(U_1, theta_e, alpha):
    """e_v' = -U_1 sin(theta_e - alpha) (m/s), eq. [4]."""
    return -U_1 * math.sin(theta_e - alpha)


def pitch_error_rate(q, q_p):
    """theta_e' = q - q_p (rad/s), eq. [6]."""
    return q - q_p


def cross_track_error_rate(U_2, psi_e, beta_h):
    """e_h' = U_2 sin(psi_e + beta_h) (m/s), eq. [8]."""
    return U_2 * math.sin(psi_e + beta_h)


def yaw_error_rate(r, theta, r_p):
    """psi_e' = r / cos(theta) - r_p (rad/s), eq. [9]."""
    return r / math.cos(theta) - r_p


def path_following_errors(x, y, z, theta, psi, u, v, w, point):
    """The errors [3], [5], [7] and helper angles of the vehicle relative to ``point``."""
    U_v, alpha, U_1, theta_p = vertical_plane_speeds(u, w, theta, point.z_dot)
    U_2, beta_h = horizontal_plane_speeds(U_v, v, theta, alpha)
    x_p, y_p, z_p, psi_p = point[:4]
    return new_record(PathErrors, (
        depth_error(z, z_p),  # e_v
        cross_track_error(x, y, x_p, y_p, psi_p),  # e_h
        theta - theta_p,  # theta_e
        wrap_angle(psi - psi_p),  # psi_e
        alpha, beta_h, theta_p, U_1, U_2,
    ))


def follow_path(path, x, y, z, theta, psi, u, v, w, q, r, phi_previous=None, phi_0=None):
    """Guidance for the measured state: (path point, errors, phi).

    ``phi`` is the helix angle unwrapped next to ``phi_previous`` (None: not yet tracking);
    ``phi_0`` is the angle where the arc length s starts (None: here). Straight lines ignore
    both and return phi = 0.
    """
    x_dot, y_dot, _, _, _ = kinematics(u, v, w, q, r, theta, psi)
    if path.path_type == HELIX:
        raw = helix_angle(path, x, y)
        phi = raw if phi_previous is None else unwrap_angle(phi_previous, raw)
        point = helix_path_point(path, x, y, x_dot, y_dot, phi, phi if phi_0 is None else phi_0)
    else:  # a line (path_point refuses any other type): no angle
        phi = 0.0
        point = path_point(path, x, y, x_dot, y_dot, phi, phi)
    return point, path_following_errors(x, y, z, theta, psi, u, v, w, point), phi
