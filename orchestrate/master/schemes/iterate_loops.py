"""The default scheme with each algebraic loop solved at every point: the values of a cycle
of direct feedthrough are moved round it until they settle (fixed-point iteration, in
orchestrate.master.steps.move). ``--iterate-loops`` with the default scheme is this one."""

from .base import Scheme


class IterateLoops(Scheme):
    name = "iterate-loops"
    description = "the default scheme, each algebraic loop solved by fixed-point iteration at every point"
    iterates_loops = True


ITERATE_LOOPS = IterateLoops()
