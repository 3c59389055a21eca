"""What a Python FMU of pythonfmu is made of, and carries inside its archive: ``TableSlave``
(the FMI side of an FMU class whose variables are data), its FMU state, the unit definitions
of its modelDescription, and the exit guard that keeps a host of pythonfmu binaries from
aborting as it exits.

The package imports nothing of orchestrate outside itself, nor fmpy or numpy: an FMU carries
it as ``resources/orchestrate/python_fmu/`` with no ``orchestrate/__init__.py`` beside it, so
in a host without orchestrate, ``orchestrate`` is a namespace package holding this alone, and
where orchestrate is installed, the installed package wins (a regular package always does).
The names are imported when first used, so that a master importing ``exit_guard`` does not
import pythonfmu.
"""

from importlib import import_module

#: Public name -> the module that defines it.
_PUBLIC = {"TableSlave": "slave", "StepRefused": "slave", "Variable": "variables",
           "parameter_variables": "variables", "InternalField": "fmu_state", "UNITS": "unit_definitions",
           "UnitDefinition": "unit_definitions"}

__all__ = list(_PUBLIC)


def __getattr__(name):
    if name in _PUBLIC:
        return getattr(import_module(f".{_PUBLIC[name]}", __name__), name)
    raise AttributeError(f"module '{__name__}' has no attribute '{name}'")
