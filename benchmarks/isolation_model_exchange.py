"""What isolating Model Exchange components costs (orchestrate.master.isolation: each call the
integrator makes of an isolated FMU goes to its worker process), beside the same runs in
process, side by side in one run: the native AUV loop as one ODE (auv_sp_native_me, plant and
controller both integrated), the plant integrated beside the controller stepped
(auv_sp_native_me_plant), and, with the Reference FMUs corpus, VanDerPol (FMI 2.0) and
BouncingBall (FMI 3.0, state events) alone.

    python benchmarks/isolation_model_exchange.py [--write docs/performance.md] [--rounds N] [--stop S]

Figures are the run's wall time (orchestrate.run's wall_time: instantiating, initializing,
integrating; rows kept in memory), medians of the rounds, each round running every
configuration once, in turn; and the model evaluations CVODE asked for (right-hand sides
and event-indicator evaluations, counted by wrapping the master's callbacks), which the
isolated run's extra time is divided by. With --write the report becomes the section
isolation_model_exchange.py of that page.
"""

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import orchestrate  # noqa: E402
from orchestrate import paths  # noqa: E402
from orchestrate.master import model_exchange  # noqa: E402
from printed import machine, write_section  # noqa: E402

EVALUATIONS = {"count": 0}


def counted(callback):
    def evaluation(self, *arguments):
        EVALUATIONS["count"] += 1
        return callback(self, *arguments)
    return evaluation


model_exchange.ModelExchangeSystem.get_derivatives = counted(model_exchange.ModelExchangeSystem.get_derivatives)
model_exchange.ModelExchangeSystem.get_indicators = counted(model_exchange.ModelExchangeSystem.get_indicators)


def systems(stop):
    """(label, system, its ME components (those isolated), run options)."""
    found = [("AUV loop, one ODE (auv_sp_native_me)", "auv_sp_native_me", ["plant", "controller"],
              dict(stop_time=stop)),
             ("AUV plant integrated, controller stepped in process (auv_sp_native_me_plant)",
              "auv_sp_native_me_plant", ["plant"], dict(stop_time=stop))]
    corpus = paths.reference_fmus_dir()
    for version, model in (("fmi2", "VanDerPol"), ("fmi3", "BouncingBall")):
        fmu = corpus / version / f"{model}.fmu"
        if fmu.is_file():
            found.append((f"Reference FMU {model} ({version})", str(fmu), [model], dict(interface="ModelExchange")))
    return found


def one_run(system, isolate, options):
    """(wall time, evaluations) of a run of ``system`` with the components ``isolate`` isolated."""
    EVALUATIONS["count"] = 0
    outcome = orchestrate.run(system, isolate=isolate, **options)
    if outcome.status not in ("ok", "terminated"):
        raise SystemExit(f"{system} isolate={isolate}: {outcome.status}: {outcome.error}")
    return outcome.wall_time, EVALUATIONS["count"]


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--stop", type=float, default=60.0, help="the AUV runs' stop time (s)")
    parser.add_argument("--write", metavar="FILE", help="also write the report as a section of FILE")
    arguments = parser.parse_args()
    started, load_before = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), os.getloadavg()[0]
    chosen = systems(arguments.stop)
    for _, system, members, options in chosen:  # built, compiled and warm before anything is timed
        one_run(system, members, dict(options, stop_time=min(1.0, options.get("stop_time", 1.0))))
    times = {(system, isolated): [] for _, system, _, _ in chosen for isolated in (False, True)}
    evaluations = {}
    for round_number in range(arguments.rounds):
        for _, system, members, options in chosen:
            for isolated in (False, True):
                seconds, count = one_run(system, members if isolated else None, options)
                times[system, isolated].append(seconds)
                evaluations.setdefault(system, set()).add(count)
        print(f"round {round_number + 1} done, load {os.getloadavg()[0]:.2f}", flush=True)
    load_after = os.getloadavg()[0]
    lines = [
        "## Isolation of Model Exchange components",
        "",
        "Written by `python benchmarks/isolation_model_exchange.py --write docs/performance.md`; do not edit by "
        "hand.",
        "",
        f"Measured {started} on {machine()}; load average {load_before:.2f} before, {load_after:.2f} after "
        f"(1 min; the machine is shared, and every isolated exchange waits for a process to be scheduled). The "
        f"run's wall time (`orchestrate.run(...).wall_time`), medians of {arguments.rounds} rounds, each running "
        f"every configuration once, in turn. Evaluations: the right-hand sides and event-indicator evaluations "
        f"CVODE asked for (the same in process and isolated: the same bits). Extra: isolated minus in process, "
        f"per evaluation and ME component (it holds the exchanges at the communication points too). Only the "
        f"ME components are isolated.",
        "",
        "| system | in process s | isolated s | x in process | evaluations | extra us per evaluation and ME FMU |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for label, system, members, _ in chosen:
        inside, isolated = statistics.median(times[system, False]), statistics.median(times[system, True])
        if len(evaluations[system]) != 1:
            raise SystemExit(f"{system}: CVODE asked for {sorted(evaluations[system])} evaluations, not one number")
        count, = evaluations[system]
        lines.append(f"| {label} | {inside:.3f} | {isolated:.3f} | {isolated / inside:.1f} | {count} | "
                     f"{1e6 * (isolated - inside) / count / len(members):.1f} |")
    report = "\n".join(lines)
    print(report)
    if arguments.write:
        write_section(arguments.write, "isolation_model_exchange.py", report)


if __name__ == "__main__":
    main()
