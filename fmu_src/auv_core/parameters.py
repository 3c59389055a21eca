"""The one table of parameter defaults, with units: the FMUs, the SSP parameter sets and the
tests all read their numbers from here (the paper's section 5; docs/model.md#choices marks the
project's own).
"""

from dataclasses import dataclass
from types import SimpleNamespace

from .baseline_gains import bandwidth_matched_backstepping_gains


@dataclass(frozen=True)
class Parameter:
    name: str
    default: object
    unit: str
    description: str
    min: float = None
    max: float = None
    exclusive_min: bool = False


def defaults(*tables):
    """The defaults of ``tables`` as a namespace (attribute per parameter name)."""
    return SimpleNamespace(**{p.name: p.default for table in tables for p in table})


def _positive(name, default, unit, description):
    return Parameter(name, default, unit, description, min=0.0, exclusive_min=True)


#: Rigid-body, added-mass and damping coefficients (docs/model.md#kinetics). The plant uses them as
#: the true vehicle, the controllers as their nominal model.
MODEL = (
    _positive("m", 185.0, "kg", "vehicle mass"),
    Parameter("zg", 0.02, "m", "metacentric offset in the restoring moment m g zg sin(theta)"),
    _positive("g", 9.81, "m/s2", "gravitational acceleration"),
    _positive("m11", 215.0, "kg", "surge mass including added mass, m - X_udot"),
    _positive("m22", 265.0, "kg", "sway mass including added mass, m - Y_vdot"),
    _positive("m33", 265.0, "kg", "heave mass including added mass, m - Z_wdot"),
    _positive("m55", 80.0, "kg.m2", "pitch inertia including added inertia, Iyy - M_qdot"),
    _positive("m66", 80.0, "kg.m2", "yaw inertia including added inertia, Izz - N_rdot"),
    Parameter("Y_v", -300.0, "kg/s", "linear sway damping coefficient", max=0.0),
    Parameter("Y_vv", -200.0, "kg/m", "quadratic sway damping coefficient", max=0.0),
    Parameter("Z_w", -300.0, "kg/s", "linear heave damping coefficient", max=0.0),
    Parameter("Z_ww", -200.0, "kg/m", "quadratic heave damping coefficient", max=0.0),
    Parameter("M_q", -50.0, "kg.m2/s", "linear pitch damping coefficient", max=0.0),
    Parameter("M_qq", -100.0, "kg.m2", "quadratic pitch damping coefficient", max=0.0),
    Parameter("N_r", -50.0, "kg.m2/s", "linear yaw damping coefficient", max=0.0),
    Parameter("N_rr", -100.0, "kg.m2", "quadratic yaw damping coefficient", max=0.0),
    _positive("surge_speed", 1.0, "m/s", "constant surge velocity u"),
)

#: Initial state of the vehicle (the paper's section 5, docs/model.md#initial-state).
INITIAL_STATE = (
    Parameter("x0", 0.0, "m", "initial north position x"),
    Parameter("y0", 20.0, "m", "initial east position y"),
    Parameter("z0", 0.0, "m", "initial depth z (positive down)"),
    Parameter("theta0", 0.0, "rad", "initial pitch angle", min=-1.5, max=1.5),
    Parameter("psi0", 0.0, "rad", "initial yaw angle"),
    Parameter("v0", 0.0, "m/s", "initial sway velocity"),
    Parameter("w0", 0.0, "m/s", "initial heave velocity"),
    Parameter("q0", 0.0, "rad/s", "initial pitch rate"),
    Parameter("r0", 0.0, "rad/s", "initial yaw rate"),
)

#: Distributions of the noise n(t) (Integer parameter ``noise_distribution``): uniform on
#: [-1, 1), the project's reading of the paper's ``rand`` (docs/model.md#noise), and a
#: Gaussian of the same variance 1/3.
NOISE_UNIFORM, NOISE_GAUSSIAN = 1, 2

#: Disturbances d_q, d_r of section 5, term by term, each with its switch.
DISTURBANCES = (
    Parameter("disturbance_enabled", True, "", "master switch: false turns every disturbance term off"),
    Parameter("noise_enabled", True, "", "noise term A_n n(t) on"),
    Parameter("noise_distribution", NOISE_UNIFORM, "",
              "distribution of n(t): 1 uniform on [-1, 1) (the paper's zero-mean rand, docs/model.md#noise), "
              "2 Gaussian with the same variance 1/3 (unbounded: |n| > 1 in 8.3 % of the slots)",
              min=NOISE_UNIFORM, max=NOISE_GAUSSIAN),
    Parameter("noise_amplitude", 1.0, "N.m", "noise amplitude A_n", min=0.0),
    Parameter("noise_seed", 1, "", "seed of the noise; the noise depends only on it and absolute time", min=0),
    _positive("noise_slot", 0.1, "s", "the noise is held constant over slots of this length "
              "(down to a communication step or less)"),
    Parameter("sinusoid_enabled", True, "", "slow sinusoid term on"),
    Parameter("sinusoid_amplitude", 3.0, "N.m", "slow sinusoid amplitude"),
    Parameter("sinusoid_frequency", 0.01, "rad/s", "slow sinusoid angular frequency"),
    Parameter("bias_enabled", True, "", "constant bias term on"),
    Parameter("bias", 1.0, "N.m", "constant bias torque"),
    Parameter("damping_error_enabled", True, "", "internal term: damping the controller does not know"),
    Parameter("damping_error_fraction", 0.2, "1", "fraction of d55 q (d66 r) added as disturbance"),
)

#: What the vehicle's fins could deliver at the paper's 1 m/s: REMUS 100's fin moment
#: coefficient M_uu_delta_s = N_uu_delta_r = -6.15 kg/rad (Prestero 2001, MIT/WHOI thesis
#: "Verification of a six-degree of freedom simulation model for the REMUS AUV"), scaled
#: to this vehicle's mass by geometric similarity (moment ~ length^3 ~ mass: 185 / 30.5 kg,
#: REMUS 100 weighing 299 N), at the 20 degree fin limit of Fossen's REMUS 100 model (MSS
#: toolbox, VESSELS/remus100.m): 6.15 * 6.07 * 0.349 rad * (1 m/s)^2 = 13 N m.
FIN_MOMENT_LIMIT = 13.0
#: The time constant of Fossen's first-order fin servo (T_delta in PythonVehicleSimulator's
#: remus100.py). Such a servo moves fastest in a full reversal, from -delta_max to +delta_max,
#: at 2 delta_max / T at first: the rate limit below, which it never exceeds.
FIN_SERVO_TIME_CONSTANT = 1.0  # s
FIN_MOMENT_RATE_LIMIT = 2.0 * FIN_MOMENT_LIMIT / FIN_SERVO_TIME_CONSTANT

#: Actuator limits (not in the paper, whose torques are unbounded): off by default; the
#: parameter set ``saturated`` switches them on. The laws and how a rate limit meets the
#: communication step: ``auv_core.actuators``.
ACTUATORS = (
    Parameter("torque_limit_enabled", False, "",
              "saturate the applied torques at +/- max_pitch_torque and +/- max_yaw_torque"),
    _positive("max_pitch_torque", FIN_MOMENT_LIMIT, "N.m",
              f"largest pitch torque |tau_q| the actuators apply ({FIN_MOMENT_LIMIT:g} N m: a REMUS 100's "
              "fin moment at 20 deg and 1 m/s scaled to 185 kg, see auv_core.parameters)"),
    _positive("max_yaw_torque", FIN_MOMENT_LIMIT, "N.m",
              "largest yaw torque |tau_r| the actuators apply (as max_pitch_torque)"),
    Parameter("rate_limit_enabled", False, "",
              "limit how fast the applied torques change, to max_pitch_torque_rate, max_yaw_torque_rate"),
    _positive("max_pitch_torque_rate", FIN_MOMENT_RATE_LIMIT, "N.m/s",
              f"largest |d tau_q / dt| ({FIN_MOMENT_RATE_LIMIT:g} N m/s: a full reversal of the fin "
              f"moment in a fin servo time constant of {FIN_SERVO_TIME_CONSTANT:g} s, see auv_core.parameters)"),
    _positive("max_yaw_torque_rate", FIN_MOMENT_RATE_LIMIT, "N.m/s",
              "largest |d tau_r / dt| (as max_pitch_torque_rate)"),
)

PLANT_NUMERICS = (
    _positive("integration_step", 0.01, "s", "largest internal RK4 step; steps also split at noise slots and where a "
              "rate-limited torque reaches its command"),
    Parameter("plant_min_cos_theta", 0.05, "1", "|cos theta| below this is the kinematic singularity: the step is refused",
              min=0.0, max=1.0, exclusive_min=True),
)

#: Path types of the guidance (Integer parameter ``path_type``).
HELIX, STRAIGHT_LINE = 1, 2

PATH = (
    Parameter("path_type", HELIX, "", "1: cylindrical helix, 2: straight line", min=1, max=2),
    Parameter("path_center_x", 0.0, "m", "helix axis, x"),
    Parameter("path_center_y", 0.0, "m", "helix axis, y"),
    _positive("path_radius", 30.0, "m", "helix radius R"),
    Parameter("path_direction", -1, "", "helix turning direction sigma: -1 clockwise, +1 counter-clockwise", min=-1, max=1),
    Parameter("path_start_depth", 10.0, "m", "helix depth z_p0 at the first path point"),
    Parameter("path_slope", 0.05, "1", "descent dz_p/ds along arc length s (both path types)"),
    Parameter("line_x", 0.0, "m", "straight line: a point on it, x"),
    Parameter("line_y", 0.0, "m", "straight line: a point on it, y"),
    Parameter("line_z", 10.0, "m", "straight line: depth at that point"),
    Parameter("line_azimuth", 0.0, "rad", "straight line: horizontal direction psi_p"),
)

#: Gains of the singular perturbation controller (the paper's section 5,
#: docs/model.md#gains-and-region-of-validity); k8, k10 are derived.
SP_GAINS = (
    _positive("lambda_q", 0.003, "rad/(N.m.s)", "ESO small parameter of the pitch channel"),
    _positive("lambda_r", 0.003, "rad/(N.m.s)", "ESO small parameter of the yaw channel"),
    _positive("k1", 0.075, "rad/m", "depth error to pitch-error target"),
    _positive("k2", 0.04, "rad/m", "cross-track error to yaw-error target"),
    _positive("k3", 0.4, "1/s", "pitch-angle error gain"),
    _positive("k4", 0.4, "1/s", "yaw-angle error gain"),
    Parameter("k5", 0.0, "1/s", "additional pitch-angle error gain", min=0.0),
    Parameter("k6", 0.0, "1/s", "additional yaw-angle error gain", min=0.0),
    _positive("k7", 500.0, "N.m.s/rad", "pitch-rate error gain"),
    _positive("k9", 600.0, "N.m.s/rad", "yaw-rate error gain"),
)

#: Gains of the backstepping controller (``backstepping``'s module docstring has the derivation):
#: by the criterion of ``baseline_gains``, fixed before any comparison, each loop the linearized
#: bandwidth of the SP loop doing the same job, computed from the SP gains and the nominal model.
_BASELINE = bandwidth_matched_backstepping_gains(defaults(MODEL), defaults(SP_GAINS))
BACKSTEPPING_GAINS = (
    _positive("depth_error_gain", _BASELINE["depth_error_gain"], "rad/m",
              "k_1: depth error to pitch-error target theta_e* = k_1 e_v + alpha (the SP law's k1)"),
    _positive("cross_track_gain", _BASELINE["cross_track_gain"], "rad/m",
              "k_2: cross-track error to yaw-error target psi_e* = -k_2 e_h - beta_h (the SP law's k2)"),
    _positive("pitch_tracking_gain", _BASELINE["pitch_tracking_gain"], "1/s",
              "k_3: pitch tracking error z_theta to virtual pitch rate q_d (the SP law's k3 + k5)"),
    _positive("yaw_tracking_gain", _BASELINE["yaw_tracking_gain"], "1/s",
              "k_4: yaw tracking error z_psi to virtual yaw rate r_d (the SP law's k4 + k6)"),
    _positive("pitch_rate_gain", _BASELINE["pitch_rate_gain"], "1/s",
              "k_q: pitch rate error z_q = q - q_d to pitch acceleration ((|M_q| + k7) / m55, the SP rate loop's)"),
    _positive("yaw_rate_gain", _BASELINE["yaw_rate_gain"], "1/s",
              "k_r: yaw rate error z_r = r - r_d to yaw acceleration ((|N_r| + k9) / m66, the SP rate loop's)"),
    _positive("pitch_integral_frequency", _BASELINE["pitch_integral_frequency"], "1/s",
              "w_q: d_q estimate' = m55 w_q^2 z_q, natural frequency of the rate loop's integral "
              "(1 / (lambda_q m55), the SP ESO's rate)"),
    _positive("yaw_integral_frequency", _BASELINE["yaw_integral_frequency"], "1/s",
              "w_r: d_r estimate' = m66 w_r^2 z_r, natural frequency of the rate loop's integral "
              "(1 / (lambda_r m66), the SP ESO's rate)"),
)

#: The backstepping gains the project shipped first, kept as the parameter set
#: ``matched_convergence``: tuned by hand until the closed loop on the default scenario
#: converged about as fast as the SP controller (settling 108.4 s against its 108.8 s), so
#: that "close to backstepping" held by construction. Kept to show what the comparison claims
#: owe to the baseline's tuning (docs/results.md judges them with both).
BACKSTEPPING_MATCHED_CONVERGENCE = {
    "depth_error_gain": 0.09, "cross_track_gain": 0.045, "pitch_tracking_gain": 0.4, "yaw_tracking_gain": 0.4,
    "pitch_rate_gain": 3.0, "yaw_rate_gain": 3.0, "pitch_integral_frequency": 3.0, "yaw_integral_frequency": 3.0,
}

#: The actuators the saturation-aware controllers (SP and backstepping, ``auv_core.anti_windup``)
#: are designed for: the fins of ``ACTUATORS``, the same numbers. They never command more than
#: the torque limit, and their integral action is fed the torque an actuator of these limits applies.
SP_ANTI_WINDUP = (
    _positive("pitch_torque_limit", FIN_MOMENT_LIMIT, "N.m",
              "largest |tau_q| the controller commands: the pitch actuator's limit (as max_pitch_torque)"),
    _positive("yaw_torque_limit", FIN_MOMENT_LIMIT, "N.m",
              "largest |tau_r| the controller commands: the yaw actuator's limit (as max_yaw_torque)"),
    _positive("pitch_torque_rate_limit", FIN_MOMENT_RATE_LIMIT, "N.m/s",
              "the pitch actuator's rate limit in the controller's actuator model (as max_pitch_torque_rate)"),
    _positive("yaw_torque_rate_limit", FIN_MOMENT_RATE_LIMIT, "N.m/s",
              "the yaw actuator's rate limit in the controller's actuator model (as max_yaw_torque_rate)"),
)

CONTROLLER_NUMERICS = (
    Parameter("min_cos_theta", 0.5, "1",
              "the law's region of validity |cos theta| > this (the paper's section 5)",
              min=0.0, max=1.0, exclusive_min=True),
)


ALL_TABLES = (MODEL, INITIAL_STATE, DISTURBANCES, ACTUATORS, PLANT_NUMERICS, PATH, SP_GAINS,
              BACKSTEPPING_GAINS, SP_ANTI_WINDUP, CONTROLLER_NUMERICS)
