"""Gauss-Seidel: the FMUs step one after another, each right after its inputs are set from
the outputs its predecessors have just produced. Nothing moves at the point itself.
``--order`` gives the order; by default it follows the connections. ``--iterate-loops``
iterates the loops of the initial outputs only."""

import heapq

from ...errors import OrchestrateError
from ..steps import Stage, compile_stage
from .base import Scheme


class GaussSeidel(Scheme):
    name = "gauss-seidel"
    description = "the FMUs step one after another, each seeing its predecessors' new outputs"
    options = Scheme.options | {"order"}

    def plan(self, plan, options):
        plan.order = gauss_seidel_order(plan.components, plan.links, options["order"])

    def model_exchange_refusal(self, with_co_simulation):
        return "its stepping order is of FMUs that step; the Model Exchange components advance as one ODE"

    def point_stages(self, plan, instances):
        return []

    def stepping_order(self, plan, instances):
        return [(instances[name], compile_stage(Stage(plan.links_into(name)), instances)) for name in plan.order]


def gauss_seidel_order(components, links, given):
    """The stepping order: ``given`` (all component names), or derived from the connections:
    a component goes after those that feed it, a cycle is broken at the first SSD element."""
    names = list(components)
    if given:
        unknown = [n for n in given if n not in components]
        if unknown or sorted(given) != sorted(names):
            raise OrchestrateError(f"--order must name every component once: {', '.join(names)} "
                                   f"(got {', '.join(given)})")
        return list(given)
    # Kahn's algorithm, the ready component first in SSD order; with none ready (a cycle),
    # the first not yet placed goes next
    position = {name: i for i, name in enumerate(names)}
    feeders = {name: set() for name in names}
    fed = {name: [] for name in names}
    for link in links:
        source, target = link.source_component, link.target_component
        if source != target and source not in feeders[target]:
            feeders[target].add(source)
            fed[source].append(target)
    waiting = {name: len(feeders[name]) for name in names}
    ready = [position[name] for name in names if waiting[name] == 0]
    heapq.heapify(ready)
    placed, order, first_unplaced = set(), [], 0
    while len(order) < len(names):
        while ready and names[ready[0]] in placed:
            heapq.heappop(ready)
        if ready:
            name = names[heapq.heappop(ready)]
        else:
            while names[first_unplaced] in placed:
                first_unplaced += 1
            name = names[first_unplaced]
        placed.add(name)
        order.append(name)
        for target in fed[name]:
            waiting[target] -= 1
            if waiting[target] == 0 and target not in placed:
                heapq.heappush(ready, position[target])
    return order


GAUSS_SEIDEL = GaussSeidel()
