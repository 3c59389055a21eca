/* Path projection and path-following errors: see guidance.h. Each function is the twin of
 * the Python function of the same name in fmu_src/auv_core/guidance.py.
 *
 * The one arithmetic difference to Python left: C99 hypot() is libm's, while CPython's
 * math.hypot (3.8 and later) has its own more accurate algorithm, which also changes between
 * Python versions. They differ by one ulp in about 0.06 % of calls (measured on U_1, U_2
 * arguments here), so a closed loop may drift from the Python twin by ~1e-15 relative (the
 * cross-check test's tolerance is 1e-9). Copying one CPython version's algorithm would pin
 * the C core to that version's rounding, so it is not done. Everything else (sin, cos, atan,
 * atan2, floor, ceil, remainder, pow) is libm in both and agrees bit for bit. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "guidance.h"
#include "plant.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* ``angle`` (rad) wrapped into (-pi, pi]; remainder() is exact, like Python's math.remainder. */
double wrap_angle(double angle)
{
    const double wrapped = remainder(angle, 2.0 * M_PI);
    return wrapped == -M_PI ? M_PI : wrapped;
}

/* cos(difference / 2) (1) of the unwrapped yaw difference psi - psi_p (rad): zero, changing
 * sign, exactly where wrap_angle(difference) jumps by 2 pi (difference an odd multiple of pi),
 * and nowhere else. The event indicator of that jump in the yaw error psi_e [9]. */
double yaw_error_wrap_indicator(double difference)
{
    return cos(0.5 * difference);
}

/* The angle equal to ``raw`` modulo 2 pi that is nearest to ``previous`` (rad). */
double unwrap_angle(double previous, double raw)
{
    return previous + wrap_angle(raw - previous);
}

/* True if the vehicle is within 1e-9 R of the helix axis, where phi is undefined. */
bool on_helix_axis(const PathParameters *path, double x, double y)
{
    return hypot(x - path->path_center_x, y - path->path_center_y) < 1e-9 * path->path_radius;
}

/* True if the guidance has no path point for this state, with why in ``why``: on the helix
 * axis the projection (phi) is undefined, at zero speed U_v = hypot(u, w) = 0 the path pitch
 * of eq. [5] divides by zero. Python's path_point_undefined (a reason or None). */
bool path_point_undefined(const PathParameters *path, double x, double y, double u, double w, char *why,
                          size_t why_size)
{
    const bool on_axis = path->path_type == HELIX && on_helix_axis(path, x, y);
    const bool no_speed = hypot(u, w) == 0.0;
    size_t used = 0;
    if (why_size > 0) why[0] = '\0';
    if (on_axis) {
        snprintf(why, why_size, "vehicle on the helix axis at x = %g m, y = %g m", x, y);
        used = strlen(why);
    }
    if (no_speed && used < why_size) {
        snprintf(why + used, why_size - used, "%sspeed 0 m/s", on_axis ? ", " : "");
    }
    return on_axis || no_speed;
}

/* Polar angle phi (rad, not unwrapped) of the vehicle about the helix axis; false on the
 * axis, where the path point is undefined. */
bool helix_angle(const PathParameters *path, double x, double y, double *phi, char *why, size_t why_size)
{
    const double dx = x - path->path_center_x, dy = y - path->path_center_y;
    if (on_helix_axis(path, x, y)) {
        snprintf(why, why_size, "the vehicle at x = %g m, y = %g m is on the helix axis, "
                 "where the path point is undefined", x, y);
        return false;
    }
    *phi = atan2(dy, dx);
    return true;
}

/* Projection onto the helix (docs/model.md#path-projection), ``phi`` unwrapped in time:
 *     x_p = x_c + R cos(phi),  y_p = y_c + R sin(phi),  psi_p = phi + sigma pi/2
 *     phi' = ((x - x_c) y' - (y - y_c) x') / rho^2
 *     s = sigma R (phi - phi_0),  z_p = z_p0 + slope s,  zdot_p = slope sigma R phi'
 *     r_p = phi',  q_p = 0 */
PathPoint helix_path_point(const PathParameters *path, double x, double y, double x_dot, double y_dot,
                           double phi, double phi_0)
{
    const double dx = x - path->path_center_x, dy = y - path->path_center_y;
    const double phi_rate = (dx * y_dot - dy * x_dot) / (dx * dx + dy * dy);
    const double sigma = (double)path->path_direction, radius = path->path_radius;
    const double arc_length = sigma * radius * (phi - phi_0);
    PathPoint point;
    point.x = path->path_center_x + radius * cos(phi);
    point.y = path->path_center_y + radius * sin(phi);
    point.z = path->path_start_depth + path->path_slope * arc_length;
    point.psi = phi + sigma * 0.5 * M_PI;
    point.z_dot = path->path_slope * sigma * radius * phi_rate;
    point.psi_rate = phi_rate;
    point.pitch_rate = 0.0;
    return point;
}

/* Projection onto the straight line through (line_x, line_y, line_z) with azimuth psi_p:
 *     s = (x - x_l) cos(psi_p) + (y - y_l) sin(psi_p),  z_p = z_l + slope s,
 *     zdot_p = slope (x' cos(psi_p) + y' sin(psi_p)),  r_p = q_p = 0 */
PathPoint line_path_point(const PathParameters *path, double x, double y, double x_dot, double y_dot)
{
    const double cos_a = cos(path->line_azimuth), sin_a = sin(path->line_azimuth);
    const double along = (x - path->line_x) * cos_a + (y - path->line_y) * sin_a;
    PathPoint point;
    point.x = path->line_x + along * cos_a;
    point.y = path->line_y + along * sin_a;
    point.z = path->line_z + path->path_slope * along;
    point.psi = path->line_azimuth;
    point.z_dot = path->path_slope * (x_dot * cos_a + y_dot * sin_a);
    point.psi_rate = 0.0;
    point.pitch_rate = 0.0;
    return point;
}

/* The path point of the configured path type (``phi``, ``phi_0`` used by the helix). */
bool path_point(const PathParameters *path, double x, double y, double x_dot, double y_dot, double phi,
                double phi_0, PathPoint *point, char *why, size_t why_size)
{
    if (path->path_type == HELIX) {
        *point = helix_path_point(path, x, y, x_dot, y_dot, phi, phi_0);
        return true;
    }
    if (path->path_type == STRAIGHT_LINE) {
        *point = line_path_point(path, x, y, x_dot, y_dot);
        return true;
    }
    snprintf(why, why_size, "path_type = %d: expected %d (helix) or %d (straight line)",
             (int)path->path_type, HELIX, STRAIGHT_LINE);
    return false;
}

/* e_v = z - z_p (m), eq. [3]. */
double depth_error(double z, double z_p)
{
    return z - z_p;
}

/* e_h = -(x - x_p) sin(psi_p) + (y - y_p) cos(psi_p) (m), eq. [7]. */
double cross_track_error(double x, double y, double x_p, double y_p, double psi_p)
{
    return -(x - x_p) * sin(psi_p) + (y - y_p) * cos(psi_p);
}

/* U_v, alpha, U_1 (m/s, rad, m/s) and the path pitch theta_p (rad), eq. [5]:
 *     U_v = sqrt(u^2 + w^2),  alpha = atan2(w, u)
 *     U_1 = sqrt(U_v^2 + (zdot_p / cos(theta - alpha))^2)
 *     theta_p = -atan(zdot_p / (U_v cos(theta - alpha))) */
void vertical_plane_speeds(double u, double w, double theta, double z_dot_p,
                           double *U_v, double *alpha, double *U_1, double *theta_p)
{
    const double speed = hypot(u, w);
    double cos_pitch;
    *alpha = atan2(w, u);
    cos_pitch = cos(theta - *alpha);
    *U_1 = hypot(speed, z_dot_p / cos_pitch);
    *theta_p = -atan(z_dot_p / (speed * cos_pitch));
    *U_v = speed;
}

/* U_2 (m/s) and the sideslip beta_h (rad) of eq. [8]:
 *     U_2 = sqrt(U_v^2 cos^2(theta - alpha) + v^2),  beta_h = atan2(v, U_v cos(theta - alpha)) */
void horizontal_plane_speeds(double U_v, double v, double theta, double alpha, double *U_2, double *beta_h)
{
    const double forward = U_v * cos(theta - alpha);
    *U_2 = hypot(forward, v);
    *beta_h = atan2(v, forward);
}

/* e_v' = -U_1 sin(theta_e - alpha) (m/s), eq. [4]. */
double depth_error_rate(double U_1, double theta_e, double alpha)
{
    return -U_1 * sin(theta_e - alpha);
}

/* theta_e' = q - q_p (rad/s), eq. [6]. */
double pitch_error_rate(double q, double q_p)
{
    return q - q_p;
}

/* e_h' = U_2 sin(psi_e + beta_h) (m/s), eq. [8]. */
double cross_track_error_rate(double U_2, double psi_e, double beta_h)
{
    return U_2 * sin(psi_e + beta_h);
}

/* psi_e' = r / cos(theta) - r_p (rad/s), eq. [9]. */
double yaw_error_rate(double r, double theta, double r_p)
{
    return r / cos(theta) - r_p;
}

/* The errors [3], [5], [7] and helper angles of the vehicle relative to ``point``. */
PathErrors path_following_errors(double x, double y, double z, double theta, double psi, double u,
                                 double v, double w, const PathPoint *point)
{
    PathErrors errors;
    double U_v;
    vertical_plane_speeds(u, w, theta, point->z_dot, &U_v, &errors.alpha, &errors.U_1, &errors.theta_p);
    horizontal_plane_speeds(U_v, v, theta, errors.alpha, &errors.U_2, &errors.beta_h);
    errors.e_v = depth_error(z, point->z);
    errors.e_h = cross_track_error(x, y, point->x, point->y, point->psi);
    errors.theta_e = theta - errors.theta_p;
    errors.psi_e = wrap_angle(psi - point->psi);
    return errors;
}

/* Guidance for the measured state: path point, errors and phi.
 * ``phi`` is the helix angle unwrapped next to ``*phi_previous`` (NULL: not yet tracking);
 * ``phi_0`` is the angle where the arc length s starts (NULL: here). Straight lines ignore
 * both and give phi = 0. */
bool follow_path(const PathParameters *path, double x, double y, double z, double theta, double psi,
                 double u, double v, double w, double q, double r, const double *phi_previous,
                 const double *phi_0, PathPoint *point, PathErrors *errors, double *phi,
                 char *why, size_t why_size)
{
    const KinematicRates rates = kinematics(u, v, w, q, r, theta, psi);
    *phi = 0.0;
    if (path->path_type == HELIX) {
        double raw;
        if (!helix_angle(path, x, y, &raw, why, why_size)) {
            return false;
        }
        *phi = phi_previous == NULL ? raw : unwrap_angle(*phi_previous, raw);
    }
    if (!path_point(path, x, y, rates.x_dot, rates.y_dot, *phi, phi_0 == NULL ? *phi : *phi_0,
                    point, why, why_size)) {
        return false;
    }
    *errors = path_following_errors(x, y, z, theta, psi, u, v, w, point);
    return true;
}
