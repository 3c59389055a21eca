"""The one exception type the command line turns into a one-line message and exit code."""

import difflib
import importlib
import re
import sys

#: The pip requirement of each optional module the package imports where a command needs it
#: (pyproject.toml's extras: parquet, sweep).
OPTIONAL_PACKAGES = {"pyarrow": "pyarrow", "dask": "dask[distributed]", "distributed": "dask[distributed]",
                     "tqdm": "tqdm", "yaml": "pyyaml"}


class OrchestrateError(Exception):
    """A failure the user can act on: bad input, a refused FMU call, a diverging loop.

    The message is one line and names what failed (file, FMU, variable, time, expected).
    """


def warn(message):
    """Say on stderr, in one line, what was done about something that was wrong and is
    not an error (a torn results file read up to its last whole part, say)."""
    print(f"orchestrate: warning: {one_line(message)}", file=sys.stderr)


#: Above this many candidates a mistyped name gets no "did you mean": the comparison costs
#: a fraction of a millisecond per candidate, and a message must come at once.
MOST_SUGGESTION_CANDIDATES = 20000


def did_you_mean(name, candidates):
    """" (did you mean 'x'?)" for the candidates closest to a mistyped ``name``, or ""."""
    candidates = list(candidates)
    if len(candidates) > MOST_SUGGESTION_CANDIDATES:
        return ""
    close = difflib.get_close_matches(name, candidates, n=3, cutoff=0.6)
    return f" (did you mean {' or '.join(repr(c) for c in close)}?)" if close else ""


def listed(items, limit=8, separator="; "):
    """``items`` joined by ``separator``, at most ``limit`` of them and then how many more:
    a message stays one readable line however many variables or columns it is about."""
    items = [str(item) for item in items]
    shown = separator.join(items[:limit])
    return shown if len(items) <= limit else f"{shown}{separator}and {len(items) - limit} more"


#: Control characters other than the blanks one_line folds: shown escaped (\x1b), so that a
#: name holding them cannot move the cursor, clear the terminal or hide text in a message.
CONTROL_CHARACTERS = re.compile(r"[\x00-\x08\x0b\x0c\x0e-\x1f\x7f-\x9f]")


def show_warning(message, category, filename, lineno, file=None, line=None):
    """``warnings.showwarning`` for the command line: a library's warning (numpy's,
    matplotlib's) as one ``orchestrate: warning:`` line, without the library's source line."""
    warn(f"{category.__name__}: {message}")


def one_line(error):
    """An exception's (or a text's) message on one line, for a row or a one-line report:
    line breaks and tabs folded into single blanks, other control characters escaped."""
    text = CONTROL_CHARACTERS.sub(lambda match: f"\\x{ord(match.group()):02x}", str(error))
    return " ".join(text.split()) or type(error).__name__


def missing_package(error):
    """The pip requirement that a ModuleNotFoundError says is missing, when it is one of the
    optional packages (OPTIONAL_PACKAGES); else None: a module of ours missing is a bug."""
    top = (error.name or "").split(".")[0]
    return OPTIONAL_PACKAGES.get(top)


def require_modules(modules, what, extra):
    """Import ``modules`` (dotted names) up front, so that a command which needs optional
    packages says so before it starts, all of them at once, with the pip line; raises
    OrchestrateError."""
    missing = {}  # the requirements, each once, in the order found
    for module in modules:
        try:
            importlib.import_module(module)
        except ModuleNotFoundError as error:
            missing[missing_package(error) or module] = None
    if missing:
        raise OrchestrateError(f"{what} needs {', '.join(missing)}, not installed here: "
                               f"pip install 'auv-cosim[{extra}]' (or pip install {' '.join(missing)})")
