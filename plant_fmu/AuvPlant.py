"""AuvPlant: the 5-DOF underactuated AUV of Lei, Li & Pang (2021) as an FMI 2.0 co-simulation
FMU. Maps FMI variables onto ``auv_core.plant``; the math lives there."""

import math
from functools import partial

from pythonfmu import DefaultExperiment

from auv_core.actuators import applied_torques, torque_kinks
from auv_core.integrator import integrate_state, integration_work_problem
from auv_core.parameters import ACTUATORS, DISTURBANCES, INITIAL_STATE, MODEL, PLANT_NUMERICS
from auv_core.plant import (STATE_NAMES, kinetics_constants, noise_slot_index, noise_slot_problem, noise_values,
                            plant_derivatives, plant_disturbances)
from orchestrate.python_fmu import InternalField, StepRefused, TableSlave, Variable, parameter_variables

STATE_UNITS = {"x": "m", "y": "m", "z": "m", "theta": "rad", "psi": "rad",
               "v": "m/s", "w": "m/s", "q": "rad/s", "r": "rad/s"}
STATE_DESCRIPTIONS = {
    "x": "north position", "y": "east position", "z": "depth (positive down)",
    "theta": "pitch angle", "psi": "yaw angle", "u": "surge velocity (constant)",
    "v": "sway velocity", "w": "heave velocity", "q": "pitch rate", "r": "yaw rate",
}
OUTPUT_NAMES = ("x", "y", "z", "theta", "psi", "u", "v", "w", "q", "r")


class AuvPlant(TableSlave):
    description = ("5-DOF underactuated AUV (Lei, Li & Pang 2021): kinematics [1], kinetics [2], "
                   "disturbances of section 5, optional actuator saturation and rate limit; "
                   "RK4 landing on every communication point")
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=600.0, step_size=0.01)
    variables = (
        *parameter_variables(MODEL, INITIAL_STATE, DISTURBANCES, ACTUATORS, PLANT_NUMERICS),
        Variable("tau_q", "input", 0.0, unit="N.m", description="pitch control torque commanded"),
        Variable("tau_r", "input", 0.0, unit="N.m", description="yaw control torque commanded"),
        *(Variable(name, "output", unit=STATE_UNITS.get(name, "m/s"),
                   description=STATE_DESCRIPTIONS[name]) for name in OUTPUT_NAMES),
        Variable("d_q", "output", unit="N.m", description="pitch disturbance torque applied"),
        Variable("d_r", "output", unit="N.m", description="yaw disturbance torque applied"),
        # Without the rate limit the applied torque is the saturated command of the moment.
        Variable("tau_q_applied", "output", unit="N.m", depends_on=("tau_q",),
                 description="pitch control torque applied: tau_q after the actuator limits"),
        Variable("tau_r_applied", "output", unit="N.m", depends_on=("tau_r",),
                 description="yaw control torque applied: tau_r after the actuator limits"),
    )
    # advance refuses a step whose state is not finite, so the state always is; the applied
    # torques are the finite commands, saturated and rate-limited
    internal_fields = (InternalField("_state", length=len(STATE_NAMES)), InternalField("_applied", length=2))
    _state = (0.0,) * len(STATE_NAMES)
    _applied = (0.0, 0.0)  # the applied torques at the current time: the rate limiter's state

    _kinetics = None  # kinetics_constants of the parameters, in step mode

    _slot = None  # the noise slot length in step mode, None without noise
    _work_problems = None  # {step: integration_work_problem} in step mode

    def parameters_changed(self):
        self._kinetics = kinetics_constants(self)
        self._slot = self._noise_slot_length()
        self._work_problems = {}

    def initialize(self):
        self._state = self._initial_state()
        self._applied = (0.0, 0.0)  # the paper's tau_q(0) = tau_r(0) = 0
        self._check_pitch(self._state, self._time)

    _outputs_of = None  # (state, time) the state's outputs were last computed for, when stepping

    def compute_outputs(self):
        # In initialization mode the outputs follow the initial-state parameters as set. In
        # step mode the state's outputs change only with a step: a new torque command (the
        # controller's, every step) changes the applied torques alone.
        if self._mode != "stepping":
            self._state_outputs(self._initial_state(), kinetics_constants(self), self._noise_slot_length())
            self._outputs_of = None
        elif self._outputs_of is None or self._outputs_of[0] is not self._state or self._outputs_of[1] != self._time:
            self._state_outputs(self._state, self._kinetics, self._slot)
            self._outputs_of = (self._state, self._time)
        self.tau_q_applied, self.tau_r_applied = applied_torques(self, *self._applied, self.tau_q,
                                                                 self.tau_r, 0.0)

    def _state_outputs(self, state, kinetics, slot):
        # advance checks the slots of the times it integrates over; the outputs' time is checked here
        problem = None if slot is None else noise_slot_problem(self._time, slot)
        if problem is not None:
            raise StepRefused(problem)
        self.x, self.y, self.z, self.theta, self.psi, self.v, self.w, self.q, self.r = state  # STATE_NAMES
        self.u = self.surge_speed
        self.d_q, self.d_r = plant_disturbances(self, kinetics, self._time, state, *self._noise(self._time, slot))

    def _initial_state(self):
        return tuple(float(getattr(self, name + "0")) for name in STATE_NAMES)

    def advance(self, time, step):
        start, tau_q, tau_r = self._applied, self.tau_q, self.tau_r
        slot, kinetics = self._slot, self._kinetics
        problem = self._work_problems.get(step, False)
        if problem is False:  # the same for every step of this size: checked once
            problem = self._work_problems[step] = integration_work_problem(step, self.integration_step, slot)
        if problem is None and slot is not None:
            problem = noise_slot_problem(time, slot) or noise_slot_problem(time + step, slot)
        if problem is not None:
            raise StepRefused(problem)
        if self.rate_limit_enabled:
            def derivatives_in_piece(piece_start, piece_length):
                noise = self._noise(piece_start + 0.5 * piece_length, slot)
                return lambda t, state: plant_derivatives(
                    self, kinetics, *applied_torques(self, *start, tau_q, tau_r, t - time), *noise, t, state)
            kinks = torque_kinks(self, *start, tau_q, tau_r, step)
            applied = applied_torques(self, *start, tau_q, tau_r, step)
        else:  # the torques do not ramp: the saturated commands over the whole step
            applied = applied_torques(self, *start, tau_q, tau_r, 0.0)

            def derivatives_in_piece(piece_start, piece_length):
                noise = self._noise(piece_start + 0.5 * piece_length, slot)
                return partial(plant_derivatives, self, kinetics, *applied, *noise)
            kinks = ()
        state = integrate_state(self._state, derivatives_in_piece, time, step, self.integration_step, slot, kinks)
        if not all(map(math.isfinite, state)):
            raise StepRefused(f"the state became non-finite in [{time:g}, {time + step:g}] s: "
                              + ", ".join(f"{n} = {v!r}" for n, v in zip(STATE_NAMES, state)))
        self._check_pitch(state, time + step)
        self._state = state
        self._applied = applied

    def _noise_active(self):
        return self.disturbance_enabled and self.noise_enabled

    def _noise_slot_length(self):
        return self.noise_slot if self._noise_active() else None

    _noise_key = None  # (distribution, seed, slot) of the noise values last drawn

    def _noise(self, time, slot):
        """The noise values at ``time`` for noise slots of ``slot`` (s; None: no noise); the
        caller has checked ``noise_slot_problem`` for ``time``."""
        if slot is None:
            return 0.0, 0.0
        key = (self.noise_distribution, self.noise_seed, noise_slot_index(time, slot))
        if key != self._noise_key:
            # a slot lasts many steps; its values depend on nothing else, so draw them once
            self._noise_values = noise_values(*key)
            self._noise_key = key
        return self._noise_values

    def _check_pitch(self, state, time):
        theta = state[3]
        if abs(math.cos(theta)) < self.plant_min_cos_theta:
            raise StepRefused(f"pitch theta = {theta!r} rad at t = {time:g} s: |cos theta| = "
                              f"{abs(math.cos(theta)):.3g} is below plant_min_cos_theta = "
                              f"{self.plant_min_cos_theta:g} (the kinematics [1] are singular)")
