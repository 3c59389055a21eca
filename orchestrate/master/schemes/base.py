"""What every coupling scheme is: ``Scheme``, whose methods are the delay-free default
scheme's; a scheme overrides what it does differently.

A scheme is asked, in this order: whether it takes the options given (``options``,
checked by the registry), what ``--iterate-loops`` makes of it (``with_loops_iterated``),
whether its steps are the points t0 + k h (``own_loop`` None), how to fill in the plan
(``plan``: its stages, stepping order, step control), how many steps a plan of it has
(``step_count``), and, at run time, either its own loop (``own_loop``) or what the master's
fixed-step loop moves at each communication point (``point_stages``), in what order the
FMUs step and what each sees just before (``stepping_order``), and whether the compiled
kernel can run that (``kernel_refusal``).
"""

from ...errors import OrchestrateError
from ...times import communication_step_count
from ..steps import compile_stage

#: The options of make_plan that belong to some schemes only, with their command-line flags.
SCHEME_OPTIONS = {"order": "--order", "iterate_loops": "--iterate-loops", "output_interval": "--output-interval",
                  "tolerance": "--tolerance", "min_step": "--min-step", "max_step": "--max-step"}


class Scheme:
    """A coupling scheme. ``name`` and ``description`` are what the command line, the API
    and the docs say of it; ``options`` the SCHEME_OPTIONS it takes; ``refusals`` {option:
    why it does not take it}, where the reason is more than "another scheme's option"."""
    name = None
    description = None
    options = frozenset({"iterate_loops", "output_interval"})
    refusals = {}
    #: whether it solves algebraic loops by fixed-point iteration without being asked to
    iterates_loops = False
    #: a scheme that steps by itself (adaptive) sets this to its loop:
    #: own_loop(plan, instances, recorded, writer, progress, statistics) -> the time reached
    own_loop = None

    def with_loops_iterated(self):
        """The scheme ``--iterate-loops`` asks for: this one, which then iterates the loops
        of the plan's stages."""
        return self

    def plan(self, plan, options):
        """Fill in ``plan`` (orchestrate.master.plan.Plan, its system checked and its
        initial stages in dependency order): the stages moved at each point. ``options``:
        make_plan's SCHEME_OPTIONS."""
        refuse_algebraic_loops(plan)
        plan.stages = plan.initial_stages

    def step_count(self, plan):
        """The communication steps of ``plan``, its points t0 + k h."""
        return communication_step_count(plan.start_time, plan.stop_time, plan.step_size)

    def point_stages(self, plan, instances):
        """The CompiledStages moved at every communication point after the first."""
        return [compile_stage(stage, instances) for stage in plan.stages]

    def stepping_order(self, plan, instances):
        """[(Instance, inflow)] in the order the FMUs step from a point; an inflow (a
        CompiledStage, or None) is moved right before its FMU steps."""
        return [(instance, None) for instance in instances.values()]

    def model_exchange_refusal(self, with_co_simulation):
        """Why this scheme cannot couple Model Exchange components (integrated as one ODE over
        each communication step, orchestrate.master.model_exchange) to the co-simulation
        components beside them (``with_co_simulation``: whether there are any), or None."""
        if not with_co_simulation and self.name != "default":
            return "the system has no co-simulation component to couple; CVODE integrates it as one ODE"
        return None

    def kernel_refusal(self, plan):
        """Why the compiled kernel cannot run ``plan``'s points, or None when it can."""
        if any(stage.loop for stage in plan.stages):
            return "the compiled loop does not iterate algebraic loops"
        return None


def refuse_algebraic_loops(plan):
    """A scheme that moves values in dependency order within a point cannot order a cycle
    of direct feedthrough, unless it iterates it."""
    if plan.loops and not plan.iterate_loops:
        raise OrchestrateError("algebraic loop: " + "; ".join(" -> ".join(loop + loop[:1]) for loop in plan.loops)
                               + " (use --iterate-loops to solve it by fixed-point iteration)")
