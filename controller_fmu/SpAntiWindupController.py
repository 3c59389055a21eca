"""SpAntiWindupController: the singular perturbation controller of Lei, Li & Pang (2021) made
aware of its actuators' limits, as an FMI 2.0 co-simulation FMU: the SP law, its command
saturated, its ESO fed the torque the actuators apply. Maps FMI variables onto
``auv_core.sp_controller`` and ``auv_core.anti_windup``."""

from auv_core.anti_windup import limited_torque_step
from auv_core.parameters import SP_ANTI_WINDUP
from orchestrate.python_fmu import parameter_variables
from path_controller import CommandLimiting, law_command_outputs
from SpController import SpController


class SpAntiWindupController(CommandLimiting, SpController):
    description = ("Singular perturbation controller (Lei, Li & Pang 2021) with command limiting and an ESO "
                   "fed the applied torque (observer anti-windup); direct feedthrough")
    variables = (
        *SpController.variables,
        *parameter_variables(SP_ANTI_WINDUP),
        *law_command_outputs("SP"),
    )
    internal_fields = (*SpController.internal_fields, *CommandLimiting.limiting_fields)

    def advance_law(self, step):
        self._rates = self.limited_integral_rates(limited_torque_step, self._rates, (self.m55, self.m66), step)
        super().advance_law(step)
