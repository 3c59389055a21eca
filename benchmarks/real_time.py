"""How well a paced run keeps time: lateness and overruns of the AUV system run at the wall
clock (``orchestrate.run(..., real_time_factor=1)``), at 100 Hz and 1 kHz, native and Python
FMUs, the plant in process and served over the loopback by ``orchestrate serve`` (the
controller's master a client of it, one exchange per step), on the machine as it is ("quiet": nothing of ours beside it) and with a
CPU-bound process spinning beside it ("cpu load"), at each niceness of ``--niceness`` (the
spinner at the same) and with ``--fifo`` also under ``chrt -f`` (SCHED_FIFO, where the user
may; the spinner at the first niceness).

Each case is a process of its own (``--one``). Prints a table; ``--write docs/real-time.md``
puts it into that page's measured section. Target: the native FMUs at 100 Hz, quiet, niceness
0, with a p99 lateness under 1 ms and no overrun in 60 s.

    python benchmarks/real_time.py [--duration 60] [--load-duration 60] [--niceness 0,10] [--fifo]
                                   [--plants in-process,served] [--write docs/real-time.md]
"""

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

from printed import machine, write_section

SYSTEMS = {"native": "auv_sp_native", "python": "auv_sp"}
PLANTS = ("in-process", "served")
RATES = (100, 1000)
FIFO_PRIORITY = 20


def one_case(kind, rate, duration, plant):
    """Run one paced case here, the plant in process or served by a server started for it;
    its real-time record."""
    import signal
    import tempfile

    import orchestrate
    from orchestrate import apps
    from remote import plant_archive, start_server
    options = dict(stop_time=duration, step_size=1.0 / rate, real_time_factor=1.0, variables=["plant.x"],
                   output_interval=1.0)
    with tempfile.TemporaryDirectory() as folder:
        server = None
        if plant == "served":
            server, address = start_server(plant_archive(apps.find_system(SYSTEMS[kind]), folder))
            options["remote"] = {"plant": address}
        try:
            run = orchestrate.run(SYSTEMS[kind], **options)
        finally:
            if server is not None:
                os.killpg(server.pid, signal.SIGKILL)
                server.wait()
    if run.status != "ok":
        raise SystemExit(f"{kind} at {rate} Hz, plant {plant}: {run.status}: {run.error}")
    return run.statistics["real_time"]


def measured(kind, rate, duration, niceness, fifo, plant):
    command = [sys.executable, __file__, "--one", kind, str(rate), str(duration), plant]
    command = ["chrt", "-f", str(FIFO_PRIORITY), *command] if fifo else niced(niceness, command)
    done = subprocess.run(command, capture_output=True, text=True, check=True)
    return json.loads(done.stdout.splitlines()[-1])


def cpu_times():
    """(busy, total) jiffies of every core since boot (Linux /proc/stat; None elsewhere)."""
    try:
        fields = [int(n) for n in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
    except OSError:
        return None
    idle = fields[3] + fields[4]  # idle, iowait
    return sum(fields) - idle, sum(fields)


def busy_share(before, after):
    if before is None or after is None or after[1] == before[1]:
        return "-"
    return f"{100 * (after[0] - before[0]) / (after[1] - before[1]):.0f}"


def niced(niceness, command):
    """``command`` at ``niceness`` (this process's or more)."""
    more = niceness - os.nice(0)
    return ["nice", "-n", str(more), *command] if more > 0 else command


def spinning(niceness):
    """A CPU-bound process beside the run: one core busy for as long as it lives."""
    return subprocess.Popen(niced(niceness, [sys.executable, "-c", "while True: pass"]))


def row(kind, plant, rate, load, duration, record, busy):
    late = record["lateness_s"]
    return (f"| {kind} | {plant} | {rate} | {load} | {busy} | {duration:g} | {late['p50'] * 1e3:.3f} | "
            f"{late['p99'] * 1e3:.3f} | {late['p99_9'] * 1e3:.3f} | {late['max'] * 1e3:.3f} | {record['overruns']} | "
            f"{record['achieved_factor']:.5f} |")


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--duration", type=float, default=60.0, help="s of each quiet case (default 60)")
    parser.add_argument("--load-duration", type=float, help="s of each case under load (default: --duration)")
    parser.add_argument("--niceness", default="0", help="the nicenesses to run at, e.g. 0,10 (default 0)")
    parser.add_argument("--fifo", action="store_true", help=f"also every case under chrt -f {FIFO_PRIORITY}")
    parser.add_argument("--write", metavar="FILE", help="also write the table as the measured section of FILE")
    parser.add_argument("--plants", default=",".join(PLANTS),
                        help=f"where the plant runs: {', '.join(PLANTS)} (default both)")
    parser.add_argument("--one", nargs=4, help=argparse.SUPPRESS)
    arguments = parser.parse_args()
    if arguments.one is not None:
        kind, rate, duration, plant = arguments.one
        print(json.dumps(one_case(kind, int(rate), float(duration), plant)))
        return
    load_duration = arguments.load_duration or arguments.duration
    nicenesses = [int(n) for n in arguments.niceness.split(",")]
    plants = [plant for plant in arguments.plants.split(",") if plant in PLANTS]
    variants = [(n, False) for n in nicenesses] + \
        ([(nicenesses[0], True)] if arguments.fifo and shutil.which("chrt") else [])
    started, load_average = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), os.getloadavg()[0]
    rows, target = [], None
    for niceness, fifo in variants:
        for loaded in (False, True):
            spinner = spinning(niceness) if loaded else None
            try:
                for kind in SYSTEMS:
                    for plant in plants:
                        for rate in RATES:
                            duration = load_duration if loaded else arguments.duration
                            before = cpu_times()
                            record = measured(kind, rate, duration, niceness, fifo, plant)
                            busy = busy_share(before, cpu_times())
                            label = ("cpu load" if loaded else "quiet") + \
                                (", SCHED_FIFO" if fifo else f", nice {niceness}")
                            rows.append(row(kind, plant, rate, label, duration, record, busy))
                            print(rows[-1], flush=True)
                            if (kind, plant, rate, loaded, niceness, fifo) == \
                                    ("native", "in-process", 100, False, 0, False):
                                target = record["lateness_s"]["p99"] < 1e-3 and record["overruns"] == 0
            finally:
                if spinner is not None:
                    spinner.kill()
                    spinner.wait()
    report = "\n".join([
        "## Measured",
        "",
        "Written by `python benchmarks/real_time.py --write docs/real-time.md`; do not edit by hand.",
        "",
        f"Measured {started} on {machine()}; load average {load_average:.1f} at the start (1 min; the machine "
        f"is shared with other work, which no case controls). The default AUV system, "
        f"native FMUs (`auv_sp_native`, the compiled loop) and Python FMUs (`auv_sp`, pythonfmu, the compiled "
        f"loop stepping them), paced at factor 1 with the step 1 / rate, recording `plant.x` once a second; the "
        f"plant in process or served (`orchestrate serve` on the loopback, started for the case: each step one "
        f"exchange over TCP, benchmarks/remote.py times it); "
        f"each case a process of its own at the niceness shown, or under `chrt -f {FIFO_PRIORITY}` "
        f"(SCHED_FIFO); \"cpu load\": a Python process spinning beside it (at the same niceness; beside "
        f"SCHED_FIFO at niceness {nicenesses[0]}). Lateness: how long after its deadline each point woke "
        f"(ms); overruns: points reached after their deadline; factor: simulated over wall time; busy: the "
        f"share of the machine's CPU time in use while the case ran (/proc/stat: everything, the other "
        f"users' work, the spinner and the case's own).",
        "",
        "| FMUs | plant | rate Hz | load | busy % | s | p50 ms | p99 ms | p99.9 ms | max ms | overruns | factor |",
        "|---|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|",
        *rows,
        "",
        "Target, native FMUs (the plant in process) at 100 Hz, quiet, niceness 0: p99 lateness under 1 ms and no overrun: "
        + ("not measured (no such case run)." if target is None else "met." if target else "not met."),
    ])
    print(report)
    if arguments.write:
        write_section(Path(arguments.write), "real_time.py", report)


if __name__ == "__main__":
    main()
