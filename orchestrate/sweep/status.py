"""What became of a run of a sweep: its status (see orchestrate.outcomes), and counting them."""

from ..outcomes import DIVERGENCE_CAUSES, STATUSES

__all__ = ["DIVERGENCE_CAUSES", "OUTCOME_COLUMNS", "REGION_COLUMNS", "STATUSES", "TERMINATED_COLUMN",
           "WORKER_LOSSES_COLUMN", "region_columns", "status_counts"]

#: A row's columns for a run that left its model's region (outcomes.RegionExit; the time
#: is the row's time_reached): "component.variable", its value, the bound.
REGION_COLUMNS = ("left_region_variable", "left_region_value", "left_region_bound")
#: A row's column for a run an FMU asked to terminate: that FMU (the time is time_reached).
TERMINATED_COLUMN = "terminated_by"
#: A row's column for how many workers died while running it (each time the scheduler
#: gave the run to another worker, up to its limit of worker losses per run).
WORKER_LOSSES_COLUMN = "worker_losses"
#: The columns of a run's row that say what became of it (the others: its parameters and metrics).
OUTCOME_COLUMNS = ("run_index", "run_id", "status", "error", "time_reached", "wall_time_s", "simulate_s",
                   *REGION_COLUMNS, TERMINATED_COLUMN, WORKER_LOSSES_COLUMN)


def region_columns(region):
    """The REGION_COLUMNS of a row, from an outcomes.RegionExit ({} for None)."""
    if region is None:
        return {}
    return dict(zip(REGION_COLUMNS, (f"{region.component}.{region.variable}", region.value, region.bound)))


def status_counts(rows):
    """{status: how many rows have it}, for every status in STATUSES' order."""
    return {status: sum(1 for row in rows if row["status"] == status) for status in STATUSES}
