"""What running FMUs in worker processes of their own costs (orchestrate.master.isolation),
beside the same runs in process, side by side in one run: the native FMUs' default system
(auv_sp_native) and the Python FMUs' (auv_sp), each in the default scheme and in Jacobi, in
process and isolated, Jacobi isolated with its FMUs stepping at once as by default (every
doStep sent before any reply is awaited, no thread) and with a thread per FMU; each isolated
configuration by both transports of a local worker: the shared region with adaptive waiting
(the default) and the message stream alone (ORCHESTRATE_ISOLATION_TRANSPORT=stream, the
socket pair); the default scheme with one FMU alone isolated (the plant, the controller),
where the master and the one worker each have a core of a 2-core machine; and one exchange
between two processes by a socket pair, by shared memory with a futex wake-up, by shared
memory spinning, and spinning with both processes on one core.

    python benchmarks/isolation_cost.py [--write docs/performance.md] [--rounds N]
                                         [--native-stop S] [--python-stop S]

Figures are the co-simulation's wall time (orchestrate.run's wall_time: instantiating,
initializing, stepping; rows kept in memory), medians of the rounds, each round running
every configuration once, in turn. With --write the report becomes the isolation section of
that page.
"""

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import orchestrate  # noqa: E402
from orchestrate import compiled  # noqa: E402
from printed import machine, write_section  # noqa: E402

TRANSPORT = Path(__file__).resolve().parent / "isolation_transport.c"
#: (label, algorithm, isolate, threads): isolate True (every FMU), a list of components, or False
SCHEMES = [
    ("default scheme, in process", "default", False, None),
    ("default scheme, isolated", "default", True, None),
    ("default scheme, the plant alone isolated", "default", ["plant"], None),
    ("default scheme, the controller alone isolated", "default", ["controller"], None),
    ("jacobi, in process", "jacobi", False, 1),
    ("jacobi, isolated, at once (every doStep sent, then the replies)", "jacobi", True, None),
    ("jacobi, isolated, a thread per FMU (threads=2)", "jacobi", True, 2),
]
#: an isolated worker's transport: (label suffix, ORCHESTRATE_ISOLATION_TRANSPORT)
TRANSPORTS = (("shared region", "shared"), ("stream only", "stream"))
#: (label, algorithm, isolate, threads, transport)
#: (label, algorithm, isolate, threads, transport); one FMU alone isolated by the shared region only
CONFIGURATIONS = [(label, algorithm, False, threads, None) for label, algorithm, isolate, threads in SCHEMES
                  if not isolate] + \
                 [(f"{label}, {suffix}", algorithm, isolate, threads, transport)
                  for label, algorithm, isolate, threads in SCHEMES if isolate is True
                  for suffix, transport in TRANSPORTS] + \
                 [(label, algorithm, isolate, threads, "shared")
                  for label, algorithm, isolate, threads in SCHEMES if isinstance(isolate, list)]
CONFIGURATIONS.sort(key=lambda c: (c[1] != "default", bool(c[2]), isinstance(c[2], list), c[3] or 0))
FMUS = 2  # in each system
SYSTEMS = (("native FMI 2.0 (auv_sp_native)", "auv_sp_native"), ("Python FMUs (auv_sp)", "auv_sp"))


def one_run(system, algorithm, isolate, threads, stop_time, transport=None):
    os.environ.pop("ORCHESTRATE_ISOLATION_TRANSPORT", None)
    if transport:  # the proxy reads it when it starts a worker
        os.environ["ORCHESTRATE_ISOLATION_TRANSPORT"] = transport
    outcome = orchestrate.run(system, algorithm=algorithm, isolate=isolate or None, threads=threads,
                              stop_time=stop_time)
    if outcome.status != "ok":
        raise SystemExit(f"{system} {algorithm} isolate={isolate}: {outcome.status}: {outcome.error}")
    return outcome.wall_time


def transport_round_trips():
    """{"socketpair": us, "futex": us, "spin": us} of one 200-byte exchange both ways."""
    program = compiled.build(TRANSPORT, ("-O2",), suffix="")
    done = subprocess.run([str(program), "20000", "200"], capture_output=True, text=True, check=True, timeout=300)
    return {name: float(value) for name, value in (line.split() for line in done.stdout.splitlines())}


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--native-stop", type=float, default=600.0, help="the native runs' stop time (s)")
    parser.add_argument("--python-stop", type=float, default=600.0, help="the Python FMUs' runs' stop time (s)")
    parser.add_argument("--write", metavar="FILE", help="also write the report as the isolation section of FILE")
    arguments = parser.parse_args()
    started, load_before = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), os.getloadavg()[0]
    stops = {"auv_sp_native": arguments.native_stop, "auv_sp": arguments.python_stop}
    for _, system in SYSTEMS:  # built, compiled and warm before anything is timed
        one_run(system, "default", True, None, 1.0)
    times = {(system, label): [] for _, system in SYSTEMS for label, *_ in CONFIGURATIONS}
    trips = []
    for round_number in range(arguments.rounds):
        trips.append(transport_round_trips())
        for _, system in SYSTEMS:
            for label, algorithm, isolate, threads, transport in CONFIGURATIONS:
                times[system, label].append(one_run(system, algorithm, isolate, threads, stops[system], transport))
        print(f"round {round_number + 1} done, load {os.getloadavg()[0]:.2f}", flush=True)
    load_after = os.getloadavg()[0]
    median = {key: statistics.median(values) for key, values in times.items()}
    lines = [
        "## Isolation: FMUs in worker processes of their own",
        "",
        "Written by `python benchmarks/isolation_cost.py --write docs/performance.md`; do not edit by hand.",
        "",
        f"Measured {started} on {machine()}; load average {load_before:.2f} before, {load_after:.2f} after "
        f"(1 min; the machine is shared, and every isolated exchange waits for a process to be scheduled, so "
        f"load weighs on the isolated figures far more than on the others). The co-simulation's wall time "
        f"(`orchestrate.run(...).wall_time`: instantiation, initialization, the steps; rows kept in memory), "
        f"medians of {arguments.rounds} rounds, each running every configuration once, in turn. Per step: per "
        f"communication point; the systems have {FMUS} FMUs. Extra: isolated minus in process (same scheme) "
        f"per step and per isolated FMU.",
        "",
        "| system | configuration | wall s | us per step | x in process | extra us per step and FMU |",
        "|---|---|---:|---:|---:|---:|",
    ]
    for title, system in SYSTEMS:
        steps = round(stops[system] / 0.01)
        for label, algorithm, isolate, _, _ in CONFIGURATIONS:
            seconds = median[system, label]
            base = median[system, "default scheme, in process" if algorithm == "default" else "jacobi, in process"]
            isolated = len(isolate) if isinstance(isolate, list) else FMUS if isolate else 0
            extra = f"{1e6 * (seconds - base) / steps / isolated:.1f}" if isolated else ""
            lines.append(f"| {title} | {label} | {seconds:.3f} | {1e6 * seconds / steps:.1f} | "
                         f"{seconds / base:.2f} | {extra} |")
    socket = statistics.median(t["socketpair"] for t in trips)
    futex = statistics.median(t["futex"] for t in trips)
    spin = statistics.median(t["spin"] for t in trips)
    one_core = statistics.median(t["one_core"] for t in trips)
    def ratio(system, label, base):
        return median[system, label] / median[system, base]

    native_shared, native_stream = (ratio("auv_sp_native", f"default scheme, isolated, {suffix}",
                                          "default scheme, in process") for suffix, _ in TRANSPORTS)
    at_once = "jacobi, isolated, at once (every doStep sent, then the replies)"
    python_parallel = {transport: median["auv_sp", f"{at_once}, {suffix}"] for suffix, transport in TRANSPORTS}
    python_in = median["auv_sp", "jacobi, in process"]
    python_default_in = median["auv_sp", "default scheme, in process"]
    python_best_in = min(python_in, python_default_in)
    alone = {component: ratio("auv_sp_native", f"default scheme, the {component} alone isolated",
                              "default scheme, in process") for component in ("plant", "controller")}
    together = sum(alone.values()) - len(alone)
    cores = os.cpu_count()
    lines += [
        "",
        f"Where the cost goes, native default scheme: each point is two hand-overs in turn (the controller's "
        f"outputs are got after its inputs are set, and the plant steps on them), so at any moment one process "
        f"computes and the others wait, spinning. With the plant alone isolated the run is "
        f"{alone['plant']:.2f} x its in-process run, with the controller alone {alone['controller']:.2f} x: the "
        f"master and the one worker spin on a core each. With both isolated, {FMUS + 1} processes spin on "
        f"{cores} cores, and what isolation adds ({native_shared - 1:.2f} x the in-process run) is "
        f"{(native_shared - 1) / together:.1f} x the sum of what each FMU alone adds ({together:.2f} x)"
        + ("; where more processes spin than there are cores, one of them always shares a core, and a "
           "hand-over to it waits for a switch of processes on that core (the one-core exchange below)."
           if cores < FMUS + 1 else "."),
        "",
        f"One exchange both ways between two processes (200 bytes, median of {arguments.rounds} x 20000, "
        f"benchmarks/isolation_transport.c): socket pair {socket:.1f} us, shared memory with a futex wake-up "
        f"at every message {futex:.1f} us, shared memory with both sides spinning {spin:.2f} us, and spinning with "
        f"both processes on one core (each yields it between looks, so every message waits for a switch "
        f"between the two) {one_core:.2f} us. The shared region of a local worker spins first (up to "
        f"ORCHESTRATE_ISOLATION_SPIN_US, 50 us by default, yielding its core between rounds) and sleeps on "
        f"the futex only after, so that an exchange with a worker that is running costs neither a system "
        f"call nor a wake-up; \"stream only\" is the socket pair alone (ORCHESTRATE_ISOLATION_TRANSPORT=stream), "
        f"as before the region and as TCP to a Windows worker or a served FMU still is.",
        "",
        "Targets:",
        "",
        f"- native default run isolated <= 4 x its in-process co-simulation: {native_shared:.1f} x with the "
        f"shared region ({native_stream:.1f} x by the stream only), {'met' if native_shared <= 4 else 'NOT met'}"
        + (f" ({FMUS + 1} processes on {cores} cores: see where the cost goes, above)"
           if native_shared > 4 and cores < FMUS + 1 else ""),
        f"- Python FMUs' default system, isolated with parallel Jacobi, no slower than in process: "
        f"{python_parallel['shared']:.2f} s with the shared region ({python_parallel['stream']:.2f} s by the "
        f"stream only) beside {python_in:.2f} s (Jacobi) and {python_default_in:.2f} s (default scheme) in "
        f"process, {'met' if python_parallel['shared'] <= python_best_in else 'NOT met'}",
    ]
    report = "\n".join(lines)
    print(report)
    if arguments.write:
        write_section(arguments.write, "isolation_cost.py", report)


if __name__ == "__main__":
    main()
