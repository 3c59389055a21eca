"""The delay-free default scheme: at each point values move along the connections in the
order of the direct feedthrough the FMUs declare, then every FMU steps from that point."""

from .base import Scheme
from .iterate_loops import ITERATE_LOOPS


class Default(Scheme):
    name = "default"
    description = ("values move in the order of the declared direct feedthrough, then every FMU "
                   "steps (delay-free)")

    def with_loops_iterated(self):
        return ITERATE_LOOPS


DEFAULT = Default()
