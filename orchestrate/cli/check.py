"""``orchestrate check``: the compliance suite on FMUs (orchestrate.check)."""

from ..check import DEFAULT_TIME_LIMIT, run_check
from ..check.registry import BEHAVIOUR


def add_arguments(check):
    """The arguments of ``orchestrate check``."""
    check.add_argument("fmus", nargs="+", metavar="FMU", help="FMI 2.0 or 3.0 co-simulation FMU")
    check.add_argument("--json", metavar="FILE", help="also write the report as JSON to FILE")
    check.add_argument("--time-limit", type=float, default=DEFAULT_TIME_LIMIT, metavar="S",
                       help=f"seconds per behaviour check before it counts as a hang "
                            f"(default {DEFAULT_TIME_LIMIT:g})")
    check.add_argument("--checks", metavar="NAME,...",
                       help="run only these behaviour checks (default: all): "
                            + ", ".join(check.slug for check in BEHAVIOUR))
    check.add_argument("--jobs", type=int, metavar="N",
                       help="check N FMUs at a time (default: one per core)")
    check.add_argument("--isolate", action="store_true",
                       help="make every check's FMI calls through the isolation worker, as orchestrate run "
                            "--isolate does (a crash, exit or hang in the FMU is named by the worker; the Model "
                            "Exchange checks skip); an FMU with only a Windows binary is checked so, under Wine, "
                            "without it")
    check.set_defaults(command=check_command)


def check_command(arguments):
    only = [name.strip() for name in arguments.checks.split(",")] if arguments.checks else None
    return min(255, run_check(arguments.fmus, arguments.json, arguments.time_limit, only, jobs=arguments.jobs,
                              isolate=arguments.isolate))
