"""Jacobi: at each point every FMU's inputs are set from the outputs as they are before any
input is set, so a value takes one step through every direct feedthrough; an algebraic loop
becomes a delay, none is refused. ``--iterate-loops`` iterates the loops of the initial
outputs only."""

from ..steps import Stage
from .base import Scheme


class Jacobi(Scheme):
    name = "jacobi"
    description = "every FMU's inputs are set from the outputs before any is set (a step of delay)"

    def plan(self, plan, options):
        plan.stages = [Stage(plan.links)]


JACOBI = Jacobi()
