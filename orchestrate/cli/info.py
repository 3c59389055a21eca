"""``orchestrate info``: an FMU's variables and declared feedthrough, or a system's
components, connectors, connections and parameter sets."""

import zipfile
from pathlib import Path

from fmpy.model_description import read_model_description

from .. import apps
from ..extraction import inspect_archive
from ..errors import OrchestrateError, one_line
from ..fmi.platforms import carried_platforms, carries_c_sources
from ..ssp.reader import open_system


def add_arguments(info):
    """The arguments of ``orchestrate info``."""
    info.add_argument("path", help=".fmu, .ssp or folder with SystemStructure.ssd, or a shipped system's name")
    info.set_defaults(command=info_command)


def info_command(arguments):
    path = Path(arguments.path)
    if path.suffix.lower() == ".fmu":
        print(describe_fmu(path))
    else:
        print(describe_system(apps.find_system(path)))
    return 0


def describe_fmu(path):
    if not path.is_file():
        raise OrchestrateError(f"{path}: no such FMU")
    inspect_archive(path, kind="FMU")  # its modelDescription is read from the archive
    try:
        md = read_model_description(str(path))
    except Exception as error:  # fmpy raises plain Exceptions for bad FMUs
        raise OrchestrateError(f"{path}: not a readable FMU: {one_line(error)}") from None
    kinds = [kind for kind, present in (("co-simulation", md.coSimulation), ("model exchange", md.modelExchange)) if present]
    lines = [f"{md.modelName}  FMI {md.fmiVersion}, {', '.join(kinds)}",
             f"  {md.description}" if md.description else None, fmu_platforms_line(path, md)]
    if md.defaultExperiment is not None:
        d = md.defaultExperiment
        lines.append(f"default experiment  start {d.startTime}, stop {d.stopTime}, step {d.stepSize}")
    lines += aligned([("variable", "causality", "variability", "type", "start", "unit", "description")]
                     + [(v.name, v.causality, v.variability or "", v.type,
                         "" if v.start is None else str(v.start), v.unit or "", " ".join((v.description or "").split()))
                        for v in md.modelVariables])
    if md.outputs:
        lines.append("output dependencies (direct feedthrough)")
        lines += aligned([(unknown.variable.name, "<- " + ("all inputs (not declared)" if unknown.dependencies is None
                                                      else ", ".join(v.name for v in unknown.dependencies) or "none"))
                          for unknown in md.outputs], indent="  ")
    return "\n".join(line for line in lines if line is not None)


def fmu_platforms_line(path, md):
    """'platforms  x86_64-linux, x86_64-windows, aarch64-linux; C sources': the binary
    folders holding the FMU's shared library, and whether it carries C sources."""
    identifiers = [kind.modelIdentifier for kind in (md.coSimulation, md.modelExchange) if kind is not None]
    with zipfile.ZipFile(path) as archive:
        names = archive.namelist()
    platforms = list(dict.fromkeys(p for identifier in identifiers for p in carried_platforms(names, identifier)))
    return f"platforms  {', '.join(platforms) or 'no binaries'}" + ("; C sources" if carries_c_sources(names) else "")


def describe_system(path):
    with open_system(path) as system:
        lines = [f"system {system.name}" + (f": {system.description}" if system.description else "")]
        times = [f"{label} {value:g}" for label, value in (("start", system.start_time),
                 ("stop", system.stop_time), ("step", system.step_size)) if value is not None]
        if times:
            lines.append("default experiment  " + ", ".join(times))
        for component in system.components.values():
            lines.append(f"component {component.name}  ({component.source})")
            lines += aligned([(c.kind, c.name, c.type_name or "", c.unit or "")
                              for c in component.connectors.values()], indent="  ")
        lines.append("connections")
        for c in system.connections:
            transform = "" if (c.factor, c.offset) == (1.0, 0.0) else f"  (x {c.factor:g} + {c.offset:g})"
            lines.append(f"  {c.start} -> {c.end}{transform}")
        lines.append("parameter sets" + ("" if system.parameter_sets else "  none (the FMUs' start values)"))
        def values(s):
            return f"{len(s.values)} value{'' if len(s.values) == 1 else 's'}"
        lines += aligned([(s.name, values(s), f"component {s.element}" if s.element else "system",
                           f"from {s.origin}") for s in system.parameter_sets]
                         + [(s.name, values(s), f"component {s.element}",
                             f"from {s.origin}, unbound: applied by --parameter-set {s.name}")
                            for s in system.alternative_sets or ()], indent="  ")
    return "\n".join(lines)


def aligned(rows, indent=""):
    """``rows`` (tuples of text) as lines whose columns are as wide as their widest cell."""
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))] if rows else []
    return [indent + "  ".join(cell.ljust(width) for cell, width in zip(row, widths)).rstrip() for row in rows]
