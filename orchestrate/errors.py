"""The one exception type the command line turns into a one-line message and exit code."""


class OrchestrateError(Exception):
    """A failure the user can act on: bad input, a refused FMU call, a diverging loop.

    The message is one line and names what failed (file, FMU, variable, time, expected).
    """
