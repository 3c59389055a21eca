"""``orchestrate plot``: a time plot of variables of a results file."""

import hashlib
import re
from pathlib import Path

from ..errors import OrchestrateError
from ..overwrite import check_target
from ..plotting import time_plot
from ..results import load_result
from ..results.files import sidecar_path


def add_arguments(plot):
    """The arguments of ``orchestrate plot``."""
    plot.add_argument("results", help="results.csv or results.parquet")
    plot.add_argument("variables", nargs="+", metavar="VAR",
                      help="component.variable, or a variable name only one component has; several "
                           "as words or a comma list (plant.x,plant.y), as run --variables takes them")
    plot.add_argument("--output", metavar="PNG", help="the PNG file to write (.png is added if the name "
                      "has no suffix; default: <results>_<VAR>.png beside the results)")
    plot.set_defaults(command=plot_command)


def plot_command(arguments):
    results_file = Path(arguments.results)
    arguments.variables = [name for word in arguments.variables for name in word.split(",") if name]
    inputs = (results_file, sidecar_path(results_file))
    if arguments.output:  # refused before the results are read
        target = png_path(arguments.output)
        if not target.parent.is_dir():
            raise OrchestrateError(f"cannot write {target}: there is no folder {target.parent} (make it first, "
                                   "or give --output a path in one)")
        check_target(target, inputs)
    result = load_result(results_file)
    target = png_path(arguments.output) if arguments.output else \
        results_file.with_name(f"{results_file.stem}_{file_stem(arguments.variables)}.png")
    print(time_plot(result, arguments.variables, target, inputs))
    return 0


def png_path(name):
    """``name`` with .png added if it has another suffix (matplotlib would add it anyway:
    the name printed is the one written)."""
    target = Path(name)
    return target if target.suffix.lower() == ".png" else target.with_name(target.name + ".png")


def file_stem(names):
    """The default file name's part for the plotted ``names``: each name with its dots as
    ``-`` (``plant.x``: ``plant-x``), and a name holding a ``-`` or a character other than
    letters, digits, ``_`` and ``.`` as its harmless characters and a short hash of the
    whole name, so that no two columns (``a|b``, ``a\\b``, ``a-b``, ``a.b``) share a file."""
    parts = []
    for name in names:
        kept = name.replace(".", "-")
        if not re.fullmatch(r"[A-Za-z0-9_.]+", name):
            digest = hashlib.sha256(name.encode("utf-8", "surrogatepass")).hexdigest()[:8]
            kept = f"{re.sub(r'[^A-Za-z0-9_-]+', '-', name)[:60]}-{digest}"
        parts.append(kept)
    return "_".join(parts)[:200]
