"""``orchestrate serve``: one FMU served over TCP to a master's run elsewhere
(orchestrate.master.isolation.remote, the isolation worker listening)."""

import sys

from .. import interrupts
from ..master.isolation.server import serve


def add_arguments(command):
    """The arguments of ``orchestrate serve``."""
    command.add_argument("fmu", metavar="FMU", help="the FMI 2.0 or 3.0 co-simulation FMU to serve")
    command.add_argument("--listen", default="127.0.0.1:0", metavar="HOST:PORT",
                         help="the address to listen on (default 127.0.0.1:0: the loopback, any free port, "
                              "printed); another than the loopback needs --allow-remote and --token-file")
    command.add_argument("--allow-remote", action="store_true",
                         help="allow --listen on an address other machines reach (with --token-file)")
    command.add_argument("--token-file", metavar="FILE",
                         help="a shared secret on the file's first line that every master must present "
                              "(orchestrate run --remote-token-file); required with --allow-remote")
    command.add_argument("--once", action="store_true",
                         help="end when the first master served has gone (default: serve the next)")
    command.set_defaults(command=serve_command)


def serve_command(arguments):
    print(f"orchestrate serve: {arguments.fmu}, one master at a time; Ctrl-C stops", flush=True)
    try:
        status = serve(arguments.fmu, arguments.listen, arguments.allow_remote, arguments.token_file,
                       arguments.once)
    except KeyboardInterrupt:  # Ctrl-C is how a server is meant to stop
        interrupts.acknowledge()
        print("orchestrate serve: stopped", file=sys.stderr)
        return 0
    return 0 if status == 0 else 1
