"""Every check of ``orchestrate check``, in the order of the report: the one list the runner,
the reports, ``--checks`` and the tables of docs/compliance.md read.

Adding a check: declare it (``declare.behaviour_check`` or ``declare.static_rule`` on its
function, in the module of its topic) and add it to the list below where the report should
show it.
"""

from . import model_exchange, sequence, state, static, variables
from .declare import DeclarationError

#: The modelDescription's checks, in the order the runner makes them.
STATIC = (static.READABLE_FMU, static.XSD, static.FMPY_VALIDATION, static.READABLE_DESCRIPTION,
          static.FMI_VERSION, *static.RULES.values(), static.CO_SIMULATION)
#: The checks made in a process of their own: binary exports first, since no other can run
#: without a usable binary; determinism after the call sequence, whose run it compares with.
ISOLATED = (
    sequence.binary_exports,
    sequence.call_sequence,
    variables.readable_variables,
    state.determinism,
    state.reset,
    state.fmu_state,
    state.serialized_state,
    state.two_instances,
    sequence.variable_step,
    sequence.illegal_call,
    variables.nan_inputs,
    variables.dependencies,
    variables.start_values_kept,
    model_exchange.call_sequence,
    model_exchange.continuous_states,
    model_exchange.derivatives,
    model_exchange.state_events,
)
#: The behaviour checks of the Model Exchange interface, the only ones an FMU without co-simulation gets.
MODEL_EXCHANGE = (model_exchange.call_sequence, model_exchange.continuous_states, model_exchange.derivatives,
                  model_exchange.state_events)
BINARY_EXPORTS = sequence.binary_exports
#: The behaviour checks: what ``--checks`` chooses from.
BEHAVIOUR = tuple(check for check in ISOLATED if check is not BINARY_EXPORTS)
CHECKS = STATIC + ISOLATED


def registry_problems(checks):
    """What makes a list of checks ambiguous: two with one name, or with one command-line name."""
    problems = []
    for what, key in (("name", lambda check: check.name), ("command-line name", lambda check: check.slug)):
        seen = {}
        for check in checks:
            if key(check) in seen:
                problems.append(f"checks {seen[key(check)].name!r} and {check.name!r} share the {what} "
                                f"{key(check)!r}")
            seen.setdefault(key(check), check)
    return problems


if registry_problems(CHECKS):
    raise DeclarationError("; ".join(registry_problems(CHECKS)))

BY_NAME = {check.name: check for check in CHECKS}
