/* The 5-DOF underactuated AUV: kinematics [1], kinetics [2], damping and disturbances
 * (docs/model.md#kinetics); the C twin of fmu_src/auv_core/plant.py, function for function, with the
 * same argument order and the same arithmetic order, so both agree to rounding.
 * SI units throughout: m, s, rad, m/s, rad/s, kg, kg m^2, N m.
 *
 * Where the Python functions take one object ``p`` carrying both the model and the
 * disturbance attributes, the C functions take the two generated parameter structs
 * (parameters.h) side by side: ``p`` (MODEL) first, then ``d`` (DISTURBANCES). */
#ifndef AUV_PLANT_H
#define AUV_PLANT_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "parameters.h"

/* The state (x, y, z, theta, psi, v, w, q, r), as plant.STATE_NAMES; u is a parameter. */
enum { STATE_X, STATE_Y, STATE_Z, STATE_THETA, STATE_PSI, STATE_V, STATE_W, STATE_Q, STATE_R,
       STATE_SIZE };

typedef struct {
    double x_dot, y_dot, z_dot, theta_dot, psi_dot;
} KinematicRates;

double quadratic_damping(double linear, double quadratic, double velocity);
KinematicRates kinematics(double u, double v, double w, double q, double r, double theta, double psi);
double sway_acceleration(const ModelParameters *p, double u, double v, double r);
double heave_acceleration(const ModelParameters *p, double u, double w, double q);
double pitch_acceleration(const ModelParameters *p, double theta, double u, double w, double q,
                          double torque);
double yaw_acceleration(const ModelParameters *p, double u, double v, double r, double torque);
double uniform_noise(int64_t seed, int channel, int64_t slot);
void gaussian_noise_pair(int64_t seed, int64_t slot, double *noise_q, double *noise_r);
void noise_values(int32_t distribution, int64_t seed, int64_t slot, double *noise_q, double *noise_r);
int64_t noise_slot_index(double time, double slot_length);
/* plant.MAX_NOISE_SLOTS: 2^53 */
#define MAX_NOISE_SLOTS 9007199254740992.0
bool noise_slot_problem(double time, double slot_length, char *why, size_t why_size);
void disturbance_torques(const DisturbancesParameters *d, double time, double q, double r,
                         double d55, double d66, double noise_q, double noise_r,
                         double *d_q, double *d_r);
void plant_disturbances(const ModelParameters *p, const DisturbancesParameters *d, double time,
                        const double state[STATE_SIZE], double noise_q, double noise_r,
                        double *d_q, double *d_r);
void plant_derivatives(const ModelParameters *p, const DisturbancesParameters *d, double time,
                       const double state[STATE_SIZE], double tau_q, double tau_r,
                       double noise_q, double noise_r, double rate[STATE_SIZE]);

#endif
