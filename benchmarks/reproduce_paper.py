"""Paper reproduction report (Lei, Li & Pang 2021, section 5): each claim of the section checked
(the claims table), the noise the smoothness claim depends on (the noise study), runs that left
the law's region told from runs that diverged (the k1 x k2 map), and a vehicle with actuator
limits (saturation and rate limit); then the SP and the backstepping controller on the paper's
scenario, the same disturbance realization for both, the paper's four figures for each and the
metrics table.

    python benchmarks/reproduce_paper.py [--stop-time 600] [--step-size 0.01]
        [--transient 200] [--output docs] [--fmu-dir build/fmu] [--workers N]
        [--noise-study ssp/studies/noise_hold.toml] [--rates-study ssp/studies/actuator_rates.toml]
        [--k1-k2-study ssp/studies/k1_k2_grid.toml] [--robustness-study ssp/studies/robustness.toml]

Writes OUTPUT/results.md; under OUTPUT/reproduction/ the figures of each controller, the
comparison, noise_study.png, actuators.png, actuator_rates_<controller>.png and
measurements.json (every number the report states); OUTPUT/sweep_k1_k2_settling_time.png.
The single runs go through the master's Python API with the Python FMUs (systems auv_sp and
auv_backstepping); the three studies are orchestrate sweeps of the study files on the native
twins (Python and C agree to 1e-14), on one local cluster of ``--workers`` processes. The 600 s
report takes some 5 minutes on two cores.
"""

import argparse
import datetime
import json
import math
import os
import platform
import shutil
import sys
import tempfile
import time as clock
from pathlib import Path

from auv_runs import REPOSITORY, auv_ssps, native_auv_ssps, outcome_run
from auv_core.parameters import (ACTUATORS, BACKSTEPPING_GAINS, BACKSTEPPING_MATCHED_CONVERGENCE,
                                 CONTROLLER_NUMERICS, DISTURBANCES, INITIAL_STATE, MODEL, PATH, PLANT_NUMERICS,
                                 SP_GAINS, defaults)
from auv_cosim import claims, registry, studies
from auv_cosim.figures import (actuator_figure, auv_figures, controller_comparison, gain_condition_figure,
                               noise_study_figure, steady_error_figure)
from auv_cosim.gain_conditions import PAPER_BOUNDS, PAPER_SPEEDS, fast_layer, path_speed_bounds, sp_gain_conditions
from auv_cosim.metrics import (SETTLING_BAND, TRANSIENT, actuator_metrics, metric_columns,
                               path_following_metrics)
from auv_cosim.studies import DISTRIBUTION_NAMES
from orchestrate.fmi import log as fmu_log
from orchestrate.sweep.runner import cluster_client, read_rows_of, run_sweep

PARAMETER_SET = "paper"
STUDIES = REPOSITORY / "ssp" / "studies"
#: The figures' folder under the output folder (not "results": git ignores that name, the
#: master's default output folder).
FIGURES = "reproduction"
#: Report label and figure folder of each system, the proposed controller first.
CONTROLLERS = {"auv_sp": ("SP", "sp"), "auv_backstepping": ("backstepping", "backstepping")}
#: The backstepping baseline with back-calculation anti-windup, where the registry has it.
BACKSTEPPING_ANTI_WINDUP = "auv_backstepping_antiwindup"
#: Controllers beyond the paper, run in the actuator section only: (report label, folder).
ACTUATOR_CONTROLLERS = {"auv_sp_antiwindup": ("SP with anti-windup", "sp_antiwindup")} | (
    {BACKSTEPPING_ANTI_WINDUP: ("backstepping with anti-windup", "backstepping_antiwindup")}
    if BACKSTEPPING_ANTI_WINDUP in registry.systems() else {})
#: Each controller's guidance gains (k1, k2): theta_e* = k1 e_v + alpha, psi_e* = -k2 e_h - beta_h.
GAINS = {"auv_sp": ("k1", "k2"), "auv_backstepping": ("depth_error_gain", "cross_track_gain")}
#: The runs of each controller: (parameter set, values replacing the set's).
RUNS = {
    "paper": ("paper", {}),
    "no_noise": ("paper", {"plant.noise_enabled": False}),
    "perturbed": ("perturbed_model", {}),
    "torque_limit": ("paper", {"plant.torque_limit_enabled": True}),
    "rate_limit": ("paper", {"plant.rate_limit_enabled": True}),
    "saturated": ("saturated", {}),
}
#: The backstepping baseline's first, hand tuning (the parameter set matched_convergence, tuned
#: to converge like the SP controller), its paper and noise-free runs: claims 7 and 8 on it,
#: beside the defaults' (the criterion's, auv_core.baseline_gains).
HAND_TUNING = "matched_convergence"
MATCHED_RUNS = {"matched": (HAND_TUNING, {}), "matched_no_noise": (HAND_TUNING, {"plant.noise_enabled": False})}
#: The SP controller at twice the paper's k1 (the k1 x k2 map's first column past it), with
#: the law's bound as shipped and relaxed to the plant's singularity bound.
RELAXED_BOUND = 0.05
STEEP_RUNS = {"steep": {"controller.k1": 2 * defaults(SP_GAINS).k1},
              "steep_relaxed": {"controller.k1": 2 * defaults(SP_GAINS).k1, "controller.min_cos_theta": RELAXED_BOUND}}
#: One coefficient group of the plant off the controller's model at a time: (label, {plant
#: parameter: factor}). Sway and heave enter v_bar, w_bar and the velocity coupling, not the
#: pitch and yaw equations the ESO watches; pitch and yaw damping are its matched case.
SWAY_HEAVE_DAMPING = ("Y_v", "Y_vv", "Z_w", "Z_ww")
ONE_AT_A_TIME = (
    ("sway and heave damping x 0.5", {name: 0.5 for name in SWAY_HEAVE_DAMPING}),
    ("sway and heave damping x 1.2", {name: 1.2 for name in SWAY_HEAVE_DAMPING}),
    ("sway and heave masses x 0.8", {"m22": 0.8, "m33": 0.8}),
    ("sway and heave masses x 1.2", {"m22": 1.2, "m33": 1.2}),
    ("pitch and yaw damping x 0.5", {name: 0.5 for name in ("M_q", "M_qq", "N_r", "N_rr")}),
)
#: The actuator section's configurations: (run, label).
ACTUATOR_CASES = (("paper", "unlimited (the paper)"), ("torque_limit", "saturation only"),
                  ("rate_limit", "rate limit only"), ("saturated", "both: the `saturated` set"))
#: The metrics table: (metric key, row label, format).
ROWS = [
    ("rms_e_v", "RMS e_v after the transient [m]", ".3e"),
    ("rms_e_h", "RMS e_h after the transient [m]", ".3e"),
    ("iae_e_v", "IAE e_v after the transient [m s]", ".3e"),
    ("iae_e_h", "IAE e_h after the transient [m s]", ".3e"),
    ("max_e_v", "max abs e_v after the transient [m]", ".3e"),
    ("max_e_h", "max abs e_h after the transient [m]", ".3e"),
    ("settling_time_e_v", "settling time of e_v to the band [s]", ".2f"),
    ("settling_time_e_h", "settling time of e_h to the band [s]", ".2f"),
    ("settling_time", "settling time of both [s]", ".2f"),
    ("integral_tau_q_squared", "integral of tau_q^2 [N^2 m^2 s]", ".4g"),
    ("integral_tau_r_squared", "integral of tau_r^2 [N^2 m^2 s]", ".4g"),
    ("total_variation_tau_q", "total variation of tau_q [N m]", ".4g"),
    ("total_variation_tau_r", "total variation of tau_r [N m]", ".4g"),
    ("rms_disturbance_estimate_error_q", "RMS error of the d_q estimate after the transient [N m]", ".4f"),
    ("rms_disturbance_estimate_error_r", "RMS error of the d_r estimate after the transient [N m]", ".4f"),
    ("converged", "converged (within the band after the transient)", ""),
]


def machine_state():
    """When and where, and how busy the machine is (the load average over 1, 5, 15 min)."""
    return {"date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
            "load_average": [round(value, 2) for value in os.getloadavg()]}


# ------------------------------------------------------------------ measuring
def run_summary(outcome, run, transient):
    """How a run ended, its path-following metrics (if it got past the transient) and how
    each torque channel met the actuators (the limit being the parameter table's)."""
    summary = {"status": outcome.status, "time_reached": outcome.time_reached,
               "left_region": None if outcome.region is None else outcome.region.record(),
               "wall_time": outcome.wall_time}
    if outcome.ok and run.time[-1] >= transient:
        summary["metrics"] = path_following_metrics(run.time, metric_columns(run), transient)
    limits = defaults(ACTUATORS)
    if len(run.time) > 1:
        summary["actuators"] = {axis: actuator_metrics(run.time, run[f"tau_{axis}"], run[f"tau_{axis}_applied"], limit)
                                for axis, limit in (("q", limits.max_pitch_torque), ("r", limits.max_yaw_torque))}
        summary["max_abs_theta"] = float(max(abs(value) for value in run["theta"]))
    return summary


def single_runs(ssps, stop_time, step_size, transient, log):
    """{system: {run name: (AuvRun, summary, measurements or None)}}."""
    runs = {}
    for system in (*CONTROLLERS, *ACTUATOR_CONTROLLERS):
        if system in ACTUATOR_CONTROLLERS:
            gains, cases = None, {case: RUNS[case] for case, _ in ACTUATOR_CASES}
        else:
            gains = tuple(getattr(defaults(SP_GAINS, BACKSTEPPING_GAINS), name) for name in GAINS[system])
            cases = dict(RUNS) | ({name: ("paper", values) for name, values in STEEP_RUNS.items()}
                                  if system == "auv_sp" else MATCHED_RUNS)
        runs[system] = {}
        for name, (parameter_set, values) in cases.items():
            outcome, run = outcome_run(ssps[system], parameter_set, stop_time, step_size, values)
            log(f"{system} {name}: {outcome.status}, {outcome.time_reached:g} s in {outcome.wall_time:.1f} s wall")
            summary = run_summary(outcome, run, transient)
            if name in MATCHED_RUNS:
                gains = tuple(BACKSTEPPING_MATCHED_CONVERGENCE[name] for name in GAINS[system])
            measured = claims.run_measurements(run, gains, transient) if name in ("paper", "no_noise", "perturbed",
                                                                                   *MATCHED_RUNS) \
                and "metrics" in summary and gains is not None else None
            runs[system][name] = (run, summary, measured)
    return runs


def one_at_a_time(native, stop_time, step_size, transient, log):
    """{case label: {controller label: steady error (m) or None}} of the ONE_AT_A_TIME cases,
    on the native systems."""
    table = defaults(MODEL)
    cases = {}
    for case, factors in ONE_AT_A_TIME:
        values = {f"plant.{name}": factor * getattr(table, name) for name, factor in factors.items()}
        cases[case] = {}
        for system, (label, _) in CONTROLLERS.items():
            outcome, run = outcome_run(native[system], PARAMETER_SET, stop_time, step_size, values)
            summary = run_summary(outcome, run, transient)
            metrics = summary.get("metrics")
            cases[case][label] = None if metrics is None else max(metrics["max_e_v"], metrics["max_e_h"])
            log(f"{system} {case}: {outcome.status}")
    return cases


def sweeps(native, studies_files, output, workers, log):
    """Run each study of ``studies_files`` ({key: (study file, [systems])}) on the native
    systems, on one local cluster; {key: {system: rows}}."""
    results = {}
    with cluster_client(workers, None) as client:
        address = client.scheduler.address
        for key, (study, systems) in studies_files.items():
            results[key] = {}
            for system in systems:
                started = clock.perf_counter()
                parquet = run_sweep(native[system], study, scheduler=address, output=output / f"{key}_{system}",
                                    show_progress=False)
                results[key][system] = read_rows_of(parquet)
                log(f"{key} on {system}: {len(results[key][system])} runs in {clock.perf_counter() - started:.0f} s")
    return results


def noise_study(rows, no_noise_ratios):
    """The numbers of the noise study: for each torque the ratio_summary, the runs, seeds."""
    sp, backstepping = (rows[system] for system in CONTROLLERS)
    summaries = {torque: studies.ratio_summary(studies.paired_ratios(sp, backstepping, f"total_variation_{torque}"))
                 for torque in ("tau_q", "tau_r")}
    return {**summaries, "no_noise": no_noise_ratios,
            "runs": {CONTROLLERS[s][0]: len(rows[s]) for s in CONTROLLERS},
            "not_ok": {CONTROLLERS[s][0]: sum(1 for row in rows[s] if row["status"] != "ok") for s in CONTROLLERS},
            "not_converged": {CONTROLLERS[s][0]: sum(1 for row in rows[s] if not studies.converged(row))
                              for s in CONTROLLERS},
            "seeds": sorted({row[studies.NOISE_SEED] for row in sp})}


def outcome_counts(rows):
    counts = {}
    for row in rows:
        counts[row["status"]] = counts.get(row["status"], 0) + 1
    return counts


def run_report(stop_time, step_size, transient, output, fmu_dir=None, workers=None, study_files=None,
               log=print):
    output = Path(output)
    figures_dir = output / FIGURES
    fmu_log.SHOW["enabled"] = False  # a run's refusal is in its status, not on the terminal
    started, start_state = clock.perf_counter(), machine_state()
    study_files = {"noise": STUDIES / "noise_hold.toml", "rates": STUDIES / "actuator_rates.toml",
                   "k1_k2": STUDIES / "k1_k2_grid.toml", "robustness": STUDIES / "robustness.toml"} | (study_files or {})
    with tempfile.TemporaryDirectory(prefix="reproduce_") as scratch:
        scratch = Path(scratch)
        runs = single_runs(auv_ssps(scratch / "python", fmu_dir), stop_time, step_size, transient, log)
        native = native_auv_ssps(scratch / "native", fmu_dir)
        swept = sweeps(native, {"noise": (study_files["noise"], list(CONTROLLERS)),
                                "rates": (study_files["rates"], list(CONTROLLERS)),
                                "k1_k2": (study_files["k1_k2"], ["auv_sp"]),
                                "robustness": (study_files["robustness"], list(CONTROLLERS))},
                        scratch / "sweeps", workers, log)
        cases = one_at_a_time(native, stop_time, step_size, transient, log)
        figures_dir.mkdir(parents=True, exist_ok=True)
        rate_maps = {system: settling_map(scratch / "sweeps" / f"rates_{system}",
                                          figures_dir / f"actuator_rates_{CONTROLLERS[system][1]}.png")
                     for system in CONTROLLERS}
        k1_k2_map = settling_map(scratch / "sweeps" / "k1_k2_auv_sp", output / "sweep_k1_k2_settling_time.png")

    measured = assemble(runs, swept, cases, transient)
    conditions = {"bounds": gain_conditions_of(runs), "printed": gain_conditions_of(runs, PAPER_SPEEDS)}
    gain_map = gain_condition_figure(map_runs(swept["k1_k2"]["auv_sp"]), conditions["bounds"],
                                     figures_dir / "gain_conditions.png", printed=conditions["printed"])
    measured["gain_conditions"] = gain_condition_comparison(swept["k1_k2"]["auv_sp"], conditions)
    robustness_figure = steady_error_figure(measured["robustness"]["draws"], SETTLING_BAND,
                                            figures_dir / "robustness.png")
    written = [gain_map, robustness_figure]
    for system, (label, folder) in CONTROLLERS.items():
        target = figures_dir / folder
        target.mkdir(parents=True, exist_ok=True)
        written += auv_figures(runs[system]["paper"][0], target)
    comparison = controller_comparison({CONTROLLERS[s][0]: runs[s]["paper"][0] for s in CONTROLLERS},
                                       figures_dir / "comparison.png", steady_from=transient)
    noise_figure = noise_study_figure({t: measured["noise_study"][t] for t in ("tau_q", "tau_r")},
                                      measured["noise_study"]["no_noise"], measured["noise"]["slot"],
                                      figures_dir / "noise_study.png")
    actuators = actuator_figure({label: runs[s]["saturated"][0] for s, (label, _) in (CONTROLLERS | ACTUATOR_CONTROLLERS).items()},
                                defaults(ACTUATORS).max_pitch_torque, figures_dir / "actuators.png")
    measured["machine"] = {"platform": platform.platform(), "cpus": os.cpu_count(), "start": start_state,
                           "end": machine_state(), "wall_time_s": round(clock.perf_counter() - started, 1)}
    (figures_dir / "measurements.json").write_text(json.dumps(measured, indent=1) + "\n")
    report = output / "results.md"
    report.write_text(markdown(measured, runs, output, stop_time, step_size, transient,
                               {"comparison": comparison, "noise": noise_figure, "actuators": actuators,
                                "rates": rate_maps, "k1_k2": k1_k2_map, "gain_conditions": gain_map,
                                "robustness": robustness_figure}))
    maps = [path for path in (k1_k2_map, *rate_maps.values()) if path is not None]
    return [report, figures_dir / "measurements.json", comparison, noise_figure, actuators, *maps, *written]


def gain_conditions_of(runs, speeds=None):
    """conditions(k1, k2): the paper's gain conditions for the SP gains with these k1, k2, from
    the default scenario's initial errors (its first communication point); the speeds U_1, U_2
    those of the bounds through [5], or ``speeds``."""
    gains, paper = defaults(SP_GAINS), runs["auv_sp"]["paper"][0]
    e_v, e_h = float(paper["e_v"][0]), float(paper["e_h"][0])
    surge = defaults(MODEL).surge_speed
    fast = fast_layer(defaults(MODEL), gains.k7, gains.k9, surge)
    return lambda k1, k2: sp_gain_conditions(k1, k2, gains.k3, gains.k4, gains.k5, gains.k6, surge, e_v, e_h, fast,
                                             speeds=speeds)


def map_outcome(row):
    if studies.converged(row):
        return "converged"
    if row["status"] == "ok":
        return "settled" if row.get("settling_time") is not None else "ok"
    return row["status"] if row["status"] == "left_region" else "diverged"


def map_runs(rows):
    """[(k1, k2, outcome, settling time)] of the k1 x k2 map's rows."""
    return [(row["controller.k1"], row["controller.k2"], map_outcome(row), row.get("settling_time")) for row in rows]


#: The rows of the gain conditions' table: (key, speeds: "bounds" or "printed", GainConditions property).
CONDITION_ROWS = (("quarter_turn_at_start", "bounds", "quarter_turn_at_start"),
                  ("quarter_turn_over_the_bounds", "bounds", "quarter_turn_over_the_bounds"),
                  ("conditions_50_51", "bounds", "conditions_50_51"),
                  ("conditions_50_53", "bounds", "conditions_50_53"),
                  ("conditions_50_53_printed", "printed", "conditions_50_53"))


def gain_condition_comparison(rows, conditions):
    """The paper's gains' conditions, and over the map each condition's prediction against the
    runs: {condition: {"holds, settled": n, "holds, not settled": n, ...}}. ``conditions``:
    {"bounds": conditions(k1, k2) over the speeds of the bounds, "printed": over the paper's
    printed speeds}. Settled: within the band by the end of the run, which is what asymptotic
    stability predicts (a small gain settles after the transient's end, and is no counterexample)."""
    gains = defaults(SP_GAINS)
    table = {}
    for name, speeds, held in CONDITION_ROWS:
        counts = {}
        for k1, k2, outcome, _ in map_runs(rows):
            key = ("holds" if getattr(conditions[speeds](k1, k2), held) else "fails") + ", " + (
                "settled" if outcome in ("converged", "settled") else "not settled")
            counts[key] = counts.get(key, 0) + 1
        table[name] = counts
    found = [(k1, k2, outcome, conditions["bounds"](k1, k2), conditions["printed"](k1, k2))
             for k1, k2, outcome, _ in map_runs(rows)]
    unsettled = lambda outcome: outcome not in ("converged", "settled")  # noqa: E731
    return {"paper": conditions["bounds"](gains.k1, gains.k2).record(),
            "paper_printed": conditions["printed"](gains.k1, gains.k2).record(),
            "bounds": PAPER_BOUNDS, "speeds": {"bounds": path_speed_bounds(defaults(MODEL).surge_speed),
                                               "printed": PAPER_SPEEDS},
            "map": table,
            # where a condition holds and the run did not settle; where only the start's
            # |k e| < pi/2 held and the run left the law's region
            "holds_not_settled": sorted((k1, k2, outcome) for k1, k2, outcome, held, _ in found
                                        if held.conditions_50_51 and unsettled(outcome)),
            "all_hold_not_settled": sorted((k1, k2, outcome) for k1, k2, outcome, held, printed in found
                                           if (held.conditions_50_53 or printed.conditions_50_53) and unsettled(outcome)),
            "settled_where_52_53_fail": sorted((k1, k2) for k1, k2, outcome, held, _ in found
                                               if not held.conditions_50_53 and not unsettled(outcome)),
            "start_only_left_region": sorted((k1, k2) for k1, k2, outcome, held, _ in found
                                             if outcome == "left_region" and held.quarter_turn_at_start
                                             and not held.conditions_50_51)}


def settling_map(sweep_folder, target):
    """The sweep's settling-time heat map copied to ``target``; None where the sweep drew
    none (no run of its grid settled within the stop time: a map would be an empty panel)."""
    drawn = sweep_folder / "heatmap_settling_time.png"
    if not drawn.exists():
        return None
    shutil.copyfile(drawn, target)
    return target


def figure_line(alt, path):
    """A figure of the report, or the sentence that says why it is not there."""
    if path is None:
        return f"*{alt}: no map, since no run of the grid settled within its stop time.*"
    return f"![{alt}]({path})"


def assemble(runs, swept, cases, transient):
    """Every number of the report, JSON-able: the claims' inputs and the sections' tables."""
    plant, path = defaults(DISTURBANCES), defaults(PATH, MODEL)
    labels = {system: CONTROLLERS[system][0] for system in CONTROLLERS}

    def total_variation_ratios(case):
        sp, backstepping = (runs[s][case][1]["metrics"] for s in CONTROLLERS)
        return {t: sp[f"total_variation_{t}"] / backstepping[f"total_variation_{t}"] for t in ("tau_q", "tau_r")}
    measured = {
        "transient": transient, "band": SETTLING_BAND,
        "noise": {"amplitude": plant.noise_amplitude, "slot": plant.noise_slot, "seed": plant.noise_seed,
                  "distribution": DISTRIBUTION_NAMES[plant.noise_distribution],
                  # uniform on [-A, A) and the Gaussian of the same variance: RMS A / sqrt(3)
                  "rms": plant.noise_amplitude / math.sqrt(3.0),
                  "label": f"{DISTRIBUTION_NAMES[plant.noise_distribution]}, amplitude "
                           f"{plant.noise_amplitude:g} N m, held {plant.noise_slot:g} s"},
        "turn_rate": path.surge_speed / path.path_radius,
        "controllers": {labels[s]: {case: runs[s][case][2] for case in ("paper", "no_noise", "perturbed")}
                        for s in CONTROLLERS},
        "runs": {label: {name: summary for name, (_, summary, _) in runs[s].items()}
                 for s, (label, _) in (CONTROLLERS | ACTUATOR_CONTROLLERS).items()},
    }
    if any(measured["controllers"][label][case] is None for label in labels.values()
           for case in ("paper", "no_noise", "perturbed")):
        raise SystemExit("a run of the claims did not finish: " + json.dumps(measured["runs"], default=str))
    measured["noise_study"] = noise_study(swept["noise"], total_variation_ratios("no_noise"))
    measured["rate_study"] = {labels[s]: studies.convergence_thresholds(swept["rates"][s]) for s in CONTROLLERS}
    k1_k2 = swept["k1_k2"]["auv_sp"]
    measured["k1_k2"] = {"outcomes": outcome_counts(k1_k2), "runs": len(k1_k2),
                         "converged": sum(1 for row in k1_k2 if studies.converged(row)),
                         "left_region": sorted({(row["controller.k1"], round(row["time_reached"], 2))
                                                for row in k1_k2 if row["status"] == "left_region"})}
    measured["robustness"] = {"draws": {labels[s]: studies.steady_error_distribution(swept["robustness"][s], SETTLING_BAND)
                                        for s in CONTROLLERS}, "cases": cases}
    measured["claims"] = [claim.record() for claim in claims.paper_claims(measured)]
    measured["matched_baseline"] = matched_baseline(measured, runs)
    return measured


def matched_baseline(measured, runs):
    """Claims 7 and 8 on the hand-tuned baseline (matched_convergence): the same rules, the
    baseline's paper and noise-free runs those of MATCHED_RUNS; the noise study ran on the
    defaults only, so no hold time is known for this one."""
    sp, backstepping = (CONTROLLERS[s][0] for s in CONTROLLERS)
    matched = dict(measured, controllers={
        sp: measured["controllers"][sp],
        backstepping: {"paper": runs["auv_backstepping"]["matched"][2],
                       "no_noise": runs["auv_backstepping"]["matched_no_noise"][2]}},
        noise_study={t: {measured["noise"]["distribution"]: {"flip": None}} for t in ("tau_q", "tau_r")})
    return {"gains": dict(BACKSTEPPING_MATCHED_CONVERGENCE),
            "claims": [rule(matched, [sp, backstepping]).record()
                       for rule in (claims.performance_close, claims.inputs_smoother)]}


def matched_baseline_section(measured):
    found = measured["matched_baseline"]
    tuned = found["gains"]
    shipped = defaults(BACKSTEPPING_GAINS)
    sp, backstepping = (CONTROLLERS[s][0] for s in CONTROLLERS)
    by_number = {claim["quote"]: number for number, claim in enumerate(measured["claims"], start=1)}
    lines = [
        "## The baseline tuned by a stated criterion",
        "",
        "The paper gives neither its backstepping law nor its gains; the project's baseline "
        "([docs/model.md](model.md#backstepping-baseline)) takes its gains from a criterion fixed before any "
        "comparison (`auv_core/baseline_gains.py`, the defaults of `BACKSTEPPING_GAINS`): each loop of the baseline "
        "gets the linearized bandwidth of the SP loop doing the same job: "
        f"k_1 = k1 = {shipped.depth_error_gain:g}, k_2 = k2 = {shipped.cross_track_gain:g}, "
        f"k_3 = k3 + k5 = {shipped.pitch_tracking_gain:g}, k_q = (\\|M_q\\| + k7) / m55 = {shipped.pitch_rate_gain:.4g}, "
        f"k_r = (\\|N_r\\| + k9) / m66 = {shipped.yaw_rate_gain:.4g} 1/s, w_q = 1 / (lambda_q m55) = "
        f"{shipped.pitch_integral_frequency:.4g} 1/s (the ESO's rate). The claims above, the noise study, the "
        "robustness study and the actuator runs use it. Its rate loop (k_q "
        f"{shipped.pitch_rate_gain:.2g} 1/s, the integral at {shipped.pitch_integral_frequency:.2g} 1/s) is as fast as "
        f"the SP law's, where the first tuning's was {tuned['pitch_rate_gain']:g} 1/s against the ESO's "
        f"{defaults(SP_GAINS).lambda_q * defaults(MODEL).m55:g} s time constant: claim 8 depends on that bandwidth.",
        "",
        f"The project's first tuning, the parameter set `{HAND_TUNING}` (k_1 {tuned['depth_error_gain']:g}, "
        f"k_2 {tuned['cross_track_gain']:g} rad/m, k_q, k_r, w_q, w_r {tuned['pitch_rate_gain']:g} 1/s), was tuned by "
        "hand until the baseline converged about as fast as the SP controller, so that claim 7 held by "
        "construction. Claims 7 and 8 by the same rules on it (the noise study's hold times were run on the "
        "defaults only):",
        "",
        f"| # | claim | metric | SP | backstepping, `{HAND_TUNING}` | verdict |",
        "|---|---|---|---|---|---|",
    ]
    for claim in found["claims"]:
        lines.append(f"| {by_number.get(claim['quote'], '')} | \"{cell(claim['quote'])}\" | {cell(claim['metric'])} | "
                     f"{cell(claim['values'][sp])} | {cell(claim['values'][backstepping])} | {cell(claim['verdict'])} |")
    return lines + [""]


CONDITION_LABELS = {"quarter_turn_at_start": "\\|k1 e_v\\|, \\|k2 e_h\\| < pi/2 at the start",
                    "quarter_turn_over_the_bounds": "\\|k1 e_v\\|, \\|k2 e_h\\| < pi/2 over the bounds",
                    "conditions_50_51": "[50] and [51] for a common eta_2",
                    "conditions_50_53": "[50]-[53] for a common (eta_1, eta_2)",
                    "conditions_50_53_printed": "[50]-[53], over the paper's printed speeds"}


def robustness_section(measured, figure):
    found = measured["robustness"]
    band = measured["band"]
    labels = list(found["draws"])

    def metres(value):
        return "not finished" if value is None else f"{value:.3g}"
    lines = [
        "## Robustness to model errors",
        "",
        "Claim 1 rests on this study. The plant's 13 hydrodynamic coefficients (masses with added mass, linear and "
        "quadratic damping) are drawn independently within +/-20 % of the paper's values while the controllers keep "
        "the nominal model (`ssp/studies/robustness.toml`, the paper's disturbances and noise seed; the same draws "
        "for both controllers), and one coefficient group is put off at a time. The steady error is the larger of "
        f"the largest \\|e_v\\| and \\|e_h\\| after {measured['transient']:g} s; the band is {band:g} m.",
        "",
        "| controller | draws | finished | in the band | median [m] | 90 % [m] | largest [m] |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for label, draws in found["draws"].items():
        lines.append(f"| {label} | {draws['runs']} | {draws['runs'] - draws['not_finished']} | {draws['in_band']} | "
                     f"{metres(draws['median'])} | {metres(draws['p90'])} | {metres(draws['max'])} |")
    lines += ["", "| one group off the model | " + " | ".join(f"{label} steady error [m]" for label in labels) + " |",
              "|---|" + "---:|" * len(labels)]
    for case, errors in found["cases"].items():
        lines.append(f"| {case} | " + " | ".join(metres(errors[label]) for label in labels) + " |")
    lines += [
        "",
        "Why the SP controller is the sensitive one. Its ESO estimates whatever enters the pitch and yaw equations "
        "beside its nominal model ([docs/model.md](model.md#integral-eso)): the disturbances and any error of the "
        "pitch and yaw coefficients, which it rejects (the last row). An error in the sway or heave equations is not "
        "matched: it changes the sway and heave velocities the vehicle settles at, while the law computes v_bar, "
        "w_bar from the nominal d22, d33 ([41]). The term -k10 (v - v_bar) of tau_r1 ([45], k10 = -64.9 N s) then "
        "turns the sway mismatch into a yaw torque that the yaw loop balances with a yaw-error offset, and the "
        "offset is a cross-track error (and -k8 (w - w_bar) the same in depth). Scaling every coefficient by one "
        "factor (the `perturbed_model` set) leaves v_bar and w_bar exact, which is why that test could not fail. "
        "The backstepping law has no such term: its integral estimates act on the rate errors alone.",
        "",
        f"![steady error over the draws]({figure})",
        "",
    ]
    return lines


def gain_condition_section(measured, figure):
    found = measured["gain_conditions"]
    paper, printed, bounds = found["paper"], found["paper_printed"], found["bounds"]
    u1_min, u1_max, u2_min, u2_max = found["speeds"]["bounds"]
    p1_min, p1_max, p2_min, p2_max = found["speeds"]["printed"]
    weights = paper["weights"]

    def fast_verdict(record):
        if record["fast_weights"] is None:
            return "fail: no pair (eta_1, eta_2) makes Pi_1 and Pi_2 positive definite"
        low, high = record["fast_weights"]
        eta_1, eta_2 = record["fast_example"]
        return (f"hold, for eta_2 in ({low:.4f}, {high:.4f}) with a matching eta_1 (for example eta_1 = "
                f"{eta_1:.3f} at eta_2 = {eta_2:.4f})")
    lines = [
        "## The paper's gain conditions",
        "",
        "The paper's stability argument ([docs/model.md](model.md#the-papers-gain-conditions)) asks for |k1 e_v| < pi/2 "
        "and |k2 e_h| < pi/2 and for the matrices of its composite Lyapunov function to be positive definite, "
        "conditions [50]-[53]: A_1, A_2 ([50], [51]: the ultra-slow errors against the angle layer) and Pi_1, Pi_2 "
        "([52], [53]: the same with the fast velocity errors added), for one pair of weights (eta_1, eta_2). "
        "`auv_cosim/gain_conditions.py` evaluates all of them, the constants of Pi_1, Pi_2 re-derived from the paper's "
        "appendix (the fast layer's bounds on the quasi-steady states' motion), with the speeds U_1, U_2 bounded by "
        f"the paper's section-5 bounds (\\|e_v\\| < {bounds['e_v']:g} m, \\|e_h\\| < {bounds['e_h']:g} m, \\|v\\|, "
        f"\\|w\\| < {bounds['v']:g} m/s, \\|zdot_p\\| < {bounds['zdot_p']:g} m/s, \\|cos theta\\|, "
        f"\\|cos(theta - alpha)\\| > {bounds['cos_theta_alpha']:g}) in two ways: through [5], which gives "
        f"{u1_min:g} <= U_1 <= {u1_max:.3g} and {u2_min:g} <= U_2 <= {u2_max:.3g} m/s, and the narrower ranges the "
        f"paper prints for the same bounds, {p1_min:g} < U_1 < {p1_max:g} and {p2_min:g} < U_2 < {p2_max:g} m/s "
        "(as if the path's descent entered U_1 without the 1 / cos(theta - alpha) of [5]).",
        "",
        f"For the paper's gains: \\|k1 e_v(0)\\| = {paper['initial_depth_angle']:.3g} rad and \\|k2 e_h(0)\\| = "
        f"{paper['initial_cross_track_angle']:.3g} rad at the start (below pi/2 = 1.571), "
        f"{paper['region_depth_angle']:.3g} and {paper['region_cross_track_angle']:.3g} rad at the bounds' largest "
        "errors; [50] and [51] hold "
        + (f"for eta_2 in ({weights[0]:.4f}, {weights[1]:.4f}), a narrow band next to 1: the weight the composite "
           "function must put on the angle errors' layer" if weights is not None else "for no common eta_2")
        + f". [50]-[53] together, over the speeds of [5], {fast_verdict(paper)}; over the paper's printed speeds, "
        f"{fast_verdict(printed)}."
        + (" The paper's own gains are inside its region only with its printed speed ranges; the run with them "
           "settles (claim 7's table), so over the wider speeds the conditions are conservative, as sufficient "
           "conditions may be." if printed["conditions_50_53"] and not paper["conditions_50_53"] else ""),
        "",
        "Over the k1 x k2 map (`ssp/studies/k1_k2_grid.toml`; k3 ... k9 the paper's), each condition's prediction "
        "against the runs:",
        "",
        "| condition | holds, settled | holds, not settled | fails, settled | fails, not settled |",
        "|---|---:|---:|---:|---:|",
    ]
    for name, counts in found["map"].items():
        lines.append(f"| {CONDITION_LABELS[name]} | " + " | ".join(
            str(counts.get(key, 0)) for key in ("holds, settled", "holds, not settled", "fails, settled",
                                                "fails, not settled")) + " |")
    lines += ["", "Settled: within the band from some time of the 600 s run on (a small gain settles after the "
              "transient's end; the map's \"converged\" asks for the band from 200 s). The conditions are sufficient, "
              "not necessary: a run that settles where they fail does not contradict them, one that does not settle "
              "where they hold would (within the bounds they assume; a run that leaves those bounds is outside what "
              "they speak of).", ""]

    def cells(found_runs):
        return ", ".join(f"(k1, k2) = ({k1:g}, {k2:g}) rad/m, {outcome}" for k1, k2, outcome in found_runs)

    def slow_decay(found_runs):
        if not all(outcome == "ok" for _, _, outcome in found_runs):
            return ""
        smallest = min(min(k1, k2) for k1, k2, _ in found_runs)
        return (": each ran to the end, still approaching the band: the error decays at about k u, and the "
                f"smallest gain, {smallest:g} rad/m, gives a time constant near "
                f"{1 / (smallest * defaults(MODEL).surge_speed):.0f} s, beyond what a 600 s run shows")
    unsettled, all_unsettled = found["holds_not_settled"], found["all_hold_not_settled"]
    if unsettled:
        lines += ["Where [50] and [51] hold, the runs that did not settle: " + cells(unsettled) + slow_decay(unsettled)
                  + ".", ""]
    lines += [("Where [50]-[53] hold (either speed range), the runs that did not settle: " + cells(all_unsettled)
               + slow_decay(all_unsettled) + "." if all_unsettled else
               "Every run where [50]-[53] hold (either speed range) settled: no run contradicts them."),
              "", f"{len(found['settled_where_52_53_fail'])} runs settled where [50]-[53] fail over the speeds of [5]"
              + (" (the paper's own gains among them)" if (defaults(SP_GAINS).k1, defaults(SP_GAINS).k2)
                 in found["settled_where_52_53_fail"] else "") + ".", ""]
    if found["start_only_left_region"]:
        lines += [f"{len(found['start_only_left_region'])} runs left the law's region where \\|k e\\| < pi/2 held at "
                  "the start but [50] and [51] do not (k1 = " + ", ".join(sorted({f"{k1:g}" for k1, _ in
                                                                              found["start_only_left_region"]}))
                  + " rad/m): the conditions ask for it over the bounds' errors, and exclude them.", ""]
    lines += [f"![the paper's gain conditions over the k1 x k2 map]({figure})", ""]
    return lines


# ------------------------------------------------------------------ writing
def format_metric(value, spec):
    if value is None:
        return "not settled"
    if isinstance(value, bool):
        return "yes" if value else "**no**"
    return format(value, spec)


def cell(text):
    return str(text).replace("|", "\\|")


def how_it_ended(summary):
    if summary["status"] == "ok":
        return "ran to the end"
    region = summary["left_region"]
    if region is not None:
        return (f"**left the law's region** at t = {region['time']:g} s ({region['variable']} = "
                f"{region['value']:.3g} rad, bound {region['bound']})")
    return f"**{summary['status']}** at t = {summary['time_reached']:g} s"


def markdown(measured, runs, output, stop_time, step_size, transient, figures):
    relative = lambda path: Path(path).relative_to(output).as_posix()  # noqa: E731
    labels = [CONTROLLERS[system][0] for system in CONTROLLERS]
    machine = measured["machine"]
    command = "python benchmarks/reproduce_paper.py" + (
        "" if (stop_time, step_size, transient) == (600.0, 0.01, TRANSIENT) else
        f" --stop-time {stop_time:g} --step-size {step_size:g} --transient {transient:g}")
    lines = [
        "# Reproduction of Lei, Li & Pang (2021), section 5",
        "",
        f"Written {machine['end']['date']} by `{command}` on {machine['platform']} ({machine['cpus']} CPUs), "
        f"in {machine['wall_time_s']:.0f} s; load average (1, 5, 15 min) {machine['start']['load_average']} "
        f"at the start, {machine['end']['load_average']} at the end (a shared machine: wall times are "
        "indicative, every other number is exact and repeatable). Every number below is in "
        f"[`{FIGURES}/measurements.json`]({FIGURES}/measurements.json).",
        "",
        "What \"reproduction\" means here: each claim of the paper's section 5 is checked qualitatively, by a "
        "metric and a threshold of the project's choosing, on the project's scenario. No number is compared with "
        "the paper's figures (the paper prints none of the quantities, and its scenario is not fully specified): "
        "the helix's radius, slope, depth and centre, the noise's distribution and 0.1 s hold, q_p = 0 and the "
        "backstepping controller are the project's choices, marked as such in the scenario table below and in "
        "[docs/model.md](model.md#choices), beside what the paper fixes (vehicle, gains, initial state, the "
        "disturbances' sizes). A verdict says whether the paper's statement holds on this scenario, not that our "
        "curves match the paper's.",
        "",
        "## The paper's claims, checked",
        "",
        "Each claim of the paper's section 5 (its simulation results, Figs. 5-8 and the text), the "
        f"metric that tests it, our value for each controller on the default scenario ({stop_time:g} s, the "
        "disturbances of section 5, noise seed 1; the scenario is below) and the verdict. The claims "
        "are about the proposed (SP) controller: its value decides, except where a claim compares the two. "
        "The rules and thresholds are `auv_cosim/claims.py`'s.",
        "",
        "| # | where | claim | metric | " + " | ".join(labels) + " | verdict |",
        "|---|---|---|---|" + "---|" * len(labels) + "---|",
    ]
    for number, claim in enumerate(measured["claims"], start=1):
        lines.append(f"| {number} | {claim['source']} | \"{cell(claim['quote'])}\" | {cell(claim['metric'])} | "
                     + " | ".join(cell(claim["values"][label]) for label in labels) + f" | {cell(claim['verdict'])} |")
    lines += [
        "",
        "Not checked: \"in implementations, the complexity of the proposed method is much simpler than that of "
        "the backstepping control\". The paper does not give its backstepping design; ours is derived in "
        "`fmu_src/auv_core/backstepping.py`, so its complexity says nothing of the paper's.",
        "",
    ]
    lines += matched_baseline_section(measured)
    lines += noise_section(measured, relative(figures["noise"]))
    lines += region_section(measured, runs, figures["k1_k2"] and relative(figures["k1_k2"]))
    lines += robustness_section(measured, relative(figures["robustness"]))
    lines += gain_condition_section(measured, relative(figures["gain_conditions"]))
    lines += actuator_section(measured, runs, relative(figures["actuators"]),
                              {s: p and relative(p) for s, p in figures["rates"].items()})
    lines += [
        *scenario_section(measured, stop_time, step_size, transient),
        f"- Metrics (`auv_cosim.metrics.path_following_metrics`): the steady-state ones after "
        f"t = {transient:g} s (the transient), the settling times to a {SETTLING_BAND:g} m band "
        "(from then on |e| stays inside), the torque integrals and total variations over the "
        "whole run; integrals trapezoidal, RMS = sqrt(integral of e^2 / duration). The "
        "disturbance estimate is the SP controller's -tau_q2, -tau_r2 (its ESO) and the "
        "backstepping controller's d_q_estimate, d_r_estimate.",
        "",
        "## Metrics",
        "",
        "| metric | " + " | ".join(labels) + " |",
        "|---|" + "---:|" * len(labels),
    ]
    for key, label, spec in ROWS:
        cells = [format_metric(runs[system]["paper"][1]["metrics"].get(key), spec) for system in CONTROLLERS]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines.append("| wall time of the run [s] (shared machine: indicative) | " +
                 " | ".join(f"{runs[system]['paper'][1]['wall_time']:.1f}" for system in CONTROLLERS) + " |")
    lines += ["", "## Both controllers", "", f"![SP and backstepping overlaid]({relative(figures['comparison'])})", ""]
    titles = ("3D path and projections", "path-following errors and velocities",
              "control torques", "disturbances and their estimates")
    for system, (label, folder) in CONTROLLERS.items():
        lines += [f"## {label} controller", ""]
        for title, name in zip(titles, ("path", "errors_velocities", "torques", "disturbances")):
            lines += [f"![{label}: {title}]({FIGURES}/{folder}/{name}.png)", ""]
    return "\n".join(lines)


PAPER, PROJECT = "the paper's", "**the project's choice**"


def scenario_section(measured, stop_time, step_size, transient):
    """The scenario's table: each parameter, its value, whose choice it is, where docs/model.md
    says more."""
    table = defaults(MODEL, INITIAL_STATE, PATH, DISTURBANCES, SP_GAINS, CONTROLLER_NUMERICS, PLANT_NUMERICS)
    noise = measured["noise"]
    rows = [
        ("vehicle: masses, inertias, damping coefficients, u", f"section 5's, u = {table.surge_speed:g} m/s", PAPER,
         "kinetics"),
        ("\"d = 0.02\"", f"read as the metacentric offset zg = {table.zg:g} m", PROJECT, "kinetics"),
        ("g", f"{table.g:g} m/s^2", PROJECT, "kinetics"),
        ("initial state", f"x, y, z = {table.x0:g}, {table.y0:g}, {table.z0:g} m; angles, v, w, q, r, torques 0",
         PAPER, "initial-state"),
        ("path type", "a cylindrical spiral (helix)", PAPER, "path-projection"),
        ("helix centre, radius, turning direction",
         f"({table.path_center_x:g}, {table.path_center_y:g}) m, {table.path_radius:g} m, "
         + ("clockwise" if table.path_direction < 0 else "counter-clockwise"), PROJECT, "path-projection"),
        ("helix first depth, slope", f"{table.path_start_depth:g} m, dz_p/ds = {table.path_slope:g}", PROJECT,
         "path-projection"),
        ("path point followed", "the orthogonal projection of the vehicle", PROJECT, "path-projection"),
        ("q_p (the path pitch's rate)", "0 (the paper's analysis takes the path angles as slowly varying)", PROJECT,
         "path-projection"),
        ("SP law and gains", f"[11]-[45], lambda = {table.lambda_q:g}, k1 = {table.k1:g}, k2 = {table.k2:g}, "
         f"k3 = k4 = {table.k3:g}, k7 = {table.k7:g}, k9 = {table.k9:g}", PAPER, "gains-and-region-of-validity"),
        ("backstepping law and gains", "derived by the project; gains by the bandwidth criterion above", PROJECT,
         "backstepping-baseline"),
        ("disturbances: slow sinusoid, bias, damping error",
         f"{table.sinusoid_amplitude:g} N m at {table.sinusoid_frequency:g} rad/s, {table.bias:g} N m, "
         f"{100 * table.damping_error_fraction:g} % of d55 q (d66 r)", PAPER, "disturbances"),
        ("noise amplitude", f"{table.noise_amplitude:g} N m", PAPER, "noise"),
        ("noise distribution", "uniform on [-1, 1) times the amplitude (zero mean); a Gaussian of the same variance "
         "in the noise study. The paper writes `1 x rand(1)` and calls it zero-mean noise of amplitude 1: MATLAB's "
         "`rand(1)` is uniform on [0, 1], not zero-mean (mean 0.5 N m, which would add to the 1 N m bias); the project "
         "follows the words (zero-mean, amplitude 1), not the code", PROJECT, "noise"),
        ("noise hold, seed", f"held {noise['slot']:g} s in slots of absolute time, seed {noise['seed']}: the same "
         "realization for both controllers whatever the step", PROJECT, "noise"),
        ("bounds of the analysis", "\\|e_v\\| < 20 m, \\|e_h\\| < 30 m, \\|v\\|, \\|w\\| < 0.2 m/s, "
         f"\\|cos theta\\| > {table.min_cos_theta:g}", PAPER, "gains-and-region-of-validity"),
        ("region enforced", f"only \\|cos theta\\| > {table.min_cos_theta:g}: a step outside is refused "
         "(`left_region`)", PROJECT, "gains-and-region-of-validity"),
        ("duration", f"{stop_time:g} s (the paper's figures span 600 s)", PAPER, "integration"),
        ("solver, steps, coupling", f"RK4 of at most {table.integration_step:g} s in the plant, communication step "
         f"h = {step_size:g} s, `default` coupling (a delay-free sampled controller)", PROJECT, "integration"),
        ("actuators", "unbounded torques; the limits only in the actuator section", PAPER, "actuator-limits"),
        ("metrics: transient, band", f"steady state after {transient:g} s, settling to a {SETTLING_BAND:g} m band",
         PROJECT, None),
    ]
    lines = [
        "## Scenario",
        "",
        f"Systems `auv_sp` (AuvPlant + SpController) and `auv_backstepping` (AuvPlant + BacksteppingController), "
        f"parameter set `{PARAMETER_SET}`, run by the master's Python API with the Python FMUs (what `orchestrate run "
        "build/ssp/<system>.ssp --parameter-set paper` does); the studies are `orchestrate sweep`s of their study "
        "files on the native twins. Every parameter of the scenario, and whose it is ([docs/model.md](model.md#choices) "
        "has the reasons):",
        "",
        "| parameter | value | source | in docs/model.md |",
        "|---|---|---|---|",
    ]
    for name, value, source, anchor in rows:
        lines.append(f"| {name} | {value} | {source} | " + (f"[{anchor.replace('-', ' ')}](model.md#{anchor})"
                                                          if anchor else "") + " |")
    lines += [
        "",
        "The noise is a function of the seed and the slot index only, so both controllers meet the same realization "
        "(d_q, d_r differ between the runs only by the damping error, which depends on each run's velocities).",
        "",
    ]
    return lines


def noise_section(measured, figure):
    study, noise = measured["noise_study"], measured["noise"]
    spec = noise["distribution"]
    holds = study["tau_q"][spec]["holds"]
    finest = holds[0]

    def at(torque, distribution, hold):
        series = study[torque][distribution]
        if hold not in series["holds"]:
            return "(not in the study)"
        k = series["holds"].index(hold)
        return f"{series['median'][k]:.2f} ({series['min'][k]:.2f} .. {series['max'][k]:.2f})"

    def median_at(torque, hold):
        series = study[torque][spec]
        return series["median"][series["holds"].index(hold)] if hold in series["holds"] else None
    rougher_fast = all((median_at(t, finest) or 0) > 1 for t in ("tau_q", "tau_r"))
    smoother_slow = all(study["no_noise"][t] < 1 and study[t][spec]["flip"] is not None for t in ("tau_q", "tau_r"))

    def flip(torque, distribution):
        value = study[torque][distribution]["flip"]
        return "nowhere on the grid" if value is None else f"at a hold of {value:.2g} s"
    distributions = list(study["tau_q"])
    lines = [
        "## The noise the smoothness verdict depends on",
        "",
        "The paper gives the noise only as \"zero-mean random noise with amplitude of 1\" (`rand(1)`); the "
        f"project reads it as {noise['label']} ([docs/model.md](model.md#noise)). "
        "`ssp/studies/noise_hold.toml` sweeps the hold time from every "
        f"communication step ({finest:g} s) to {holds[-1]:g} s over seeds {study['seeds']} and the "
        f"distributions ({', '.join(distributions)}, the same variance), on both controllers "
        f"({', '.join(f'{n} runs of {label}' for label, n in study['runs'].items())}; not finished: "
        f"{', '.join(f'{n} of {label}' for label, n in study['not_ok'].items())}; not converged: "
        f"{', '.join(f'{n} of {label}' for label, n in study['not_converged'].items())}). "
        "Each pair of runs with the same hold, distribution and seed meets the same noise; the figure "
        "shows the SP / backstepping ratio of each torque's total variation, the median over the seeds "
        "and their range.",
        "",
        f"With the {spec} noise held for one communication step ({finest:g} s) the SP controller's tau_q "
        f"varies {at('tau_q', spec, finest)} times as much as the backstepping controller's (median, range "
        f"over the seeds), tau_r {at('tau_r', spec, finest)} times; held {noise['slot']:g} s (the default) "
        f"{at('tau_q', spec, noise['slot'])} and {at('tau_r', spec, noise['slot'])}. The median ratio "
        f"reaches 1 {flip('tau_q', spec)} for tau_q and {flip('tau_r', spec)} for tau_r"
        + "".join(f" ({distribution} noise: {flip('tau_q', distribution)} and {flip('tau_r', distribution)})"
                  for distribution in distributions if distribution != spec)
        + f"; without noise it is {study['no_noise']['tau_q']:.2f} and {study['no_noise']['tau_r']:.2f}."
        + (" So the paper's \"smoother\" holds for a noise held at least that long (or none), and the "
           "opposite holds for a faster noise" + (", the project's reading of `rand(1)` included."
                                                  if all(study[t][spec]["flip"] > noise["slot"] for t in ("tau_q", "tau_r"))
                                                  else ".")
           if rougher_fast and smoother_slow else ""),
        "",
        f"![SP / backstepping total variation against the noise's hold time]({figure})",
        "",
        "| hold [s] | " + " | ".join(f"{t} {d}" for t in ("tau_q", "tau_r") for d in distributions) + " |",
        "|---:|" + "---:|" * (2 * len(distributions)),
    ]
    for hold in holds:
        lines.append(f"| {hold:g} | " + " | ".join(at(t, d, hold) if hold in study[t][d]["holds"] else ""
                                                   for t in ("tau_q", "tau_r") for d in distributions) + " |")
    return lines + [""]


def region_section(measured, runs, figure):
    sp = runs["auv_sp"]
    steep, relaxed = sp["steep"][1], sp["steep_relaxed"][1]
    k1 = STEEP_RUNS["steep"]["controller.k1"]
    grid = measured["k1_k2"]
    settled = (relaxed.get("metrics") or {}).get("settling_time")
    return [
        "## Left the law's region, or diverged",
        "",
        "A run's status (`orchestrate/outcomes.py`, in `orchestrate run`'s summary and results.json and in "
        "a sweep's rows) is `ok`, `left_region` (a controller refused a pitch outside its law's region "
        "|cos theta| > `min_cos_theta`, a parameter of both controllers, 0.5 by default: "
        "[docs/model.md](model.md#gains-and-region-of-validity)), "
        "`diverged` (a value the models or the master refuse for another reason: the plant's kinematic "
        "singularity, a pitch past pi/2, NaN) or `failed` (it could not start).",
        "",
        f"The k1 x k2 map of the SP controller (`ssp/studies/k1_k2_grid.toml`, {grid['runs']} runs): "
        + ", ".join(f"{count} {status}" for status, count in sorted(grid["outcomes"].items()))
        + f" ({grid['converged']} of the ok runs converged, within the band after the transient); the runs "
        "that left the region did so at (k1, t) = "
        + ", ".join(f"({k:g} rad/m, {t:g} s)" for k, t in grid["left_region"][:8])
        + (" ..." if len(grid["left_region"]) > 8 else "") + ".",
        "",
        figure_line("k1 x k2: settling time, and how each run that did not finish ended", figure),
        "",
        f"At k1 = {k1:g} rad/m (twice the paper's) the run {how_it_ended(steep)}; with the bound relaxed to "
        f"min_cos_theta = {RELAXED_BOUND:g} (the plant's singularity bound) it {how_it_ended(relaxed)}, "
        + (f"settles to the band at {settled:.2f} s" if settled is not None else "does not settle")
        + f", the largest |theta| on the way {relaxed['max_abs_theta']:.3f} rad."
        + (" So that cell is a law used outside the region its derivation assumes, not a numerical divergence."
           if steep["status"] == "left_region" and relaxed["status"] == "ok" else ""),
        "",
    ]


def actuator_section(measured, runs, figure, rate_maps):
    limits = defaults(ACTUATORS)
    lines = [
        "## A vehicle with actuator limits",
        "",
        f"The paper's torques are unbounded: both controllers start with some "
        + " and ".join(f"{abs(runs[s]['paper'][0]['tau_q'][0]):.0f} N m ({CONTROLLERS[s][0]})" for s in CONTROLLERS)
        + f" of pitch torque. The `saturated` set limits each torque to {limits.max_pitch_torque:g} N m and its rate "
        f"to {limits.max_pitch_torque_rate:g} N m/s, what fins could give a vehicle of this size: a REMUS 100's fin "
        "moment at 20 degrees and 1 m/s scaled to 185 kg, and a full fin reversal in the fin servo's time "
        "constant (`ACTUATORS` in `fmu_src/auv_core/parameters.py` gives the sources). The paper's controllers do "
        "not know the limits (neither law has an anti-windup). The third controller, SP with anti-windup "
        "([docs/model.md](model.md#saturation-aware-sp-controller)), is the SP law with its command saturated "
        "at the same limits and its ESO fed the torque its model of the actuators applies; it is not the paper's "
        "(nor is the backstepping one below). "
        "The time at the limit is the applied "
        f"torque's at +/- {limits.max_pitch_torque:g} N m (for the unlimited run: at or beyond it); the largest "
        "command is the controller's, which the limits do not reach back to.",
        "",
        "| controller | actuators | how the run ended | settling time | max \\|e_v\\|, \\|e_h\\| after the transient "
        "| time at the limit tau_q, tau_r | largest \\|command\\| tau_q, tau_r [N m] |",
        "|---|---|---|---:|---:|---:|---:|",
    ]
    for system, (label, _) in (CONTROLLERS | ACTUATOR_CONTROLLERS).items():
        for case, case_label in ACTUATOR_CASES:
            summary = runs[system][case][1]
            metrics = summary.get("metrics")
            actuators = summary.get("actuators", {})
            lines.append(
                f"| {label} | {case_label} | {cell(how_it_ended(summary))} | "
                + (format_metric(metrics["settling_time"], ".1f") + " s" if metrics and metrics["settling_time"] is not None
                   else "not settled" if metrics else "")
                + " | " + (f"{metrics['max_e_v']:.3g} m, {metrics['max_e_h']:.3g} m" if metrics else "")
                + " | " + ", ".join(f"{actuators[a]['saturation_time']:.1f} s ({100 * actuators[a]['saturation_share']:.0f} %)"
                                    for a in "qr" if a in actuators)
                + " | " + ", ".join(f"{actuators[a]['max_command']:.4g}" for a in "qr" if a in actuators) + " |")
    def windup(system):
        summary = runs[system]["saturated"][1]
        metrics, actuators = summary.get("metrics"), summary["actuators"]
        settled = metrics is not None and metrics["settling_time"] is not None
        return (f"{CONTROLLERS[system][0]}'s commands reach " + " and ".join(
            f"{actuators[a]['command_to_limit']:.0f} x the limit (tau_{a})" for a in "qr")
            + (", and it settles" if settled else f", and {how_it_ended(summary)} without settling"))
    lines += [
        "",
        "With both limits (the `saturated` set) the commanded torque, the law's integral part included, runs "
        "away from the torque the fins apply (windup): " + "; ".join(windup(s) for s in CONTROLLERS) + ". "
        + " ".join(anti_windup_sentence(runs[s]["saturated"][1], label, limits)
                   for s, (label, _) in ACTUATOR_CONTROLLERS.items() if s != BACKSTEPPING_ANTI_WINDUP),
        "",
        f"![commanded and applied torques with the saturated set]({figure})",
        "",
        "Whether the scheme carries over to the backstepping baseline: command limiting does; the ESO fed the applied "
        "torque does not as such, since the baseline's integral estimates are driven by its rate errors "
        "(d_q_estimate' = m55 w_q^2 z_q), not by the torque: no observer of the torque is there to feed. Its "
        "equivalent is back-calculation, d_q_estimate' = m55 w_q^2 z_q + (tau_q,law - tau_q,applied) / T_t, with a "
        "tracking time T_t that the baseline's structure does not fix; T_t = 1 / w_q, "
        f"{1 / defaults(BACKSTEPPING_GAINS).pitch_integral_frequency:.3g} s, is the SP scheme's lambda_q m55 under "
        "the bandwidth criterion. "
        + (backstepping_anti_windup_sentence(runs) if BACKSTEPPING_ANTI_WINDUP in runs else
           "That variant is not built as a controller FMU here, so no saturated run of it is reported."),
        "",
    ]
    rate_text = []
    for label, found in measured["rate_study"].items():
        both = found["both"]
        rate_text.append(
            f"{label} converges where both rates are at least {both:g} N m/s" if both is not None else
            f"{label} converges nowhere on the grid")
        rate_text[-1] += (f" (with the fastest pitch rate, {found['fastest_pitch']:g} N m/s, from a yaw rate of "
                          + (f"{found['yaw_at_fastest_pitch']:g} N m/s" if found["yaw_at_fastest_pitch"] is not None
                             else "none on the grid")
                          + f"; with the fastest yaw rate, {found['fastest_yaw']:g} N m/s, from a pitch rate of "
                          + (f"{found['pitch_at_fastest_yaw']:g} N m/s" if found["pitch_at_fastest_yaw"] is not None
                             else "none on the grid")
                          + "; outcomes: " + ", ".join(f"{n} {o}" for o, n in sorted(found["outcomes"].items())) + ")")
    lines += [
        f"Where it starts to work (`ssp/studies/actuator_rates.toml`: the `saturated` set's "
        f"{limits.max_pitch_torque:g} N m, the pitch and yaw rate limits over a grid): " + "; ".join(rate_text) + ".",
        "",
    ]
    for system, path in rate_maps.items():
        lines += [figure_line(f"{CONTROLLERS[system][0]}: settling time over the rate limits", path), ""]
    return lines


def backstepping_anti_windup_sentence(runs):
    summary = runs[BACKSTEPPING_ANTI_WINDUP]["saturated"][1]
    return ("So built, as `BacksteppingAntiWindupController` "
            "([docs/model.md](model.md#saturation-aware-backstepping-controller)), with T_t = 1 / w_q: "
            + anti_windup_sentence(summary, ACTUATOR_CONTROLLERS[BACKSTEPPING_ANTI_WINDUP][0], defaults(ACTUATORS)))


def anti_windup_sentence(summary, label, limits):
    """What the saturation-aware controller does with the `saturated` set."""
    metrics, actuators = summary.get("metrics"), summary["actuators"]
    if metrics is None or metrics["settling_time"] is None:
        return f"{label} does not settle either ({how_it_ended(summary)})."
    return (f"{label} never commands more than the {limits.max_pitch_torque:g} N m the fins give (largest command "
            + ", ".join(f"{actuators[a]['max_command']:.3g} N m (tau_{a})" for a in "qr")
            + f"), settles to the {SETTLING_BAND:g} m band at {metrics['settling_time']:.1f} s and stays within "
            f"{max(metrics['max_e_v'], metrics['max_e_h']):.3g} m after the transient, with the torques at the limit "
            + " and ".join(f"{actuators[a]['saturation_time']:.1f} s (tau_{a})" for a in "qr") + " of the run.")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--stop-time", type=float, default=600.0)
    parser.add_argument("--step-size", type=float, default=0.01)
    parser.add_argument("--transient", type=float, default=TRANSIENT,
                        help=f"start of the steady-state metrics, s (default {TRANSIENT:g})")
    parser.add_argument("--output", default=str(REPOSITORY / "docs"), metavar="DIR")
    parser.add_argument("--fmu-dir", metavar="DIR", help="the FMUs (default build/fmu, built if missing)")
    parser.add_argument("--workers", type=int, metavar="N", help="sweep processes (default: one per core)")
    for key, name in (("noise", "noise_hold"), ("rates", "actuator_rates"), ("k1_k2", "k1_k2_grid"),
                      ("robustness", "robustness")):
        parser.add_argument(f"--{key.replace('_', '-')}-study", dest=key, metavar="STUDY",
                            default=str(STUDIES / f"{name}.toml"), help=f"default ssp/studies/{name}.toml")
    arguments = parser.parse_args(argv)
    study_files = {key: Path(getattr(arguments, key)) for key in ("noise", "rates", "k1_k2", "robustness")}
    for path in run_report(arguments.stop_time, arguments.step_size, arguments.transient, arguments.output,
                           arguments.fmu_dir, arguments.workers, study_files,
                           log=lambda text: print(text, flush=True)):
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
