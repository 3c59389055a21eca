/* The AUV plant (docs/model.md#kinetics): see plant.h. Each function is the twin of the Python
 * function of the same name in fmu_src/auv_core/plant.py; keep their arithmetic in step
 * (the native/Python cross-check test pins them together to 1e-9 relative). */
#include <math.h>
#include <stdio.h>

#include "plant.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* Damping coefficient d = -X - X_|x| |velocity| (eq. [2]: d22, d33, d55, d66).
 * ``linear`` and ``quadratic`` are the (negative) hydrodynamic derivatives, e.g. Y_v in kg/s
 * and Y_vv in kg/m for d22 in kg/s; the result is the positive coefficient of velocity. */
double quadratic_damping(double linear, double quadratic, double velocity)
{
    return -linear - quadratic * fabs(velocity);
}

/* Rates of x, y, z (m/s), theta, psi (rad/s) from body velocities, eq. [1] (roll = 0). */
KinematicRates kinematics(double u, double v, double w, double q, double r, double theta, double psi)
{
    const double cos_theta = cos(theta), sin_theta = sin(theta);
    const double cos_psi = cos(psi), sin_psi = sin(psi);
    KinematicRates rates;
    rates.x_dot = u * cos_psi * cos_theta - v * sin_psi + w * cos_psi * sin_theta;
    rates.y_dot = u * sin_psi * cos_theta + v * cos_psi + w * sin_psi * sin_theta;
    rates.z_dot = -u * sin_theta + w * cos_theta;
    rates.theta_dot = q;
    rates.psi_dot = r / cos_theta;
    return rates;
}

/* v_dot (m/s^2) = (-m11 u r - d22 v) / m22, eq. [2]. */
double sway_acceleration(const ModelParameters *p, double u, double v, double r)
{
    const double d22 = quadratic_damping(p->Y_v, p->Y_vv, v);
    return (-p->m11 * u * r - d22 * v) / p->m22;
}

/* w_dot (m/s^2) = (m11 u q - d33 w) / m33, eq. [2]. */
double heave_acceleration(const ModelParameters *p, double u, double w, double q)
{
    const double d33 = quadratic_damping(p->Z_w, p->Z_ww, w);
    return (p->m11 * u * q - d33 * w) / p->m33;
}

/* q_dot (rad/s^2) = (-m g zg sin(theta) + (m33 - m11) u w - d55 q + torque) / m55, eq. [2].
 * ``torque`` (N m) is everything applied: tau_q + d_q in the plant, tau_q1 in the ESO's model
 * part [12], which uses the same equation on the nominal parameters. */
double pitch_acceleration(const ModelParameters *p, double theta, double u, double w, double q,
                          double torque)
{
    const double d55 = quadratic_damping(p->M_q, p->M_qq, q);
    return (-p->m * p->g * p->zg * sin(theta) + (p->m33 - p->m11) * u * w - d55 * q + torque) / p->m55;
}

/* r_dot (rad/s^2) = ((m11 - m22) u v - d66 r + torque) / m66, eq. [2] (see pitch_acceleration). */
double yaw_acceleration(const ModelParameters *p, double u, double v, double r, double torque)
{
    const double d66 = quadratic_damping(p->N_r, p->N_rr, r);
    return ((p->m11 - p->m22) * u * v - d66 * r + torque) / p->m66;
}

/* Noise value on [-1, 1) for a noise slot: a counter-based generator (splitmix64).
 * It depends only on (seed, channel, slot index), never on call order, so the disturbance is
 * a function of absolute time and the seed (the reproducible ``rand`` of docs/model.md#noise). The
 * unsigned 64-bit wrap-around is Python's ``& _MASK64``, negative slots included (two's
 * complement). */
double uniform_noise(int64_t seed, int channel, int64_t slot)
{
    uint64_t z = (uint64_t)seed * UINT64_C(0x9E3779B97F4A7C15)
                 + ((uint64_t)slot * 2u + (uint64_t)channel) * UINT64_C(0xBF58476D1CE4E5B9) + 1u;
    z = (z ^ (z >> 30)) * UINT64_C(0xBF58476D1CE4E5B9);
    z = (z ^ (z >> 27)) * UINT64_C(0x94D049BB133111EB);
    z ^= z >> 31;
    return (double)(z >> 11) * (2.0 / 9007199254740992.0) - 1.0;
}

/* n_q, n_r for a noise slot, independent Gaussians of mean 0 and variance 1/3 (the variance
 * of uniform_noise, so A_n means the same noise power in both distributions): the Box-Muller
 * transform of the slot's two uniform values, with
 * U1 = (1 - uniform_noise(seed, 0, slot)) / 2 in (0, 1], U2 = (1 + uniform_noise(seed, 1, slot)) / 2,
 *     n_q = sqrt(-2 ln(U1) / 3) cos(2 pi U2),   n_r = sqrt(-2 ln(U1) / 3) sin(2 pi U2). */
void gaussian_noise_pair(int64_t seed, int64_t slot, double *noise_q, double *noise_r)
{
    const double radius = sqrt(-2.0 * log(0.5 - 0.5 * uniform_noise(seed, 0, slot)) / 3.0);
    const double angle = 2.0 * M_PI * (0.5 + 0.5 * uniform_noise(seed, 1, slot));
    *noise_q = radius * cos(angle);
    *noise_r = radius * sin(angle);
}

/* n_q, n_r of a noise slot: ``distribution`` NOISE_GAUSSIAN gives gaussian_noise_pair, any
 * other the uniform values on [-1, 1) of docs/model.md#noise. (Python refuses a distribution that
 * is neither 1 nor 2; the FMU's range [1, 2] keeps such a value from reaching either.) */
void noise_values(int32_t distribution, int64_t seed, int64_t slot, double *noise_q, double *noise_r)
{
    if (distribution == NOISE_GAUSSIAN) {
        gaussian_noise_pair(seed, slot, noise_q, noise_r);
        return;
    }
    *noise_q = uniform_noise(seed, 0, slot);
    *noise_r = uniform_noise(seed, 1, slot);
}

/* True, and why, if ``time`` (s) has no noise slot of ``slot_length`` (s) to index. */
bool noise_slot_problem(double time, double slot_length, char *why, size_t why_size)
{
    if (fabs(time) / slot_length < MAX_NOISE_SLOTS) return false;
    snprintf(why, why_size, "t = %g s is %.3g noise slots of %g s from t = 0, beyond 2^53, where the slots "
             "cannot be told apart", time, fabs(time) / slot_length, slot_length);
    return true;
}

/* Index of the noise slot holding ``time`` (s); slot k is [k L, (k+1) L). */
int64_t noise_slot_index(double time, double slot_length)
{
    /* A communication point on a boundary computed as k*h may fall a rounding error short. */
    return (int64_t)floor(time / slot_length + 1e-9);
}

/* d_q, d_r (N m), the paper's section 5 (docs/model.md#disturbances):
 *     d_q = A_n n_q + A_s sin(omega t) + b + f d55 q
 *     d_r = A_n n_r + A_s cos(omega t) + b + f d66 r
 * ``noise_q``, ``noise_r`` are the noise values of the current slot (noise_values); d55, d66 (the true
 * damping) in N m s/rad. */
void disturbance_torques(const DisturbancesParameters *d, double time, double q, double r,
                         double d55, double d66, double noise_q, double noise_r,
                         double *d_q, double *d_r)
{
    *d_q = *d_r = 0.0;
    if (!d->disturbance_enabled) {
        return;
    }
    if (d->noise_enabled) {
        *d_q += d->noise_amplitude * noise_q;
        *d_r += d->noise_amplitude * noise_r;
    }
    if (d->sinusoid_enabled) {
        *d_q += d->sinusoid_amplitude * sin(d->sinusoid_frequency * time);
        *d_r += d->sinusoid_amplitude * cos(d->sinusoid_frequency * time);
    }
    if (d->bias_enabled) {
        *d_q += d->bias;
        *d_r += d->bias;
    }
    if (d->damping_error_enabled) {
        *d_q += d->damping_error_fraction * d55 * q;
        *d_r += d->damping_error_fraction * d66 * r;
    }
}

/* The disturbance torques acting on the plant in ``state`` at ``time`` (N m). */
void plant_disturbances(const ModelParameters *p, const DisturbancesParameters *d, double time,
                        const double state[STATE_SIZE], double noise_q, double noise_r,
                        double *d_q, double *d_r)
{
    const double q = state[STATE_Q], r = state[STATE_R];
    const double d55 = quadratic_damping(p->M_q, p->M_qq, q);
    const double d66 = quadratic_damping(p->N_r, p->N_rr, r);
    disturbance_torques(d, time, q, r, d55, d66, noise_q, noise_r, d_q, d_r);
}

/* Time derivative of the plant state, eqs. [1] and [2] with the disturbances applied. */
void plant_derivatives(const ModelParameters *p, const DisturbancesParameters *d, double time,
                       const double state[STATE_SIZE], double tau_q, double tau_r,
                       double noise_q, double noise_r, double rate[STATE_SIZE])
{
    const double theta = state[STATE_THETA], psi = state[STATE_PSI];
    const double v = state[STATE_V], w = state[STATE_W], q = state[STATE_Q], r = state[STATE_R];
    const double u = p->surge_speed;
    double d_q, d_r;
    KinematicRates kinematic;
    plant_disturbances(p, d, time, state, noise_q, noise_r, &d_q, &d_r);
    kinematic = kinematics(u, v, w, q, r, theta, psi);
    rate[STATE_X] = kinematic.x_dot;
    rate[STATE_Y] = kinematic.y_dot;
    rate[STATE_Z] = kinematic.z_dot;
    rate[STATE_THETA] = kinematic.theta_dot;
    rate[STATE_PSI] = kinematic.psi_dot;
    rate[STATE_V] = sway_acceleration(p, u, v, r);
    rate[STATE_W] = heave_acceleration(p, u, w, q);
    rate[STATE_Q] = pitch_acceleration(p, theta, u, w, q, tau_q + d_q);
    rate[STATE_R] = yaw_acceleration(p, u, v, r, tau_r + d_r);
}
