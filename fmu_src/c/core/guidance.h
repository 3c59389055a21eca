/* Path projection and path-following errors, eqs. [3]-[9] (docs/model.md#guidance): the C twin of
 * fmu_src/auv_core/guidance.py. Two path types, the cylindrical helix (default) and a
 * straight line. Units: m, rad, m/s, rad/s.
 *
 * Python's GuidanceError becomes a false return with the same message in ``why``; Python's
 * None for "no previous phi" / "no phi_0 yet" becomes a NULL pointer. */
#ifndef AUV_GUIDANCE_H
#define AUV_GUIDANCE_H

#include <stdbool.h>
#include <stddef.h>

#include "parameters.h"

/* The path point followed: position (m), tangent angle psi_p (rad), its depth rate zdot_p
 * (m/s), and the path-angle rates r_p = psi_p' and q_p = theta_p' (rad/s). */
typedef struct {
    double x, y, z, psi, z_dot, psi_rate, pitch_rate;
} PathPoint;

/* Depth and cross-track errors (m), pitch and yaw errors (rad), angle of attack alpha,
 * sideslip beta_h and path pitch theta_p (rad), speeds U_1, U_2 (m/s). */
typedef struct {
    double e_v, e_h, theta_e, psi_e, alpha, beta_h, theta_p, U_1, U_2;
} PathErrors;

double wrap_angle(double angle);
double yaw_error_wrap_indicator(double difference);
double unwrap_angle(double previous, double raw);
bool on_helix_axis(const PathParameters *path, double x, double y);
bool path_point_undefined(const PathParameters *path, double x, double y, double u, double w, char *why,
                          size_t why_size);
bool helix_angle(const PathParameters *path, double x, double y, double *phi, char *why, size_t why_size);
PathPoint helix_path_point(const PathParameters *path, double x, double y, double x_dot, double y_dot,
                           double phi, double phi_0);
PathPoint line_path_point(const PathParameters *path, double x, double y, double x_dot, double y_dot);
bool path_point(const PathParameters *path, double x, double y, double x_dot, double y_dot, double phi,
                double phi_0, PathPoint *point, char *why, size_t why_size);
double depth_error(double z, double z_p);
double cross_track_error(double x, double y, double x_p, double y_p, double psi_p);
void vertical_plane_speeds(double u, double w, double theta, double z_dot_p,
                           double *U_v, double *alpha, double *U_1, double *theta_p);
void horizontal_plane_speeds(double U_v, double v, double theta, double alpha, double *U_2, double *beta_h);
double depth_error_rate(double U_1, double theta_e, double alpha);
double pitch_error_rate(double q, double q_p);
double cross_track_error_rate(double U_2, double psi_e, double beta_h);
double yaw_error_rate(double r, double theta, double r_p);
PathErrors path_following_errors(double x, double y, double z, double theta, double psi, double u,
                                 double v, double w, const PathPoint *point);
bool follow_path(const PathParameters *path, double x, double y, double z, double theta, double psi,
                 double u, double v, double w, double q, double r, const double *phi_previous,
                 const double *phi_0, PathPoint *point, PathErrors *errors, double *phi,
                 char *why, size_t why_size);

#endif
