"""BacksteppingAntiWindupController: the project's backstepping baseline made aware of its
actuators' limits, as an FMI 2.0 co-simulation FMU: the backstepping law, its command
saturated, its disturbance estimates corrected by back-calculation from the torque the
actuators apply. Maps FMI variables onto ``auv_core.backstepping`` and ``auv_core.anti_windup``."""

from auv_core.actuators import saturated_torque
from auv_core.anti_windup import limited_estimate_step
from auv_core.parameters import SP_ANTI_WINDUP
from BacksteppingController import TORQUE_DEPENDENCIES, BacksteppingController
from orchestrate.python_fmu import InternalField, parameter_variables
from path_controller import law_command_outputs


class BacksteppingAntiWindupController(BacksteppingController):
    description = ("Backstepping path-following controller with command limiting and back-calculated "
                   "disturbance estimates (anti-windup); direct feedthrough")
    variables = (
        *BacksteppingController.variables,
        *parameter_variables(SP_ANTI_WINDUP),
        *law_command_outputs("backstepping", TORQUE_DEPENDENCIES),
    )

    # the applied torques the actuator model expects (finite: saturated), the law's commands
    internal_fields = (*BacksteppingController.internal_fields, InternalField("_applied", length=2),
                       InternalField("_law_commands", length=2, finite=False))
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

    def advance_law(self, step):
        (applied_q, rate_q), (applied_r, rate_r) = (
            limited_estimate_step(command, start, rate, limit, rate_limit, frequency, step)
            for command, start, rate, limit, rate_limit, frequency in zip(
                self._law_commands, self._applied, self._estimate_rates,
                (self.pitch_torque_limit, self.yaw_torque_limit),
                (self.pitch_torque_rate_limit, self.yaw_torque_rate_limit),
                (self.pitch_integral_frequency, self.yaw_integral_frequency)))
        self._applied, self._estimate_rates = (applied_q, applied_r), (rate_q, rate_r)
        super().advance_law(step)
