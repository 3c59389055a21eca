"""The ``orchestrate`` command: one module per subcommand, each a thin layer over the API.

Only the module of the command given is imported (``orchestrate --help`` imports none, and
``orchestrate run`` neither dask nor the compliance checks), so the command starts at once.
Every failure the user can act on ends with one line ``orchestrate: error: ...`` on stderr
and a non-zero exit code; nothing is written for input that fails the checks. SIGINT and
SIGTERM end a command with 130 and 143 (orchestrate.interrupts), its folders cleaned up.
"""

import argparse
import os
import re
import signal
import sys
import warnings
from importlib import import_module

from .. import interrupts, paths
from ..errors import OrchestrateError, missing_package, one_line, show_warning
from ..version import __version__

EXIT_OK, EXIT_FAILED = 0, 1  # a malformed command line: argparse exits with 2
TRACEBACK_VARIABLE = "ORCHESTRATE_TRACEBACK"
#: The subcommands (each the module of that name, with ``add_arguments(parser)``), in the
#: order ``--help`` lists them, with what each does.
COMMANDS = {
    "run": "co-simulate a system (.ssp archive or SSD folder)",
    "info": "describe an FMU or an SSP system",
    "plot": "time plot of variables of a results file",
    "build": "build the compiled stepping loop and CSV formatter, and what each application "
             "ships (the AUV FMUs and SSP archives) into the build folder",
    "check": "compliance checks of FMUs: modelDescription and behaviour",
    "pack": "write an .ssp archive of any FMUs and connections",
    "sweep": "parameter study on dask.distributed: one co-simulation per run, metrics to Parquet",
    "list": "the systems and studies the installed applications ship, and where they are",
    "serve": "serve one FMU over TCP to a run elsewhere (orchestrate run --remote NAME=HOST:PORT)",
}
#: Options of ``orchestrate`` itself that take a value (skipped when finding the command).
GLOBAL_OPTIONS_WITH_VALUE = ("--build-dir",)


def main(argv=None):
    with paths.build_dir_kept():
        return run_command(argv)


def run_command(argv):
    arguments = argument_parser(sys.argv[1:] if argv is None else argv).parse_args(argv)
    if arguments.build_dir:
        paths.set_build_dir(arguments.build_dir)
    try:
        with interrupts.raise_on_signals(), warnings.catch_warnings():  # which restores showwarning
            warnings.showwarning = show_warning
            return arguments.command(arguments)
    except BrokenPipeError:
        # the reader went away (orchestrate info ... | head): not an error; stop writing quietly
        sys.stdout = open(os.devnull, "w")
        return EXIT_OK
    except interrupts.Interrupted as interrupted:
        print(f"orchestrate: error: {interrupted}", file=sys.stderr)
        return interrupted.exit_code
    except KeyboardInterrupt:
        print("orchestrate: error: interrupted by SIGINT", file=sys.stderr)
        return interrupts.Interrupted(signal.SIGINT).exit_code
    except (OrchestrateError, OSError) as error:  # OSError: e.g. an unwritable output folder
        print(f"orchestrate: error: {one_line(error)}", file=sys.stderr)
        return EXIT_FAILED
    except ModuleNotFoundError as error:
        package = missing_package(error)
        if package is None:  # a module of ours: a bug, as below
            return internal_error(error)
        print(f"orchestrate: error: this needs the Python package {package}, which is not "
              f"installed here: pip install '{package}'", file=sys.stderr)
        return EXIT_FAILED
    except Exception as error:  # a bug of ours: still one line, the traceback on request
        return internal_error(error)


def internal_error(error):
    """A bug of ours: one line, or the traceback when TRACEBACK_VARIABLE is set."""
    if os.environ.get(TRACEBACK_VARIABLE):
        raise error
    print(f"orchestrate: error: internal error, {type(error).__name__}: {one_line(error)} "
          f"({TRACEBACK_VARIABLE}=1 shows where)", file=sys.stderr)
    return EXIT_FAILED


def command_named(argv):
    """The subcommand ``argv`` gives (its first word that is not an option of orchestrate's
    own), or None."""
    words = iter(argv)
    for word in words:
        if word in GLOBAL_OPTIONS_WITH_VALUE:
            next(words, None)
        elif not word.startswith("-"):
            return word if word in COMMANDS else None
    return None


class ArgumentParser(argparse.ArgumentParser):
    """argparse's parser, but a value that is a negative number in any spelling Python's
    float reads (-inf, -1e-3, -nan) is a value: argparse takes only -1 and -1.5 for numbers
    and the others for options (``--start-time -inf``: "expected one argument")."""

    def __init__(self, *arguments, **options):
        super().__init__(*arguments, **options)
        self._negative_number_matcher = re.compile(
            r"^-(inf(inity)?|nan|(\d+\.?\d*|\.\d+)(e[-+]?\d+)?)$", re.IGNORECASE)


def argument_parser(argv=()):
    """The parser of ``orchestrate``, with the arguments of the subcommand ``argv`` names
    (every subcommand is listed; only that one's module is imported)."""
    parser = ArgumentParser(prog="orchestrate", description=(
        "Co-simulate SSP systems of FMUs with fmpy (default: the installed application's "
        "default system, the AUV path-following one)."))
    parser.add_argument("--version", action="version", version=f"orchestrate {__version__}")
    parser.add_argument("--build-dir", metavar="DIR",
                        help="where FMUs, SSPs and the compiled kernel are built "
                             f"(default: {paths.build_dir()}; or set {paths.BUILD_DIR_VARIABLE})")
    commands = parser.add_subparsers(required=True, metavar="COMMAND", parser_class=ArgumentParser)
    chosen = command_named(argv)
    for name, what in COMMANDS.items():
        command = commands.add_parser(name, help=what)
        if name == chosen:
            import_module(f".{name}", __name__).add_arguments(command)
            # orchestrate's own options are taken after the subcommand too (orchestrate build
            # --build-dir DIR); SUPPRESS: not given there, the value before it stands
            command.add_argument("--build-dir", metavar="DIR", default=argparse.SUPPRESS,
                                 help=f"where FMUs, SSPs and the compiled kernel are built (default: "
                                      f"{paths.build_dir()})")
    return parser


