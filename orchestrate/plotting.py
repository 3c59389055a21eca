"""Figures of any system's results (matplotlib, Agg): a time plot of chosen variables, and
the helpers every figure uses.

A long series is drawn decimated (``drawn``): per bucket of consecutive samples, a bucket
being much narrower than a pixel of the axes, its first and last sample and those where each
coordinate has its minimum and its maximum, in order. What a pixel column shows of the full
series (its extent, the line's ends) is what it shows of the decimated one, at a fraction of
the drawing time: matplotlib's cost grows with the points (the legend's placement, limits,
the path itself)."""

import os
import re
import sys
import threading
import traceback
from pathlib import Path

import numpy as np

from . import interrupts
from .overwrite import replacing

#: Buckets per series: a few per pixel of the widest axes drawn (1430 px).
BUCKETS = 2000


def pyplot():
    import matplotlib  # imported when a figure is drawn, not when a run starts
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def import_in_background():
    """Import matplotlib in a thread now (a run whose figures will be drawn starts it while
    its FMUs step in C, which lets the thread have the interpreter); best effort: a failure
    here is left for ``pyplot()`` to meet again."""
    def load():
        try:
            pyplot()
        except Exception:  # noqa: BLE001 (the figures' own call reports it)
            pass
    thread = threading.Thread(target=load, name="import matplotlib", daemon=True)
    thread.start()
    return thread


def draw_in_parallel(drawings):
    """Draw the figures ``drawings`` ([(draw, target)]: ``draw(target)`` draws and saves one
    figure), a share of them in this process and the others in forked children, one per
    further core (POSIX; elsewhere, or with one core, all here). A child that fails prints
    its error and its share is drawn here again. SIGINT or SIGTERM inside
    ``interrupts.deferred`` stops every process between figures, so each figure is whole
    or absent. The targets drawn, as Paths, in the order given."""
    drawings = [(draw, Path(target)) for draw, target in drawings]
    processes = min(len(drawings), os.cpu_count() or 1) if hasattr(os, "fork") else 1
    shares = [drawings[k::processes] for k in range(max(processes, 1))]
    children, drawn = {}, set()
    if processes > 1:
        pyplot()  # imported once, before the children are forked
        sys.stdout.flush()
        sys.stderr.flush()
        for share in shares[1:]:
            pid = os.fork()
            if pid == 0:  # the child: draw its share, leave without the parent's exit handlers
                status = 1
                try:
                    status = 0 if len(draw_share(share)) == len(share) else INTERRUPTED_STATUS
                except (KeyboardInterrupt, interrupts.Interrupted):  # a signal, not a failure
                    status = INTERRUPTED_STATUS
                except BaseException:  # noqa: BLE001 (reported; the parent draws the share again)
                    traceback.print_exc()
                finally:
                    sys.stderr.flush()
                    os._exit(status)
            children[pid] = share
    drawn.update(draw_share(shares[0]))
    for pid, share in children.items():
        status = os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1])
        if status == 0:
            drawn.update(target for _, target in share)
        elif status == INTERRUPTED_STATUS or interrupts.pending() is not None:
            # stopped between figures: those it finished are whole
            drawn.update(target for _, target in share if target.exists())
        else:
            drawn.update(draw_share(share))
    return [target for _, target in drawings if target in drawn]


#: The exit status of a child of draw_in_parallel that a signal stopped.
INTERRUPTED_STATUS = 3


def draw_share(share):
    """Draw ``share`` ([(draw, target)]) until a signal is pending; the targets drawn."""
    drawn = []
    for draw, target in share:
        if interrupts.pending() is not None:
            break
        draw(target)
        drawn.append(target)
    return drawn


def decimated(*coordinates, buckets=None):
    """The indices of the samples to draw of a curve given by ``coordinates`` (arrays of one
    length: t and y of a time series, or x, y, z of a path): per bucket of consecutive
    samples its first and last and where each coordinate has its minimum and maximum, in
    increasing order. Every sample when there are few, or when one is NaN or infinite (a gap
    matplotlib draws as such)."""
    coordinates = [np.asarray(values, dtype=float) for values in coordinates]
    count = len(coordinates[0])
    size = -(-count // (buckets or BUCKETS))
    if size <= 2 or not all(np.isfinite(values).all() for values in coordinates):
        return np.arange(count)
    starts = np.arange(0, count, size)
    chosen = [starts, np.minimum(starts + size - 1, count - 1)]
    whole = count // size * size
    for values in coordinates:
        blocks = values[:whole].reshape(-1, size)
        chosen += [starts[:len(blocks)] + blocks.argmin(axis=1), starts[:len(blocks)] + blocks.argmax(axis=1)]
        if whole < count:
            chosen += [[whole + values[whole:].argmin()], [whole + values[whole:].argmax()]]
    return np.unique(np.concatenate(chosen))


def drawn(*coordinates, buckets=None):
    """``coordinates`` decimated for drawing (see ``decimated``): the same arrays, shorter."""
    keep = decimated(*coordinates, buckets=buckets)
    return tuple(np.asarray(values)[keep] for values in coordinates)


#: zlib's fastest level: the same pixels as the default level, a tenth of the figures' time
#: saved for files some 10 % larger
PNG_OPTIONS = {"compress_level": 1}


#: The PNGs' resolution, pixels per inch.
DPI = 110
#: The mark of a quantity without a unit (dimensionless, or none declared: FMI's "1" or no
#: unit attribute) on an axis or a colour bar: ``name [-]``.
DIMENSIONLESS = "-"


#: Exponent digits as a figure shows them: "m2" is drawn m².
SUPERSCRIPTS = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def display_unit(unit):
    """An FMI unit name as every figure writes it: the product dot as a middle dot and
    exponents raised ("N.m/s" -> "N·m/s", "N2.m2.s" -> "N²·m²·s"), so one quantity reads
    the same in every figure whichever FMU or metric it came from."""
    raised = re.sub(r"(?<=[A-Za-z)])-?\d+", lambda match: match.group().translate(SUPERSCRIPTS), unit)
    return raised.replace(".", "·")


def axis_label(name, unit):
    """``name [unit]`` in the figures' unit style (display_unit), ``name [-]`` where ``unit``
    is None, empty or FMI's "1"."""
    return f"{name} [{display_unit(unit) if unit not in (None, '', '1') else DIMENSIONLESS}]"


#: Room left of a panel, inches, for y tick labels of up to seven characters ("-0.0015")
#: and the y label: a figure's left margin, and the gap between its columns (plus a little).
Y_LABEL_ROOM = 1.05


def fixed_layout(figure, left=Y_LABEL_ROOM, right=0.25, bottom=0.55, top=0.4, wgap=0.0, hgap=0.0):
    """Place the figure's grid of subplots with margins and gaps between panels given in
    inches: room made for the tick labels and axis labels each figure has, fixed rather than
    measured (tight_layout measures every text of the figure before it is drawn, a fifth of
    the drawing time of the AUV figures). tests/test_figure_layout.py draws every figure and
    checks that its texts neither overlap nor leave the canvas."""
    width, height = figure.get_size_inches()
    rows, columns = next(axes.get_subplotspec().get_gridspec().get_geometry() for axes in figure.axes
                         if axes.get_subplotspec() is not None)
    panel_width = (width - left - right - (columns - 1) * wgap) / columns
    panel_height = (height - bottom - top - (rows - 1) * hgap) / rows
    figure.subplots_adjust(left=left / width, right=1 - right / width, bottom=bottom / height,
                           top=1 - top / height, wspace=wgap / panel_width, hspace=hgap / panel_height)


def save(figure, target, inputs=()):
    """Write ``figure`` (laid out by its maker, e.g. ``fixed_layout``) to ``target`` as a PNG,
    by orchestrate.overwrite's rule: an earlier file there is replaced, never one of the
    command's ``inputs`` nor what is not a regular file."""
    try:
        with replacing(target, inputs) as scratch:
            figure.savefig(scratch, format="png", dpi=DPI, pil_kwargs=PNG_OPTIONS)
    finally:
        pyplot().close(figure)
    return Path(target)


def time_plot(result, names, target, inputs=()):
    """One time plot of ``names`` (a subplot each, the unit on its axis) written to ``target``
    (never over one of ``inputs``: ``save``)."""
    plt = pyplot()
    columns = [result.resolve(name) for name in names]
    figure, axes = plt.subplots(len(columns), 1, figsize=(9, 2.2 * len(columns) + 1), sharex=True,
                                squeeze=False)
    for axis, column in zip(axes[:, 0], columns):
        axis.plot(*drawn(result.time, result[column]), linewidth=1)
        axis.set_ylabel(axis_label(column, result.units.get(column)))
        axis.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    fixed_layout(figure, hgap=0.15, top=0.25)
    return save(figure, target, inputs)
