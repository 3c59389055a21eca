"""A sweep's rows turned into the numbers the report states (benchmarks/reproduce_paper.py):

- the noise study (ssp/studies/noise_hold.toml, one sweep per controller): for every hold
  time and distribution of the noise, the ratio SP / backstepping of a torque's total
  variation over the seeds, each pair of runs meeting the same noise (same seed, hold and
  distribution: the noise depends on nothing else), and the hold time at which the median
  ratio crosses 1, where "the SP controller's inputs are smoother" flips;
- the actuator rate study (ssp/studies/actuator_rates.toml): on a grid of the pitch and yaw
  torque rate limits, the rates from which the controller still converges.

Plain functions of rows (dicts, as ``orchestrate.sweep.runner.read_rows_of`` gives them).
"""

import math
from statistics import median

from auv_core.parameters import DISTURBANCES, NOISE_GAUSSIAN, NOISE_UNIFORM

NOISE_SLOT, NOISE_DISTRIBUTION, NOISE_SEED = "plant.noise_slot", "plant.noise_distribution", "plant.noise_seed"
NOISE_KEYS = (NOISE_SLOT, NOISE_DISTRIBUTION, NOISE_SEED)
PITCH_RATE, YAW_RATE = "plant.max_pitch_torque_rate", "plant.max_yaw_torque_rate"
DISTRIBUTION_NAMES = {NOISE_UNIFORM: "uniform", NOISE_GAUSSIAN: "Gaussian"}
TABLE_DEFAULTS = {f"plant.{p.name}": p.default for p in DISTURBANCES}


def finished(row, metric):
    return row["status"] == "ok" and row.get(metric) is not None


def paired_ratios(sp_rows, backstepping_rows, metric, keys=NOISE_KEYS):
    """{(values of ``keys``): SP's ``metric`` / backstepping's} for every run both sweeps
    have with the same values of ``keys`` and both finished with the metric. A key a study
    does not vary has the parameter table's default (the ``paper`` set's value)."""
    def by_key(rows):
        return {tuple(row.get(key, TABLE_DEFAULTS[key]) for key in keys): row for row in rows if finished(row, metric)}
    sp, backstepping = by_key(sp_rows), by_key(backstepping_rows)
    return {key: sp[key][metric] / backstepping[key][metric] for key in sorted(sp.keys() & backstepping.keys())}


def ratio_summary(ratios):
    """{distribution name: {"holds": [hold times, ascending], "median", "min", "max": [the
    ratio's over the seeds at each hold], "runs": [pairs at each hold], "flip": the hold
    time where the median crosses 1 (``crossing``), or None}} of ``paired_ratios`` keyed by
    NOISE_KEYS (hold time, distribution, seed)."""
    grouped = {}
    for (hold, distribution, _), ratio in ratios.items():
        grouped.setdefault(distribution, {}).setdefault(hold, []).append(ratio)
    summary = {}
    for distribution, holds in sorted(grouped.items()):
        series = [holds[hold] for hold in sorted(holds)]
        medians = [median(values) for values in series]
        summary[DISTRIBUTION_NAMES.get(distribution, str(distribution))] = {
            "holds": sorted(holds), "median": medians, "min": [min(v) for v in series],
            "max": [max(v) for v in series], "runs": [len(v) for v in series],
            "flip": crossing(sorted(holds), medians)}
    return summary


def crossing(xs, ys, level=1.0):
    """The first x at which the curve through the points (xs, ys), xs ascending and > 0,
    reaches ``level``, the curve being linear in log x between points: where a ratio
    measured at hold times 0.2 and 0.5 s crosses 1, say. None if it never reaches it."""
    points = list(zip(xs, ys))
    if points and points[0][1] == level:
        return float(points[0][0])
    for (x0, y0), (x1, y1) in zip(points, points[1:]):
        if (y0 - level) * (y1 - level) <= 0 and y0 != y1:
            share = (level - y0) / (y1 - y0)
            return float(math.exp(math.log(x0) + share * (math.log(x1) - math.log(x0))))
    return None


def converged(row):
    return row["status"] == "ok" and bool(row.get("converged"))


def convergence_thresholds(rows, pitch=PITCH_RATE, yaw=YAW_RATE):
    """On a grid of ``pitch`` x ``yaw`` (the rate limits), where the controller converges:

    - ``both``: the smallest grid value r such that every run with both rates >= r converged;
    - ``yaw_at_fastest_pitch``: the smallest yaw rate from which every run at the largest
      pitch rate converged (the pitch actuator as fast as the grid goes);
    - ``pitch_at_fastest_yaw``: the same with the roles swapped;

    each None when no value qualifies; ``outcomes``: {status or "not converged": runs}."""
    def smallest(values, selected):
        """The smallest value whose selection of runs is not empty and converged throughout
        (a larger value selects fewer runs, so every larger one qualifies too)."""
        return min((value for value in values if (runs := selected(value)) and all(map(converged, runs))),
                   default=None)
    pitch_values, yaw_values = sorted({row[pitch] for row in rows}), sorted({row[yaw] for row in rows})
    fastest_pitch, fastest_yaw = pitch_values[-1], yaw_values[-1]
    both = smallest(sorted(set(pitch_values) | set(yaw_values)),
                    lambda r: [row for row in rows if row[pitch] >= r and row[yaw] >= r])
    yaw_threshold = smallest(yaw_values, lambda y: [row for row in rows
                                                    if row[pitch] == fastest_pitch and row[yaw] >= y])
    pitch_threshold = smallest(pitch_values, lambda p: [row for row in rows
                                                        if row[yaw] == fastest_yaw and row[pitch] >= p])
    outcomes = {}
    for row in rows:
        outcome = row["status"] if row["status"] != "ok" else ("converged" if converged(row) else "not converged")
        outcomes[outcome] = outcomes.get(outcome, 0) + 1
    return {"both": both, "yaw_at_fastest_pitch": yaw_threshold, "pitch_at_fastest_yaw": pitch_threshold,
            "fastest_pitch": fastest_pitch, "fastest_yaw": fastest_yaw, "outcomes": outcomes}


def steady_error(row):
    """The larger of a run's largest |e_v| and |e_h| after the transient (m); None if the run
    did not finish or did not get past the transient."""
    if row["status"] != "ok" or row.get("max_e_v") is None or row.get("max_e_h") is None:
        return None
    return max(row["max_e_v"], row["max_e_h"])


def steady_error_distribution(rows, band):
    """The steady error over a study's runs: how many ran, stayed within ``band`` (m), did not
    finish; the median, 90th percentile and largest of those that finished (m)."""
    errors = sorted(e for e in map(steady_error, rows) if e is not None)

    def quantile(fraction):
        if not errors:
            return None
        position = fraction * (len(errors) - 1)
        low = math.floor(position)
        high = min(low + 1, len(errors) - 1)
        return errors[low] + (position - low) * (errors[high] - errors[low])
    return {"runs": len(rows), "not_finished": len(rows) - len(errors),
            "in_band": sum(1 for e in errors if e <= band),
            "median": quantile(0.5), "p90": quantile(0.9), "max": errors[-1] if errors else None,
            "errors": errors}
