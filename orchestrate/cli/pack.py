"""``orchestrate pack``: an .ssp archive for any FMUs, from the command line.

    orchestrate pack OUT.ssp --component plant=AuvPlant.fmu --component ctrl=Ctrl.fmu
        --connect plant.x=ctrl.x --connect ctrl.tau=plant.tau
        [--parameter SET:ELEMENT.VARIABLE=VALUE ...] [--stop-time S] [--step-size S]

The first parameter set named is the default. Everything is checked against the FMUs and
the SSP schemas before the archive is written (see ``orchestrate.ssp.writer``).
"""

from pathlib import Path

from ..errors import OrchestrateError
from ..master.model_exchange import INTERFACES
from ..overwrite import check_target
from ..ssp.pack import is_ssp_archive
from ..ssp.writer import SystemDescription, read_interface, value_from_text, write_ssp


#: pack's overwrite rule: OUT may be an earlier archive (a zip with an SSD), never another file
REPLACES_ONLY_ARCHIVES = "it is not an SSP archive, and pack replaces only an earlier one; remove it or " \
    "give another OUT"


def add_arguments(pack):
    """The arguments of ``orchestrate pack``."""
    pack.add_argument("output", help="the .ssp archive to write")
    pack.add_argument("--component", action="append", default=[], metavar="NAME=FMU", required=True,
                      help="a component and its FMU (repeat for each)")
    pack.add_argument("--connect", action="append", default=[], metavar="A.OUT=B.IN",
                      help="a connection from an output to an input (repeat for each)")
    pack.add_argument("--parameter", action="append", default=[], metavar="SET:ELEMENT.VARIABLE=VALUE",
                      help="a value in a named parameter set (the first set named is the default)")
    pack.add_argument("--implementation", action="append", default=[], metavar="NAME=ModelExchange",
                      help="the interface a component's FMU is used by (SSP 1.0's implementation: ModelExchange "
                           "or CoSimulation; default any: co-simulation where the FMU has it)")
    pack.add_argument("--name", help="system name (default: the archive's file name)")
    pack.add_argument("--start-time", type=float, default=0.0, metavar="S",
                      help="the DefaultExperiment's start time (default 0)")
    pack.add_argument("--stop-time", type=float, metavar="S",
                      help="the DefaultExperiment's stop time, a whole number of steps after the start")
    pack.add_argument("--step-size", type=float, metavar="S", help="communication step")
    pack.set_defaults(command=pack_command)


def pack_command(arguments):
    output = Path(arguments.output)
    components = dict(split_pair(text, "=", "--component", "NAME=FMU") for text in arguments.component)
    if len(components) != len(arguments.component):
        raise OrchestrateError("--component: two components have the same name")
    # before any FMU is read: an input, a device, a folder or a file of another kind at OUT
    check_target(output, components.values())
    may_replace = not output.exists() or is_ssp_archive(output)
    connections = [split_pair(text, "=", "--connect", "A.OUT=B.IN") for text in arguments.connect]
    interfaces = {}
    parameter_sets = {}
    for text in arguments.parameter:
        set_name, assignment = split_pair(text, ":", "--parameter", "SET:ELEMENT.VARIABLE=VALUE", keep_value=True)
        # a String value is kept as given, blanks included (value_from_text trims the others)
        target, value = split_pair(assignment, "=", "--parameter", "SET:ELEMENT.VARIABLE=VALUE", keep_value=True)
        element, _, variable = target.partition(".")
        if element not in components or not variable:
            raise OrchestrateError(f"--parameter {text}: '{target}' does not name a variable of a "
                                   f"component ({', '.join(components)})")
        if element not in interfaces:
            interfaces[element] = read_interface(components[element], element)
        parameter_sets.setdefault(set_name, {}).setdefault(element, {})[variable] = \
            value_from_text(interfaces[element], variable, value)
    implementations = dict(split_pair(text, "=", "--implementation", "NAME=ModelExchange")
                           for text in arguments.implementation)
    for element, implementation in implementations.items():
        if element not in components:
            raise OrchestrateError(f"--implementation {element}={implementation}: no component named '{element}' "
                                   f"({', '.join(components)})")
        if implementation not in INTERFACES:
            raise OrchestrateError(f"--implementation {element}={implementation}: give {' or '.join(INTERFACES)}")
    system = SystemDescription(name=arguments.name or output.stem, components=components,
                               connections=connections, parameter_sets=parameter_sets,
                               start_time=arguments.start_time, stop_time=arguments.stop_time,
                               step_size=arguments.step_size, implementations=implementations)
    print(write_ssp(system, output, may_replace, REPLACES_ONLY_ARCHIVES))
    return 0


def split_pair(text, separator, option, form, keep_value=False):
    left, found, right = text.partition(separator)
    if not found or not left.strip() or not (right if keep_value else right.strip()):
        raise OrchestrateError(f"{option} {text}: expected {form}")
    return left.strip(), right if keep_value else right.strip()
