"""BacksteppingAntiWindupController: the project's backstepping baseline made aware of its
actuators' limits, as an FMI 2.0 co-simulation FMU: the backstepping law, its command
saturated, its disturbance estimates corrected by back-calculation from the torque the
actuators apply. Maps FMI variables onto ``auv_core.backstepping`` and ``auv_core.anti_windup``."""

from auv_core.anti_windup import limited_estimate_step
from auv_core.parameters import SP_ANTI_WINDUP
from BacksteppingController import TORQUE_DEPENDENCIES, BacksteppingController
from orchestrate.python_fmu import parameter_variables
from path_controller import CommandLimiting, law_command_outputs


class BacksteppingAntiWindupController(CommandLimiting, BacksteppingController):
    description = ("Backstepping path-following controller with command limiting and back-calculated "
                   "disturbance estimates (anti-windup); direct feedthrough")
    variables = (
        *BacksteppingController.variables,
        *parameter_variables(SP_ANTI_WINDUP),
        *law_command_outputs("backstepping", TORQUE_DEPENDENCIES),
    )
    internal_fields = (*BacksteppingController.internal_fields, *CommandLimiting.limiting_fields)

    def advance_law(self, step):
        self._estimate_rates = self.limited_integral_rates(
            limited_estimate_step, self._estimate_rates,
            (self.pitch_integral_frequency, self.yaw_integral_frequency), step)
        super().advance_law(step)
