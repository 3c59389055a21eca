"""``orchestrate build``: the compiled stepping kernel and CSV formatter, and everything each
installed application ships (for the AUV: its Python and native FMUs and their SSP archives)."""

import subprocess
import sys
import zipfile

from fmpy.model_description import read_model_description

from .. import apps, paths
from ..errors import OrchestrateError
from ..fmi.platforms import machine_platform, missing_binary
from ..master import kernel, last_words
from ..results import csv_format


def add_arguments(build):
    """The arguments of ``orchestrate build``."""
    build.add_argument("--output", metavar="DIR",
                       help=f"the build folder to write (as orchestrate --build-dir; default: {paths.build_dir()})")
    build.add_argument("--sources-only", action="store_true",
                       help="accept FMUs without a binary for this machine (they carry their C sources, which "
                            "a host tool compiles); without it, writing such an FMU makes build fail")
    build.set_defaults(command=build_command)


def build_command(arguments):
    if arguments.output:
        paths.set_build_dir(arguments.output)
    print(f"build folder {paths.build_dir()}")
    written = []
    for application in apps.applications():
        written += application.build(print)
    for what, build, without in (("stepping loop", kernel.build, "runs use the Python loop"),
                                 ("CSV formatter", csv_format.build, "repr writes CSV files, slower"),
                                 ("guard of a run's last words", last_words.build,
                                  "an FMU that ends the process leaves the sidecar saying running")):
        try:
            print(build())
        except (OSError, subprocess.SubprocessError, OrchestrateError) as error:
            print(f"no compiled {what} ({error}): {without}", file=sys.stderr)
    unrunnable = [path for path in written if str(path).endswith(".fmu") and not runs_here(path)]
    if unrunnable and not arguments.sources_only:
        print(f"orchestrate: error: {len(unrunnable)} FMU{'s' if len(unrunnable) > 1 else ''} written "
              f"without a binary for this machine ({machine_platform()}; is its C compiler installed?): "
              f"{', '.join(str(path) for path in unrunnable)}; install the compiler and build again, or give "
              f"--sources-only to accept FMUs that carry only their sources for it", file=sys.stderr)
        return 1
    for path in unrunnable:
        print(f"note: {path} carries no binary for this machine ({machine_platform()}), its sources only")
    return 0


def runs_here(fmu):
    """Whether the FMU ``fmu`` carries a binary for this machine's platform (fmi.platforms.missing_binary)."""
    md = read_model_description(str(fmu), validate=False)
    with zipfile.ZipFile(fmu) as archive:
        names = archive.namelist()
    identifiers = [kind.modelIdentifier for kind in (md.coSimulation, md.modelExchange) if kind is not None]
    return any(missing_binary(names, identifier, md.fmiVersion) is None for identifier in identifiers)
