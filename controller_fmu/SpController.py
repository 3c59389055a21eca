"""SpController: the singular perturbation path-following controller of Lei, Li & Pang (2021)
as an FMI 2.0 co-simulation FMU. Maps FMI variables onto ``auv_core.sp_controller``."""

from pythonfmu import DefaultExperiment

from auv_core.parameters import SP_GAINS
from auv_core.sp_controller import pitch_cross_gain, sp_torques, yaw_cross_gain
from orchestrate.python_fmu import InternalField, Variable, parameter_variables
from path_controller import (ERROR_OUTPUTS, GUIDANCE_FIELDS, PathFollowingController, common_variables,
                             torque_outputs)


class SpController(PathFollowingController):
    description = ("Singular perturbation controller (Lei, Li & Pang 2021): path guidance [3]-[9], "
                   "integral ESO [11]-[12], three-time-scale law [18]-[45]; direct feedthrough")
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=600.0, step_size=0.01)
    variables = (
        *common_variables(),
        *parameter_variables(SP_GAINS),
        Variable("k8", "calculatedParameter", unit="N.s", description="k8 = m11 m55 u / m33 [44]"),
        Variable("k10", "calculatedParameter", unit="N.s", description="k10 = -m11 m66 u / m22 [44]"),
        *torque_outputs(),
        *ERROR_OUTPUTS,
        Variable("tau_q2", "output", unit="N.m",
                 description="integral (ESO) pitch torque; -tau_q2 estimates d_q [11]", depends_on=("q",)),
        Variable("tau_r2", "output", unit="N.m",
                 description="integral (ESO) yaw torque; -tau_r2 estimates d_r [11]", depends_on=("r",)),
    )

    # the ESO states and their rates: extreme (finite) inputs can overflow them
    internal_fields = (*GUIDANCE_FIELDS, InternalField("_xi_q", finite=False), InternalField("_xi_r", finite=False),
                       InternalField("_rates", length=2, finite=False))
    _xi_q = 0.0
    _xi_r = 0.0
    _rates = (0.0, 0.0)

    def initialize_law(self):
        self._xi_q = self._xi_r = 0.0

    def compute_calculated_parameters(self):
        super().compute_calculated_parameters()
        self.k8 = pitch_cross_gain(self.m11, self.m33, self.m55, self.surge_speed)
        self.k10 = yaw_cross_gain(self.m11, self.m22, self.m66, self.surge_speed)

    def apply_law(self, point, errors, q_initial, r_initial):
        self.tau_q, self.tau_r, _, _, self.tau_q2, self.tau_r2, xi_q_rate, xi_r_rate = sp_torques(  # SpTorques
            self, self._kinetics, self.k8, self.k10, self.theta, self.u, self.v, self.w, self.q, self.r, errors, point,
            self._xi_q, self._xi_r, q_initial, r_initial)
        self._rates = (xi_q_rate, xi_r_rate)

    def advance_law(self, step):
        # The controller samples its inputs: the ESO integrates them held over the step.
        self._xi_q += step * self._rates[0]
        self._xi_r += step * self._rates[1]
