"""The coupling schemes: one module each, and ``SCHEMES``, the one list of them that the
command line (``orchestrate run --algorithm``), the API (``orchestrate.coupling_schemes``,
``make_plan(algorithm=...)``), docs/command-line.md and the benchmarks read.

A scheme is a ``base.Scheme``. Adding one is a module here with its subclass and one line
in ``SCHEMES``; it runs on the compiled kernel when its points are stages moved at the
point and stages moved right before an FMU steps (``point_stages``, ``stepping_order``),
which is all step_loop.c runs.
"""

from ...errors import OrchestrateError
from .adaptive import ADAPTIVE
from .base import SCHEME_OPTIONS, Scheme
from .default import DEFAULT
from .gauss_seidel import GAUSS_SEIDEL
from .iterate_loops import ITERATE_LOOPS
from .jacobi import JACOBI

#: Every coupling scheme, in the order the command line and the docs list them.
SCHEMES = [DEFAULT, ITERATE_LOOPS, JACOBI, GAUSS_SEIDEL, ADAPTIVE]

__all__ = ["ADAPTIVE", "DEFAULT", "GAUSS_SEIDEL", "ITERATE_LOOPS", "JACOBI", "SCHEMES", "SCHEME_OPTIONS", "Scheme",
           "chosen", "named"]


def named(name):
    """The scheme called ``name``."""
    for scheme in SCHEMES:
        if scheme.name == name:
            return scheme
    raise OrchestrateError(f"unknown algorithm '{name}' (choose from {', '.join(s.name for s in SCHEMES)})")


def chosen(name, options):
    """The scheme ``name`` with ``options`` (make_plan's SCHEME_OPTIONS) as given: an option
    the scheme does not take is refused, saying which schemes take it; with iterate_loops,
    the scheme is the one ``--iterate-loops`` makes of it."""
    scheme = named(name)
    for option, value in options.items():
        if value in (None, False, []) or option in scheme.options:
            continue
        takers = [s.name for s in SCHEMES if option in s.options]
        reason = scheme.refusals.get(option, f"it is an option of {', '.join(takers)}")
        raise OrchestrateError(f"{SCHEME_OPTIONS[option]} does not go with --algorithm {scheme.name}: {reason}")
    return scheme.with_loops_iterated() if options.get("iterate_loops") else scheme
