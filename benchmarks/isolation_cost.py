"""What running FMUs in worker processes of their own costs (orchestrate.master.isolation),
beside the same runs in process, side by side in one run: the native FMUs' default system
(auv_sp_native) and the Python FMUs' (auv_sp), each in the default scheme and in Jacobi, in
process and isolated, Jacobi isolated with its FMUs stepping at once as by default and with a
thread per FMU; each isolated configuration three ways: relayed (the default where every FMU
of a point is isolated: the workers pass each other the values, master/isolation/relay.h),
carried by the master through the shared region (ORCHESTRATE_ISOLATION_RELAY=0), and by the
message stream alone (ORCHESTRATE_ISOLATION_TRANSPORT=stream, the socket pair); the default
scheme with one FMU alone isolated (the plant, the controller; never relayed, nor is the run with
a thread per FMU); and one exchange between two
processes by a socket pair, by shared memory with a futex wake-up, by shared memory spinning,
and spinning with both processes on one core.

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
    ("jacobi, isolated, stepping at once", "jacobi", True, None),
    ("jacobi, isolated, a thread per FMU (threads=2)", "jacobi", True, 2),
]
#: how isolated workers get their values: (label suffix, the environment it takes)
TRANSPORTS = (("relayed by the workers", {"ORCHESTRATE_ISOLATION_RELAY": "1"}),
              ("carried by the master", {"ORCHESTRATE_ISOLATION_RELAY": "0"}),
              ("stream only", {"ORCHESTRATE_ISOLATION_TRANSPORT": "stream"}))
RELAYED, CARRIED, STREAM = (suffix for suffix, _ in TRANSPORTS)
#: (label, algorithm, isolate, threads, environment); one FMU alone isolated: the default ways
CONFIGURATIONS = [(label, algorithm, False, threads, None) for label, algorithm, isolate, threads in SCHEMES
                  if not isolate] + \
                 [(f"{label}, {suffix}", algorithm, isolate, threads, environment)
                  for label, algorithm, isolate, threads in SCHEMES if isolate is True
                  for suffix, environment in TRANSPORTS
                  if not (threads and suffix == "relayed by the workers")] + \
                 [(label, algorithm, isolate, threads, {})
                  for label, algorithm, isolate, threads in SCHEMES if isinstance(isolate, list)]
CONFIGURATIONS.sort(key=lambda c: (c[1] != "default", bool(c[2]), isinstance(c[2], list), c[3] or 0))
FMUS = 2  # in each system
SYSTEMS = (("native FMI 2.0 (auv_sp_native)", "auv_sp_native"), ("Python FMUs (auv_sp)", "auv_sp"))


def one_run(system, algorithm, isolate, threads, stop_time, environment=None):
    for variable in ("ORCHESTRATE_ISOLATION_TRANSPORT", "ORCHESTRATE_ISOLATION_RELAY"):
        os.environ.pop(variable, None)
    os.environ.update(environment or {})  # read as a worker starts and as the loop is prepared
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
            for label, algorithm, isolate, threads, environment in CONFIGURATIONS:
                times[system, label].append(one_run(system, algorithm, isolate, threads, stops[system], environment))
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

    native = {suffix: ratio("auv_sp_native", f"default scheme, isolated, {suffix}", "default scheme, in process")
              for suffix, _ in TRANSPORTS}
    at_once = "jacobi, isolated, stepping at once"
    python_parallel = {suffix: median["auv_sp", f"{at_once}, {suffix}"] for suffix, _ in TRANSPORTS}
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
        f"outputs are got after its inputs are set, and the plant steps on them). Carried by the master, every "
        f"value goes through it: {FMUS + 1} processes spin on {cores} cores, and the run is "
        f"{native[CARRIED]:.2f} x in process; what isolation adds ({native[CARRIED] - 1:.2f} x the in-process run) "
        f"is {(native[CARRIED] - 1) / together:.1f} x the sum of what each FMU alone adds ({together:.2f} x: "
        f"the plant alone isolated {alone['plant']:.2f} x, the controller alone {alone['controller']:.2f} x, the "
        f"master and the one worker on a core each)"
        + ("; where more processes spin than there are cores, a hand-over to the one that shares a core waits "
           "for a switch of processes there (the one-core exchange below)" if cores < FMUS + 1 else "")
        + f". Relayed, the workers pass each other the values and the master sleeps until a block of points is "
        f"done: two processes spin, and the run is {native[RELAYED]:.2f} x in process.",
        "",
        f"One exchange both ways between two processes (200 bytes, median of {arguments.rounds} x 20000, "
        f"benchmarks/isolation_transport.c): socket pair {socket:.1f} us, shared memory with a futex wake-up "
        f"at every message {futex:.1f} us, shared memory with both sides spinning {spin:.2f} us, and spinning with "
        f"both processes on one core (each yields it between looks, so every message waits for a switch "
        f"between the two) {one_core:.2f} us. The shared region of a local worker, and a relay's slot, spin "
        f"first (up to ORCHESTRATE_ISOLATION_SPIN_US, 50 us by default, yielding the core between rounds) and "
        f"sleep on the futex only after, so that an exchange with a worker that is running costs neither a "
        f"system call nor a wake-up; \"stream only\" is the socket pair alone "
        f"(ORCHESTRATE_ISOLATION_TRANSPORT=stream: no relay), as TCP to a Windows worker or a served FMU still is.",
        "",
        "Targets:",
        "",
        f"- native default run isolated <= 4 x its in-process co-simulation: {native[RELAYED]:.1f} x relayed "
        f"(the default), {'met' if native[RELAYED] <= 4 else 'NOT met'}; carried by the master "
        f"{native[CARRIED]:.1f} x, by the stream only {native[STREAM]:.1f} x",
        f"- Python FMUs' default system, isolated with parallel Jacobi, no slower than in process: "
        f"{python_parallel[RELAYED]:.2f} s relayed ({python_parallel[CARRIED]:.2f} s carried by the master, "
        f"{python_parallel[STREAM]:.2f} s by the stream only) beside {python_in:.2f} s (Jacobi) and "
        f"{python_default_in:.2f} s (default scheme) in process, "
        f"{'met' if python_parallel[RELAYED] <= python_best_in else 'NOT met'}",
    ]
    report = "\n".join(lines)
    print(report)
    if arguments.write:
        write_section(arguments.write, "isolation_cost.py", report)


if __name__ == "__main__":
    main()
