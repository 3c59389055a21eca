"""``orchestrate check FMU... [--json FILE] [--jobs N] [--isolate]``: an FMI 2.0 / 3.0 co-simulation
compliance suite that checks behaviour, not only XML.

Per FMU: the static checks of ``static`` (XSD, fmpy's validate_fmu, the rules they miss),
then the behaviour checks (``sequence``, ``state``, ``variables``), each in a process of its
own with a time limit (``isolation``: forked from a warm worker), so a crash or a
hang is a finding and the next check still runs. Several FMUs are checked at once, one per
core. Every check ends as "pass", "fail" (a finding, with its detail) or "skip" (not
declared by the FMU, or not runnable because an earlier check failed); "info" lines are
observations that are not failures. Every check is declared once (``declare``; the list
is ``registry``) with the clause of the standard it enforces and its level rules: FAIL
only where a "shall" / "must" of the standard or its XSD is violated, WARN for what is
legal but questionable, skip for what the FMU's flags exclude. The exit code is the number
of failed checks of all the FMUs (capped at 255 by the shell's range); warnings do not
count.

With ``--isolate`` (``isolate=True``), and for an FMU whose only binary is Windows' (under
Wine), each check's FMI calls go through the master's isolation proxy to a worker process
(``proxied``): the checks' processes never load the FMU's binary, and the worker's end names
the signal or exit status and the FMI call.
"""

import json
import os
import sys
import time as clock
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from ..extraction import extract_archive
from ..errors import OrchestrateError, one_line
from ..scratch import scratch_folder
from . import static
from . import proxied
from .declare import failed as failed_check, skipped, slug
from .isolation import WorkerPool, isolated_runner, stop_every_worker
from .model_exchange import without_model_exchange
from .registry import BEHAVIOUR, BINARY_EXPORTS, BY_NAME, MODEL_EXCHANGE
from .static import Description, fmpy_validation, xsd_problems

#: Seconds one behaviour check may take before it counts as a hang. Generous: the project's
#: slowest check (two 60000-step runs of a Python FMU) takes about 10 s on a quiet machine.
DEFAULT_TIME_LIMIT = 120.0


def behaviour_check_names():
    return [check.name for check in BEHAVIOUR]


def run_check(fmu_paths, json_path=None, time_limit=DEFAULT_TIME_LIMIT, only=None, out=None, jobs=None,
              isolate=False):
    """Check each FMU, ``jobs`` at a time (default: one per core), print the text reports
    to ``out`` (default stdout) in the order given, and for several FMUs a summary table;
    write the JSON report of all to ``json_path`` if given. ``isolate``: every check's FMI
    calls through the isolation worker. Returns the number of failed checks of all the FMUs."""
    out = sys.stdout if out is None else out
    if only is not None:
        by_slug = {check.slug: check for check in BEHAVIOUR}
        unknown = [name for name in only if slug(name) not in by_slug]
        if unknown:
            raise OrchestrateError(f"unknown check {', '.join(map(repr, unknown))}; the behaviour "
                                   f"checks are: {', '.join(by_slug)}")
        only = [by_slug[slug(name)].name for name in only]
    if jobs is not None and jobs < 1:
        raise OrchestrateError(f"--jobs {jobs}: at least one FMU must be checked at a time")
    reports = []
    for report in checked_in_order(fmu_paths, time_limit, only, out, jobs, isolate):
        reports.append(report)
        out.write(format_report(report) + "\n")
        out.flush()
    failed = sum(report["failed"] for report in reports)
    warned = sum(report["warned"] for report in reports)
    if len(reports) > 1:
        out.write(summary_table(reports) + "\n")
        out.write(f"{len(reports)} FMUs, {failed} failed check{'s' if failed != 1 else ''}, "
                  f"{warned} warning{'s' if warned != 1 else ''}\n")
    if json_path:
        document = {"tool": "orchestrate check", "failed": failed, "warned": warned, "fmus": reports}
        Path(json_path).write_text(json.dumps(document, indent=2) + "\n", encoding="utf-8")
    return failed


def checked_in_order(fmu_paths, time_limit, only, progress, jobs, isolate=False):
    """The reports of ``fmu_paths``, in their order, as each is ready: checked ``jobs`` at a
    time in threads (each FMU's checks run in processes, so threads suffice) sharing as many
    warm workers, or one after the other, showing progress, where one at a time is asked or
    processes cannot fork."""
    fmu_paths = list(fmu_paths)
    jobs = max(1, min(len(fmu_paths), jobs or os.cpu_count() or 1))
    if not hasattr(os, "fork"):
        for path in fmu_paths:
            yield check_fmu(path, time_limit, only, progress=progress, warm=False, isolate=isolate)
        return
    with WorkerPool(jobs) as workers:
        if jobs == 1:
            for path in fmu_paths:
                yield check_fmu(path, time_limit, only, progress=progress, workers=workers, isolate=isolate)
            return
        with ThreadPoolExecutor(max_workers=jobs) as pool:
            futures = [pool.submit(check_fmu, path, time_limit, only, workers=workers, isolate=isolate)
                       for path in fmu_paths]
            try:
                for future in futures:
                    yield future.result()
            except BaseException:  # interrupted: the threads must not wait on their checks
                for future in futures:
                    future.cancel()
                stop_every_worker()
                raise


def summary_table(reports):
    """One line per FMU (as it was named): its verdict counts and time."""
    width = max(len("FMU"), *(len(report["fmu"]) for report in reports))
    lines = [f"{'FMU':<{width}}  FMI  pass  FAIL  WARN  skip  seconds"]
    for report in reports:
        lines.append(f"{report['fmu']:<{width}}  {report['fmiVersion'] or '-':<3}  "
                     + "  ".join(f"{count:>4}" for count in verdict_counts(report).values())
                     + f"  {report['seconds']:>7.1f}")
    return "\n".join(lines)


def verdict_counts(report):
    """{level: how many checks of ``report`` ended so}, in the order pass, fail, warn, skip."""
    return {status: sum(check["status"] == status for check in report["checks"])
            for status in ("pass", "fail", "warn", "skip")}


def check_fmu(fmu_path, time_limit=DEFAULT_TIME_LIMIT, only=None, progress=None, warm=None, workers=None,
              isolate=False):
    """All checks of one FMU (``only``: the names of the behaviour checks to run, default
    all); returns its report (a JSON-able dict). ``warm``: whether the isolated checks fork
    from a warm worker (default: where the system can fork); ``workers``: a WorkerPool to
    take it from, instead of starting one for this FMU; ``isolate``: the checks' FMI calls
    through the isolation worker (as they are for an FMU whose only binary is Windows')."""
    started = clock.perf_counter()
    fmu_path = Path(fmu_path)
    report = {"fmu": str(fmu_path), "model": None, "fmiVersion": None, "isolated": None, "checks": []}
    # the worker starts first, so that its imports overlap the extraction and static checks
    runner = workers.runner() if workers is not None else isolated_runner(warm)
    with runner as isolated, scratch_folder("check-fmu") as scratch:
        try:
            unzip_dir = extract_archive(fmu_path, scratch / "fmu", kind="FMU")
        except OrchestrateError as error:  # no such file, not a zip archive, past the limits...
            add(report, static.READABLE_FMU, "fail", f"cannot extract: {one_line(error)}")
        else:
            if not (Path(unzip_dir) / "modelDescription.xml").is_file():
                # what the user gave is not an FMU at all: say that, not an XSD finding
                held = "SystemStructure.ssd: an SSP archive (orchestrate info shows it)" \
                    if (Path(unzip_dir) / "SystemStructure.ssd").is_file() else "no modelDescription.xml"
                add(report, static.READABLE_FMU, "fail", f"{fmu_path.name} is not an FMU: it holds {held}")
            else:
                isolated.prepare(unzip_dir)  # the worker reads it while the static checks run
                if (md := static_checks(report, fmu_path, unzip_dir)):
                    traces = scratch / "traces"
                    traces.mkdir()
                    behaviour_checks(report, unzip_dir, md, time_limit, only, progress, traces, isolated.run,
                                     isolate)
    fmi3 = (report["fmiVersion"] or "").startswith("3")
    for check in report["checks"]:
        check["clause"] = BY_NAME[check["name"]].clause(fmi3)
    report["seconds"] = round(clock.perf_counter() - started, 3)
    report["failed"] = sum(check["status"] == "fail" for check in report["checks"])
    report["warned"] = sum(check["status"] == "warn" for check in report["checks"])
    return report


def add(report, check, status, detail="", info=(), seconds=None):
    report["checks"].append({"name": check.name, "kind": check.kind, "status": status, "detail": detail,
                             "info": list(info), "seconds": seconds})


def static_checks(report, fmu_path, unzip_dir):
    """The checks of the modelDescription; fmpy's reading of it if the behaviour checks can
    run (it has co-simulation or Model Exchange), else False."""
    try:
        problems = xsd_problems(unzip_dir)
    except Exception as error:  # no modelDescription.xml, not XML at all
        add(report, static.XSD, "fail", f"modelDescription.xml cannot be read: {error}")
        return False
    add_problems(report, static.XSD, problems)
    problems, md = fmpy_validation(fmu_path, unzip_dir)
    add_problems(report, static.FMPY_VALIDATION, problems)
    try:
        description = Description(unzip_dir, md)
    except Exception as error:  # not well-formed, no ModelVariables...
        add(report, static.READABLE_DESCRIPTION, "fail", f"cannot be read: {error}")
        return False
    report["model"] = description.root.get("modelName")
    report["fmiVersion"] = description.version
    if description.version != "2.0" and not description.fmi3:
        add(report, static.FMI_VERSION, "fail",
            f"FMI {description.version} is not checked: only FMI 2.0 and 3.0 co-simulation FMUs are")
        return False
    for rule in static.RULES.values():
        try:
            add_problems(report, rule, rule.run(description))
        except Exception as error:  # a structure too broken for the rule (the XSD says why)
            add(report, rule, "fail", f"could not be checked: {type(error).__name__}: {error}")
    if description.md is None:
        add(report, static.READABLE_DESCRIPTION, "fail",
            f"fmpy cannot read it, so no behaviour check can run: {description.md_error}")
        return False
    if description.md.coSimulation is None and description.md.modelExchange is None:
        interfaces = [name for name in ("modelExchange", "scheduledExecution")
                      if getattr(description.md, name, None) is not None]
        add(report, static.CO_SIMULATION, "skip",
            "the FMU has no co-simulation interface (it offers "
            + (", ".join(interfaces) if interfaces else "none") + "), so no behaviour check applies")
        return False
    return description.md


def add_problems(report, check, problems):
    if problems:
        add(report, check, "fail", "; ".join(problems))
    else:
        add(report, check, "pass")


def behaviour_checks(report, unzip_dir, md, time_limit, only, progress, traces, run_isolated, isolate=False):
    """The behaviour checks of the FMU extracted in ``unzip_dir`` (``md``: its model
    description), each run by ``run_isolated`` in a process of its own, in the FMU's or, where
    ``isolate`` asks or its only binary is Windows', through the isolation proxy."""
    settings, unusable = proxied.how_checked(unzip_dir, md, isolate, time_limit)
    if settings is not None:
        report["isolated"] = "under Wine" if settings["windows_only"] else "in a worker process"
    exports = failed_check(unusable) if unusable else \
        run_isolated(BINARY_EXPORTS.name, unzip_dir, time_limit, isolation=settings)
    add(report, BINARY_EXPORTS, **exports)
    for check in BEHAVIOUR:
        if only is not None and check.name not in only:
            continue
        if md.coSimulation is None and check not in MODEL_EXCHANGE:
            add(report, check, "skip", "the FMU has no co-simulation interface (it offers Model Exchange)")
            continue
        if exports["status"] == "fail":
            add(report, check, "skip", f"not run: the binary cannot be used ({BINARY_EXPORTS.name})")
            continue
        unchecked = settings is not None and isolated_skip(check, md)
        if unchecked:
            add(report, check, **unchecked)
            continue
        if progress is not None and progress.isatty():
            progress.write(f"\r  running {check.name} ...\033[K")
            progress.flush()
        add(report, check, **run_isolated(check.name, unzip_dir, time_limit, traces, isolation=settings))
    if progress is not None and progress.isatty():
        progress.write("\r\033[K")


def isolated_skip(check, md):
    """The skip of ``check`` where the checks go through the isolation proxy, which cannot
    make it; None where it can."""
    if check in MODEL_EXCHANGE and proxied.interfaces_differ(md):
        return without_model_exchange(md) or skipped(proxied.MODEL_EXCHANGE_NOT_FORWARDED)
    why = proxied.NOT_CHECKED_ISOLATED.get(check.name)
    return skipped(why) if why else None


def format_report(report):
    title = Path(report["fmu"]).name
    if report["model"]:
        title += f"  ({report['model']}, FMI {report['fmiVersion']}"
        title += f", checked isolated {report['isolated']})" if report.get("isolated") else ")"
    lines = [title]
    for check in report["checks"]:
        status = check["status"].upper() if check["status"] in ("fail", "warn") else check["status"]
        seconds = f"  [{check['seconds']:.1f} s]" if check.get("seconds") else ""
        detail = check["detail"].replace("\n", "\n" + " " * 8)
        lines.append(f"  {status:<5} {check['name']}{seconds}" + (f": {detail}" if detail else ""))
        lines += [f"        info: {line}" for line in check["info"]]
        if check["status"] in ("fail", "warn") and check.get("clause"):
            lines.append(f"        clause: {check['clause']}")
    counts = verdict_counts(report)
    lines.append(f"  {counts['pass']} passed, {counts['fail']} failed, {counts['warn']} warned, "
                 f"{counts['skip']} skipped in {report['seconds']:.1f} s")
    return "\n".join(lines)
