"""The one exception type the command line turns into a one-line message and exit code."""


class OrchestrateError(Exception):
    """A failure the user can act on: bad input, a refused FMU call, a diverging loop.

    The message is one line and names what failed (file, FMU, variable, time, expected).
    """


def one_line(error):
    """An exception's (or a text's) message on one line, for a row or a one-line report."""
    return " ".join(str(error).split()) or type(error).__name__
