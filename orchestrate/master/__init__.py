"""The master: plan a system (``plan``), run the plan (``loop``: fixed-step schemes, in Python
or the compiled kernel, or a scheme's own loop), coupled as one of ``schemes`` says."""

from .loop import simulate
from .plan import Plan, make_plan
from .schemes import SCHEMES
from .steps import FmuFailed

__all__ = ["FmuFailed", "Plan", "SCHEMES", "make_plan", "simulate"]
