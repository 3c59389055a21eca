"""BacksteppingController: our backstepping path-following controller (the comparison design
of Lei, Li & Pang 2021, derived in ``auv_core.backstepping``) as an FMI 2.0 co-simulation
FMU. Maps FMI variables onto ``auv_core.backstepping``."""

from pythonfmu import DefaultExperiment

from auv_core.backstepping import backstepping_torques
from auv_core.parameters import BACKSTEPPING_GAINS
from orchestrate.python_fmu import InternalField, Variable, parameter_variables
from path_controller import (ERROR_OUTPUTS, GUIDANCE_FIELDS, PathFollowingController, common_variables,
                             torque_outputs)

#: tau_q uses every measured input but r; tau_r every one but z, and q through the derivative
#: of the virtual yaw rate r_d = cos(theta) (...), whose theta' is q.
TORQUE_DEPENDENCIES = {
    "tau_q": ("x", "y", "z", "theta", "psi", "u", "v", "w", "q"),
    "tau_r": ("x", "y", "theta", "psi", "u", "v", "w", "q", "r"),
}


class BacksteppingController(PathFollowingController):
    description = ("Backstepping path-following controller on the model of Lei, Li & Pang 2021: "
                   "path guidance [3]-[9], virtual pitch/yaw targets and rates, torques from [2], "
                   "integral disturbance estimates; direct feedthrough")
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=600.0, step_size=0.01)
    variables = (
        *common_variables(),
        *parameter_variables(BACKSTEPPING_GAINS),
        *torque_outputs(TORQUE_DEPENDENCIES),
        *ERROR_OUTPUTS,
        # The estimates are integrator states: no input feeds through to them.
        Variable("d_q_estimate", "output", unit="N.m",
                 description="estimate of the pitch disturbance d_q (integral of q - q_d)"),
        Variable("d_r_estimate", "output", unit="N.m",
                 description="estimate of the yaw disturbance d_r (integral of r - r_d)"),
    )

    # integrator states of the law and their rates: extreme (finite) inputs can overflow them
    internal_fields = (*GUIDANCE_FIELDS, InternalField("_estimates", length=2, finite=False),
                       InternalField("_estimate_rates", length=2, finite=False))
    _estimates = (0.0, 0.0)  # d_q, d_r estimates (N m), integrator states of the law
    _estimate_rates = (0.0, 0.0)

    def initialize_law(self):
        self._estimates = (0.0, 0.0)

    def apply_law(self, point, errors, q_initial, r_initial):
        torques = backstepping_torques(self, self._kinetics, self.theta, self.u, self.v, self.w, self.q, self.r,
                                       errors, point, *self._estimates)
        self.tau_q, self.tau_r = torques.tau_q, torques.tau_r
        self.d_q_estimate, self.d_r_estimate = self._estimates
        self._estimate_rates = (torques.d_q_estimate_rate, torques.d_r_estimate_rate)

    def advance_law(self, step):
        # The controller samples its inputs: the estimates integrate them held over the step.
        self._estimates = tuple(estimate + step * rate
                                for estimate, rate in zip(self._estimates, self._estimate_rates))
