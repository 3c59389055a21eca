"""The claims of the paper's section 5 (Lei, Li & Pang 2021), each checked on measured numbers:
the metric that tests it, the value for each controller and the verdict (holds / holds only
... / does not hold). benchmarks/reproduce_paper.py measures, this module judges.

``run_measurements`` takes the numbers of one run (an AuvRun); ``paper_claims`` turns the
measurements of both controllers, and of the noise study, into the table's rows. The rules
are stated with each claim, and their thresholds are the constants below. The claims are
about the proposed (SP) controller: its column decides the verdict, the backstepping column
is the comparison the paper draws, except where a claim compares the two.
"""

from dataclasses import asdict, dataclass

import numpy as np

from auv_core.guidance import horizontal_plane_speeds, vertical_plane_speeds
from auv_core.sp_controller import pitch_error_target, yaw_error_target

from .metrics import (SETTLING_BAND, TRANSIENT, metric_columns, path_following_metrics, response_time,
                      rms)

#: A velocity "in a small neighbourhood of the origin" after the transient: m/s or rad/s.
VELOCITY_BAND = 0.01
#: An angle error "in a small neighbourhood of the origin" after the transient: rad (0.57 deg).
ANGLE_BAND = 0.01
#: "Accurately estimated": the estimate's RMS error within this share of the disturbance's RMS.
ESTIMATE_SHARE = 0.05
#: "Close" control performance: settling times within this share of each other.
CLOSE_SHARE = 0.10
#: The bounds section 5 takes for its analysis (|cos theta| > 0.5 is the law's region).
SECTION_5_BOUNDS = {"e_v": 20.0, "e_h": 30.0, "v": 0.2, "w": 0.2}
MIN_COS_THETA = 0.5

ERRORS = ("e_v", "e_h")
ANGLE_ERRORS = ("theta_e", "psi_e")
VELOCITIES = ("v", "w", "q", "r")
VELOCITY_UNITS = {"v": "m/s", "w": "m/s", "q": "rad/s", "r": "rad/s"}


@dataclass
class Claim:
    """One row of the claims table."""
    source: str        # where in the paper: "Fig. 5", "Sec. 5 text"
    quote: str
    metric: str
    values: dict       # {controller label: the measured value, as text}
    verdict: str

    def record(self):
        return asdict(self)


# ------------------------------------------------------------------ measuring one run
def angle_helpers(run):
    """alpha and the sideslip beta_h (rad) of every sample, by the guidance's own functions
    (docs/model.md#path-following-errors)."""
    def helpers(u, v, w, theta):
        U_v, alpha, _, _ = vertical_plane_speeds(u, w, theta, 0.0)
        return alpha, horizontal_plane_speeds(U_v, v, theta, alpha)[1]
    alpha, beta_h = np.vectorize(helpers)(run["u"], run["v"], run["w"], run["theta"])
    return np.asarray(alpha, float), np.asarray(beta_h, float)


def run_measurements(run, guidance_gains, transient=TRANSIENT, band=SETTLING_BAND):
    """The numbers the claims are checked on, of one AuvRun that reached past ``transient``;
    ``guidance_gains``: (k1, k2) of its controller's targets theta_e* = k1 e_v + alpha and
    psi_e* = -k2 e_h - beta_h. JSON-able."""
    time = run.time
    steady = time >= transient
    alpha, beta_h = angle_helpers(run)
    k1, k2 = guidance_gains
    series = {name: np.asarray(run[name], float) for name in (*ERRORS, *ANGLE_ERRORS, *VELOCITIES)}
    series["beta_h"] = beta_h
    # the angle errors' distance to the targets the slow loop gives them
    # (docs/model.md#three-time-scale-law)
    to_target = {"theta_e_to_target": series["theta_e"] - pitch_error_target(k1, series["e_v"], alpha),
                 "psi_e_to_target": series["psi_e"] - yaw_error_target(k2, series["e_h"], beta_h)}
    theta = np.asarray(run["theta"], float)
    metrics = path_following_metrics(time, metric_columns(run), transient, band)
    return {
        "metrics": metrics,
        "steady": {name: {"mean": float(np.mean(values[steady])), "max_abs": float(np.max(np.abs(values[steady]))),
                          "std": float(np.std(values[steady]))} for name, values in series.items()},
        "response_time": {name: response_time(time, values, transient)
                          for name, values in {**series, **to_target}.items() if name != "beta_h"},
        "extremes": {**{name: float(np.max(np.abs(run[name]))) for name in SECTION_5_BOUNDS},
                     "min_abs_cos_theta": float(np.min(np.abs(np.cos(theta))))},
        "disturbance_rms": {axis: rms(time[steady], np.asarray(run[f"d_{axis}"], float)[steady]) for axis in "qr"},
    }


# ------------------------------------------------------------------ formatting
def mm(value):
    return f"{1e3 * value:.3g} mm"


def mrad(value):
    return f"{1e3 * value:.3g} mrad"


def seconds(value):
    return "not settled" if value is None else f"{value:.1f} s"


def pair(first, second, unit=""):
    return f"{first:.4g} / {second:.4g}{unit}"


# ------------------------------------------------------------------ the claims
def paper_claims(measured):
    """The table's rows. ``measured``: {"controllers": {label: {"paper", "no_noise",
    "perturbed": run_measurements}}, the proposed controller first, "noise": {"rms", "label"},
    "noise_study": {torque: ratio_summary}, "turn_rate": u / R, "transient", "band"}."""
    labels = list(measured["controllers"])
    return [rule(measured, labels) for rule in CLAIM_RULES]


def values_of(measured, labels, text):
    return {label: text(measured["controllers"][label]) for label in labels}


def follows_the_path(measured, labels):
    """Claim 1 rests on the robustness study: the paper's run, the draws of independent
    coefficient errors and the one-at-a-time cases (``measured["robustness"]``)."""
    band, transient = measured["band"], measured["transient"]
    robustness = measured["robustness"]

    def largest(m):
        return max(m["metrics"]["max_e_v"], m["metrics"]["max_e_h"])

    def shown(label):
        m, draws = measured["controllers"][label], robustness["draws"][label]
        return (f"paper {mm(m['paper']['metrics']['max_e_v'])}, {mm(m['paper']['metrics']['max_e_h'])}; "
                f"+/-20 % draws: median {mm(draws['median'])}, largest {mm(draws['max'])} "
                f"({draws['in_band']} of {draws['runs']} in the band); "
                + "; ".join(f"{case} {'not finished' if errors[label] is None else mm(errors[label])}"
                            for case, errors in robustness["cases"].items()))
    sp = labels[0]
    draws = robustness["draws"][sp]
    failing = [(case, errors[sp]) for case, errors in robustness["cases"].items()
               if errors[sp] is None or errors[sp] > band]
    if largest(measured["controllers"][sp]["paper"]) > band:
        verdict = "does not hold"
    elif draws["in_band"] == draws["runs"] and not failing:
        verdict = "holds"
    else:
        verdict = (f"holds with the controller's model exact and in {draws['in_band']} of {draws['runs']} draws of "
                   "independent +/-20 % coefficient errors"
                   + ("" if not failing else "; not with " + ", ".join(
                       f"{case} ({'not finished' if error is None else mm(error)})" for case, error in failing))
                   + ": the ESO rejects only what enters the pitch and yaw equations")
    return Claim("Fig. 5", "the underactuated AUV is capable of following the reference path even though "
                 "perturbed by internal and external disturbances",
                 f"largest |e_v|, |e_h| after {transient:g} s, within the {band:g} m band? The paper's scenario; "
                 "over draws of independent +/-20 % errors of the plant's 13 hydrodynamic coefficients "
                 "(`ssp/studies/robustness.toml`); and one coefficient group at a time",
                 {label: shown(label) for label in labels}, verdict)


def errors_converge(measured, labels):
    band, transient = measured["band"], measured["transient"]
    sp = measured["controllers"][labels[0]]["paper"]
    steady = sp["steady"]
    cross_track = all(steady[name]["max_abs"] <= band for name in ERRORS)
    pitch = steady["theta_e"]["max_abs"] <= ANGLE_BAND
    yaw_at_origin = steady["psi_e"]["max_abs"] <= ANGLE_BAND
    yaw_at_sideslip = abs(steady["psi_e"]["mean"] + steady["beta_h"]["mean"]) <= ANGLE_BAND / 10 \
        and steady["psi_e"]["std"] <= ANGLE_BAND
    if cross_track and pitch and yaw_at_origin:
        verdict = "holds"
    elif cross_track and pitch and yaw_at_sideslip:
        verdict = (f"holds only with psi_e's neighbourhood centred on the sideslip -beta_h "
                   f"({mrad(-steady['beta_h']['mean'])}), the law's own target psi_e* = -k2 e_h - beta_h")
    else:
        verdict = "does not hold"
    return Claim("Fig. 6(a)", "the tracking errors [...] converge to a small neighborhood of the origin",
                 f"after {transient:g} s: largest |e_v|, |e_h| (band {band:g} m) and |theta_e| "
                 f"(band {ANGLE_BAND:g} rad); mean of psi_e, and of -beta_h",
                 values_of(measured, labels, lambda m: (
                     f"{mm(m['paper']['steady']['e_v']['max_abs'])}, {mm(m['paper']['steady']['e_h']['max_abs'])}; "
                     f"{mrad(m['paper']['steady']['theta_e']['max_abs'])}; psi_e "
                     f"{mrad(m['paper']['steady']['psi_e']['mean'])} (-beta_h {mrad(-m['paper']['steady']['beta_h']['mean'])})")),
                 verdict)


def velocities_converge(measured, labels):
    transient = measured["transient"]
    steady = measured["controllers"][labels[0]]["paper"]["steady"]
    near_origin = [name for name in VELOCITIES if steady[name]["max_abs"] <= VELOCITY_BAND]
    constant = [name for name in VELOCITIES if name not in near_origin and steady[name]["std"] <= VELOCITY_BAND / 10]
    if len(near_origin) == len(VELOCITIES):
        verdict = "holds"
    elif len(near_origin) + len(constant) == len(VELOCITIES) and near_origin:
        verdict = (f"holds only for {' and '.join(near_origin)}: {' and '.join(constant)} settle at the helix's "
                   f"steady turn (" + ", ".join(f"{name} = {steady[name]['mean']:.3g} {VELOCITY_UNITS[name]}"
                                                for name in constant) +
                   f"; u / R = {measured['turn_rate']:.3g} rad/s), not at 0")
    else:
        verdict = "does not hold"
    return Claim("Fig. 6(b)", "sway and heave velocities, pitch and yaw rates converge to a small "
                 "neighborhood of the origin",
                 f"after {transient:g} s: largest |w| [m/s], |q| [rad/s] (band {VELOCITY_BAND:g}); "
                 "mean (spread) of v [m/s], r [rad/s]",
                 values_of(measured, labels, lambda m: (
                     f"{m['paper']['steady']['w']['max_abs']:.2g}, {m['paper']['steady']['q']['max_abs']:.2g}; "
                     f"v {m['paper']['steady']['v']['mean']:.3g} ({m['paper']['steady']['v']['std']:.1g}), "
                     f"r {m['paper']['steady']['r']['mean']:.3g} ({m['paper']['steady']['r']['std']:.1g})")),
                 verdict)


RESPONSE = ("response time: from then on within 1/e of its largest distance to its final value "
            "(the time constant of a first-order decay)")


def slowest(response, names):
    """The latest response time of ``names``; None (never) if one has none."""
    times = [response[name] for name in names]
    return None if None in times else max(times)


def fastest(response, names):
    """The earliest response time of ``names``; None if none has one."""
    return min((response[name] for name in names if response[name] is not None), default=None)


def before(first, second):
    """Whether a response at ``first`` comes before one at ``second`` (None: never)."""
    return first is not None and (second is None or first < second)


def velocities_faster(measured, labels):
    def times(m):
        response = m["paper"]["response_time"]
        return slowest(response, VELOCITIES), fastest(response, (*ERRORS, *ANGLE_ERRORS))
    fast, slow = times(measured["controllers"][labels[0]])
    verdict = "holds" if before(fast, slow) else "does not hold"
    return Claim("Fig. 6", "during the transient, the response speed of the translational and angular "
                 "velocities is faster than that of the tracking errors",
                 f"{RESPONSE}: the slowest of v, w, q, r against the fastest of e_v, e_h, theta_e, psi_e",
                 values_of(measured, labels, lambda m: "velocities {}, errors {}".format(*map(seconds, times(m)))),
                 verdict)


def angles_faster(measured, labels):
    pairs = (("theta_e", "e_v"), ("psi_e", "e_h"))
    response = measured["controllers"][labels[0]]["paper"]["response_time"]
    themselves = all(before(response[angle], response[error]) for angle, error in pairs)
    to_target = all(before(response[f"{angle}_to_target"], response[error]) for angle, error in pairs)
    verdict = ("holds" if themselves else
               "does not hold as the paper states it: the angle errors themselves decay with the cross-track errors "
               "they follow; what is faster is their distance to their targets k1 e_v + alpha, -k2 e_h - beta_h"
               if to_target else "does not hold")

    def text(m):
        r = m["paper"]["response_time"]
        return (f"theta_e {seconds(r['theta_e'])} vs e_v {seconds(r['e_v'])}; psi_e {seconds(r['psi_e'])} vs "
                f"e_h {seconds(r['e_h'])}; to target {seconds(r['theta_e_to_target'])}, {seconds(r['psi_e_to_target'])}")
    return Claim("Fig. 6", "the response speed of the path angle tracking errors are faster than that of the "
                 "cross-track errors",
                 f"{RESPONSE}: theta_e against e_v, psi_e against e_h; and the angle errors' distance to "
                 "their targets theta_e - theta_e*, psi_e - psi_e*",
                 values_of(measured, labels, text), verdict)


def disturbances_estimated(measured, labels):
    transient, noise = measured["transient"], measured["noise"]
    sp = measured["controllers"][labels[0]]

    def share(m):
        return m["metrics"]["rms_disturbance_estimate_error_q"] / m["disturbance_rms"]["q"]
    quiet = max(sp["no_noise"]["metrics"][f"rms_disturbance_estimate_error_{a}"] / sp["no_noise"]["disturbance_rms"][a]
                for a in "qr")
    noisy = max(sp["paper"]["metrics"][f"rms_disturbance_estimate_error_{a}"] for a in "qr")
    if quiet <= ESTIMATE_SHARE and noisy <= noise["rms"]:
        # an estimate of the slow part alone, blind to the noise, errs by the noise: its RMS
        verdict = (f"holds for the disturbance's slow part ({100 * quiet:.2g} % without the noise); with the noise the "
                   f"error, {noisy:.3g} N m, is {100 * (1 - noisy / noise['rms']):.2g} % below the {noise['rms']:.3g} "
                   "N m of an estimate that ignores the noise entirely: the noise itself is hardly estimated")
    elif quiet <= ESTIMATE_SHARE:
        verdict = ("holds only for the disturbance's slow part: with the noise the error exceeds the noise's own "
                   f"RMS ({noise['rms']:.3g} N m)")
    else:
        verdict = "does not hold"

    def text(m):
        return (f"no noise {m['no_noise']['metrics']['rms_disturbance_estimate_error_q']:.3g} N m "
                f"({100 * share(m['no_noise']):.2g} % of d_q's {m['no_noise']['disturbance_rms']['q']:.3g}); "
                f"noise {m['paper']['metrics']['rms_disturbance_estimate_error_q']:.3g} N m")
    return Claim("Fig. 8", "the unknown disturbances [...] can be accurately estimated by the developed ESO",
                 f"RMS of estimate - d_q after {transient:g} s: without the noise, as a share of d_q's RMS "
                 f"(accurate: within {100 * ESTIMATE_SHARE:g} %); with the noise ({noise['label']}), against the "
                 f"noise's own RMS {noise['rms']:.3g} N m, which no estimate can predict. Both axes are judged; "
                 "q is shown (r is in the metrics below)",
                 values_of(measured, labels, text), verdict)


def performance_close(measured, labels):
    times = [measured["controllers"][label]["paper"]["metrics"]["settling_time"] for label in labels]
    close = None not in times and abs(times[0] - times[1]) <= CLOSE_SHARE * max(times)
    return Claim("Figs. 5-7", "the control performance of the singular perturbation controller is close to "
                 "that of the backstepping controller",
                 f"settling time of e_v and e_h to the {measured['band']:g} m band (close: within "
                 f"{100 * CLOSE_SHARE:g} %); RMS e_v, e_h after {measured['transient']:g} s",
                 values_of(measured, labels, lambda m: (
                     f"{seconds(m['paper']['metrics']['settling_time'])}; {mm(m['paper']['metrics']['rms_e_v'])}, "
                     f"{mm(m['paper']['metrics']['rms_e_h'])}")),
                 "holds" if close else "does not hold")


def inputs_smoother(measured, labels):
    noise, study = measured["noise"], measured["noise_study"]
    torques = ("tau_q", "tau_r")

    def ratio(case):
        sp, backstepping = (measured["controllers"][label][case]["metrics"] for label in labels)
        return {t: sp[f"total_variation_{t}"] / backstepping[f"total_variation_{t}"] for t in torques}
    with_noise, without = ratio("paper"), ratio("no_noise")
    flips = {t: study[t][noise["distribution"]]["flip"] for t in torques}
    if all(with_noise[t] < 1 for t in torques):
        verdict = "holds"
    elif all(without[t] < 1 for t in torques) and None not in flips.values():
        verdict = ("holds only when the noise is held for at least " +
                   " and ".join(f"{flips[t]:.2g} s ({t})" for t in torques) +
                   f" or is absent: held {noise['slot']:g} s, the SP torques vary " +
                   " and ".join(f"{with_noise[t]:.2g} x" for t in torques) + " as much")
    elif all(without[t] < 1 for t in torques):
        verdict = "holds only without the noise"
    else:
        verdict = "does not hold"
    return Claim("Fig. 7", "the control inputs of the singular perturbation controller is smoother than that "
                 "of the backstepping controller",
                 f"total variation of tau_q, tau_r over the run [N m]: with the noise ({noise['label']}), and "
                 "without; the hold time where the SP / backstepping ratio crosses 1 (noise study below)",
                 values_of(measured, labels, lambda m: (
                     "noise " + pair(m["paper"]["metrics"]["total_variation_tau_q"],
                                     m["paper"]["metrics"]["total_variation_tau_r"]) +
                     "; none " + pair(m["no_noise"]["metrics"]["total_variation_tau_q"],
                                      m["no_noise"]["metrics"]["total_variation_tau_r"]))),
                 verdict)


def within_bounds(measured, labels):
    def outside(m):
        extremes = m["paper"]["extremes"]
        found = [f"|{name}| = {extremes[name]:.3g}" for name, bound in SECTION_5_BOUNDS.items()
                 if not extremes[name] < bound]
        if not extremes["min_abs_cos_theta"] > MIN_COS_THETA:
            found.append(f"|cos theta| = {extremes['min_abs_cos_theta']:.3g}")
        return found
    sp_outside = outside(measured["controllers"][labels[0]])
    others = {label: outside(measured["controllers"][label]) for label in labels[1:]}
    verdict = "does not hold: " + ", ".join(sp_outside) if sp_outside else "holds"
    if not sp_outside and any(others.values()):
        verdict += " (" + "; ".join(f"{label} leaves them: {', '.join(found)}"
                                    for label, found in others.items() if found) + ")"
    return Claim("Sec. 5 text", "the bounds [...] are taken as |e_v| < 20 m, |e_h| < 30 m, |v| < 0.2 m/s, "
                 "|w| < 0.2 m/s, |cos(theta)| > 0.5",
                 "over the whole run: largest |e_v|, |e_h| [m], |v|, |w| [m/s]; smallest |cos theta|",
                 values_of(measured, labels, lambda m: (
                     ", ".join(f"{m['paper']['extremes'][name]:.3g}" for name in SECTION_5_BOUNDS) +
                     f"; {m['paper']['extremes']['min_abs_cos_theta']:.3g}")),
                 verdict)


CLAIM_RULES = (follows_the_path, errors_converge, velocities_converge, velocities_faster, angles_faster,
               disturbances_estimated, performance_close, inputs_smoother, within_bounds)
