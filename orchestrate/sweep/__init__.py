"""Parameter studies: the study file (``study``), the sweep over a dask cluster (``runner``),
run statuses (``status``), the summary figures (``summary_plots``) and the units of the
table's columns (``column_units``)."""

from .runner import run_one, run_sweep
from .study import read_study

__all__ = ["read_study", "run_one", "run_sweep"]
