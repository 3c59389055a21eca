"""What the SP and the backstepping controller FMUs share: the measured-state inputs, the
path-following error outputs, and the guidance state (helix angle unwrapping, the start of
the arc length, the rates at the start time). The math is in ``auv_core``."""

import math
from operator import attrgetter

from auv_core.actuators import saturated_torque
from auv_core.guidance import follow_path, path_point_undefined
from auv_core.plant import kinetics_constants
from auv_core.parameters import CONTROLLER_NUMERICS, INITIAL_STATE, MODEL, PATH
from orchestrate.python_fmu import InternalField, StepRefused, TableSlave, Variable, parameter_variables

MEASURED = (
    ("x", "m", "north position"), ("y", "m", "east position"), ("z", "m", "depth (positive down)"),
    ("theta", "rad", "pitch angle"), ("psi", "rad", "yaw angle"), ("u", "m/s", "surge velocity"),
    ("v", "m/s", "sway velocity"), ("w", "m/s", "heave velocity"), ("q", "rad/s", "pitch rate"),
    ("r", "rad/s", "yaw rate"),
)
INPUT_NAMES = tuple(name for name, _, _ in MEASURED)
measured_inputs = attrgetter(*INPUT_NAMES)  # the inputs' values, in INPUT_NAMES' order

#: Inputs each path-following error feeds through (helix and line alike).
ERROR_OUTPUTS = (
    Variable("e_v", "output", unit="m", description="depth error z - z_p [3]",
             depends_on=("x", "y", "z")),
    Variable("e_h", "output", unit="m", description="cross-track error [7]",
             depends_on=("x", "y")),
    Variable("theta_e", "output", unit="rad", description="pitch error theta - theta_p [5]",
             depends_on=("x", "y", "theta", "psi", "u", "v", "w")),
    Variable("psi_e", "output", unit="rad", description="yaw error psi - psi_p, wrapped [9]",
             depends_on=("x", "y", "psi")),
)
#: tau_q uses every measured input but r, tau_r every one but z and q (see the law's terms).
TORQUE_DEPENDENCIES = {
    "tau_q": ("x", "y", "z", "theta", "psi", "u", "v", "w", "q"),
    "tau_r": ("x", "y", "theta", "psi", "u", "v", "w", "r"),
}


#: The guidance state every path-following controller holds (a subclass adds its law's). The
#: angles come from finite inputs through the guidance, the start-time rates are inputs: all
#: finite; None until latched.
GUIDANCE_FIELDS = (
    InternalField("_phi"),
    *(InternalField(name, optional=True) for name in ("_phi_previous", "_phi_0", "_q_initial", "_r_initial")),
)


def measured_start_values():
    """The plant's default initial state: start values at which the law is defined, so the
    FMU runs standalone with its inputs at their start values (at x = y = 0 the vehicle is on
    the helix axis, where the path point is undefined, and the controller would not engage)."""
    defaults = {p.name: p.default for p in (*MODEL, *INITIAL_STATE)}
    return {name: float(defaults["surge_speed"] if name == "u" else defaults[name + "0"])
            for name in INPUT_NAMES}


def common_variables():
    """Parameters and inputs every path-following controller has."""
    starts = measured_start_values()
    return (
        *parameter_variables(MODEL, PATH, CONTROLLER_NUMERICS),
        *(Variable(name, "input", starts[name], unit=unit, description=f"measured {text}")
          for name, unit, text in MEASURED),
    )


def torque_outputs(dependencies=TORQUE_DEPENDENCIES):
    """tau_q, tau_r, feeding through the inputs ``dependencies`` lists for each."""
    return (
        Variable("tau_q", "output", unit="N.m", description="pitch control torque",
                 depends_on=dependencies["tau_q"]),
        Variable("tau_r", "output", unit="N.m", description="yaw control torque",
                 depends_on=dependencies["tau_r"]),
    )


def law_command_outputs(law, dependencies=TORQUE_DEPENDENCIES):
    """tau_q_law, tau_r_law: the torques ``law`` (its name) asks for, before a controller's own
    command limit, feeding through as tau_q, tau_r do."""
    return (
        Variable("tau_q_law", "output", unit="N.m", depends_on=dependencies["tau_q"],
                 description=f"pitch torque the {law} law asks for, before the limit"),
        Variable("tau_r_law", "output", unit="N.m", depends_on=dependencies["tau_r"],
                 description=f"yaw torque the {law} law asks for, before the limit"),
    )


class CommandLimiting:
    """What the saturation-aware controllers add to their law (a mixin before the law's class):
    the law's torques kept as tau_q_law, tau_r_law and limited to the actuators' limits
    (pitch_torque_limit, yaw_torque_limit), and the torques an actuator model of those limits
    is expected to apply, from which ``limited_integral_rates`` corrects the law's integral."""

    # the applied torques the actuator model expects (finite: saturated), the law's commands
    limiting_fields = (InternalField("_applied", length=2), InternalField("_law_commands", length=2, finite=False))
    _applied = (0.0, 0.0)  # the paper's tau_q(0) = tau_r(0) = 0, where the plant's limiter starts
    _law_commands = (0.0, 0.0)

    def initialize_law(self):
        super().initialize_law()
        self._applied = (0.0, 0.0)

    def apply_law(self, point, errors, q_initial, r_initial):
        super().apply_law(point, errors, q_initial, r_initial)
        self._law_commands = self.tau_q_law, self.tau_r_law = self.tau_q, self.tau_r
        self.tau_q = saturated_torque(self.tau_q, self.pitch_torque_limit)
        self.tau_r = saturated_torque(self.tau_r, self.yaw_torque_limit)

    def limited_integral_rates(self, limited_step, rates, scales, step):
        """The law's integral ``rates`` over a step of ``step`` s corrected by ``limited_step``
        (an ``auv_core.anti_windup`` step of one channel, with its per-channel ``scales``);
        the applied torques it expects kept for the next step."""
        (applied_q, rate_q), (applied_r, rate_r) = (
            limited_step(command, start, rate, limit, rate_limit, scale, step)
            for command, start, rate, limit, rate_limit, scale in zip(
                self._law_commands, self._applied, rates, (self.pitch_torque_limit, self.yaw_torque_limit),
                (self.pitch_torque_rate_limit, self.yaw_torque_rate_limit), scales))
        self._applied = (applied_q, applied_r)
        return rate_q, rate_r


class PathFollowingController(TableSlave):
    """Base: guidance and bookkeeping; subclasses implement ``apply_law`` and ``advance_law``.

    The controller engages at its first step whose inputs have a path point: before that
    (inputs with no path point, see ``path_point_undefined``) it warns, outputs 0 and latches
    nothing; after it, such inputs are refused."""

    _phi = 0.0
    _phi_previous = None
    _phi_0 = None
    _q_initial = None
    _r_initial = None
    _not_engaged = None  # why the last output evaluation had no path point, before start

    def initialize(self):
        self._phi_previous = self._phi_0 = self._q_initial = self._r_initial = None
        self._not_engaged = None
        self.initialize_law()

    def parameters_changed(self):
        self.compute_calculated_parameters()

    def compute_outputs(self):
        if self._mode != "stepping":  # in step mode parameters_changed keeps them
            self.compute_calculated_parameters()
        if abs(math.cos(self.theta)) < self.min_cos_theta:
            raise StepRefused(f"input theta = {self.theta!r} rad: |cos theta| = "
                              f"{abs(math.cos(self.theta)):.3g} is outside the law's region "
                              f"|cos theta| > min_cos_theta = {self.min_cos_theta:g}")
        # Before its first step with a measurable state the controller is not engaged: a
        # master that starts its connectors at zero (fmpy's simulate_ssp) puts the vehicle on
        # the helix axis at speed 0, which is "nothing measured yet", not a state to refuse.
        # Once engaged, the same inputs are refused by the guidance as before.
        self._not_engaged = None
        if self._phi_0 is None:
            self._not_engaged = path_point_undefined(self, self.x, self.y, self.u, self.w)
        if self._not_engaged is not None:
            self.warn(f"inputs at t = {self._time:g} s give no path point ({self._not_engaged}): "
                      "the controller is not engaged yet, torques are 0 and its references "
                      "latch at the first step with a measurable state")
            self.zero_outputs()
            return
        point, errors, self._phi = follow_path(self, *measured_inputs(self), self._phi_previous, self._phi_0)
        self.e_v, self.e_h, self.theta_e, self.psi_e = errors[:4]
        # Before the first step, the start-time references are the current inputs.
        q_initial = self.q if self._q_initial is None else self._q_initial
        r_initial = self.r if self._r_initial is None else self._r_initial
        self.apply_law(point, errors, q_initial, r_initial)

    def advance(self, time, step):
        if self._not_engaged is not None:
            return  # nothing latched, no law state integrated: it engages at a later step
        if self._phi_0 is None:
            self._phi_0, self._q_initial, self._r_initial = self._phi, self.q, self.r
        self._phi_previous = self._phi
        self.advance_law(step)

    # hooks
    _kinetics = None  # plant.kinetics_constants of the nominal model

    def compute_calculated_parameters(self):
        """Set what the law takes from parameters alone (its calculated parameters among it):
        at every output evaluation in initialization mode, engaged or not, and whenever the
        parameters may have changed in step mode."""
        self._kinetics = kinetics_constants(self)

    def initialize_law(self):
        pass

    def apply_law(self, point, errors, q_initial, r_initial):
        raise NotImplementedError

    def advance_law(self, step):
        pass
