"""orchestrate: an fmpy-based co-simulation master for SSP systems of FMI 2.0 / 3.0 FMUs.

The public API:

- ``run(ssp, **options) -> Run``: co-simulate a system, get the results back (``api``);
- ``coupling_schemes()``: {name: description} of the schemes ``run(algorithm=...)`` takes;
- ``open_system(ssp)``, ``make_plan(system, ...)``, ``simulate(plan, writer)``: the same in
  steps (read the SSP, check and plan it, run the plan into a ``results`` writer);
- ``load_result(path)``: a results file written by ``orchestrate run`` as a ``Result``;
- ``OrchestrateError``: every failure the caller can act on; ``FmuFailed`` when an FMU stops
  a run.

Applications (``apps``) add a default system, figures and metrics on top. The names are
imported when first used, so that ``import orchestrate`` (and ``orchestrate --help``) stays
light.
"""

from importlib import import_module

from .errors import OrchestrateError
from .version import __version__

#: Public name -> the module that defines it.
_PUBLIC = {"Run": "api", "coupling_schemes": "api", "default_system": "api", "run": "api", "FmuFailed": "master",
           "make_plan": "master", "simulate": "master", "Result": "results",
           "load_result": "results", "open_system": "ssp"}

__all__ = ["OrchestrateError", "__version__", *_PUBLIC]


def __getattr__(name):
    if name in _PUBLIC:
        return getattr(import_module(f".{_PUBLIC[name]}", __name__), name)
    raise AttributeError(f"module 'orchestrate' has no attribute '{name}'")
