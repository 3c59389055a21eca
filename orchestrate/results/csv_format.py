"""Blocks of doubles as CSV text, each value as ``repr`` writes it (the shortest decimal that
reads back as exactly that double), in compiled code: csv_format.c, built at first use
(orchestrate.compiled). Without a C compiler, or for the rare value the C code cannot
certify, ``repr`` itself writes the value: the text is the same either way.

The C code scales each double by a power of ten through a 128-bit multiplier per binary
exponent; the multipliers are computed here with Python's exact integers."""

import ctypes
import math
import os
import threading
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from .. import compiled

SOURCE = Path(__file__).resolve().parent / "csv_format.c"
FLAGS = ("-std=gnu99", "-Wall", "-Wextra", "-O2", "-fPIC", "-shared")
#: the longest value ("-2.2250738585072014e-308") and its separator
CHARACTERS_PER_VALUE = 25

_table = None


def multiplier_table():
    """Per biased exponent E (0 .. 2046; e = max(E, 1) - 1075 the exponent of the integer
    significand): the decimal exponent q with 10^(q+2) <= 2^e < 10^(q+3), and
    M = floor(2^(e-2) 10^-q 2^s) with 2^127 <= M < 2^128, as (M high, M low, s | exact << 8,
    q) 64-bit words; exact: whether M is that product exactly."""
    words = []
    for biased in range(2047):
        e = max(biased, 1) - 1075
        q = math.floor(e * math.log10(2.0)) - 2

        def at_most_power_of_two(k):  # 10^k <= 2^e, in integers
            return 10 ** max(k, 0) * 2 ** max(-e, 0) <= 2 ** max(e, 0) * 10 ** max(-k, 0)
        while not at_most_power_of_two(q + 2):  # the float estimate, made exact
            q -= 1
        while at_most_power_of_two(q + 3):
            q += 1
        # 2^(e-2) 10^-q = numerator / denominator
        twos = e - 2 - q
        numerator = 2 ** max(twos, 0) * 5 ** max(-q, 0)
        denominator = 2 ** max(-twos, 0) * 5 ** max(q, 0)
        s = 127 - (numerator.bit_length() - denominator.bit_length())
        while (numerator << s) >= denominator << 128:
            s -= 1
        while (numerator << s) < denominator << 127:
            s += 1
        multiplier, remainder = divmod(numerator << s, denominator)
        words += [multiplier >> 64, multiplier & (2 ** 64 - 1), s | (remainder == 0) << 8, q % 2 ** 64]
    return (ctypes.c_uint64 * len(words))(*words)


def build():
    """Compile csv_format.c (unless built already); the library's path."""
    return compiled.build(SOURCE, FLAGS)


def declare(loaded):
    global _table
    _table = multiplier_table()  # kept here: the library only points at it
    loaded.csv_format_set_table(_table)
    function = loaded.csv_format_values
    function.argtypes = [ctypes.c_void_p, ctypes.c_longlong, ctypes.c_int, ctypes.c_int,
                         ctypes.c_void_p, ctypes.POINTER(ctypes.c_longlong)]
    function.restype = ctypes.c_longlong


LIBRARY = compiled.Library(lambda: build(), "CSV formatter", declare)


def library():
    """The loaded formatter, or None (``unavailable_reason()`` says why)."""
    return LIBRARY.get()


def unavailable_reason():
    return LIBRARY.unavailable_reason()


def format_rows(block):
    """The CSV lines (bytes, each ending in a newline) of ``block``, a 2-D array of doubles.
    A large block is cut at row boundaries into one share per core, formatted side by side
    (the C code runs without the interpreter's lock)."""
    values = np.ascontiguousarray(block, dtype=np.float64).reshape(-1)
    columns = block.shape[1] if block.ndim == 2 else 1
    formatter = library()
    if formatter is None:
        return "".join(",".join(map(repr, row)) + "\n"
                       for row in values.reshape(-1, columns).tolist()).encode("ascii")
    rows = len(values) // columns
    shares = min(os.cpu_count() or 1, rows * columns // SHARE_VALUES)
    if shares <= 1:
        return format_values(formatter, values, columns)
    bounds = [columns * (rows * k // shares) for k in range(shares + 1)]
    parts = executor().map(lambda k: format_values(formatter, values[bounds[k]:bounds[k + 1]], columns),
                           range(shares))
    return b"".join(parts)


#: Values below which a block is formatted in one piece (a thread's hand-over costs more).
SHARE_VALUES = 8192
_executor = None


def executor():
    global _executor
    if _executor is None:
        _executor = ThreadPoolExecutor(max_workers=os.cpu_count() or 1, thread_name_prefix="csv_format")
    return _executor


_buffers = threading.local()


def scratch_buffer(size):
    """This thread's output buffer, at least ``size`` bytes: kept from block to block (fresh
    pages for every block would cost more than the formatting)."""
    buffer = getattr(_buffers, "buffer", None)
    if buffer is None or len(buffer) < size:
        buffer = _buffers.buffer = np.empty(size, dtype=np.uint8)
    return buffer


def format_values(formatter, values, columns):
    """The CSV text of whole rows ``values`` (flat), by the C code and repr where it stops."""
    out = scratch_buffer(CHARACTERS_PER_VALUE * len(values))
    pieces, first, done = [], 0, ctypes.c_longlong()
    while first < len(values):
        written = formatter.csv_format_values(values[first:].ctypes.data, len(values) - first, columns,
                                              first % columns, out.ctypes.data, ctypes.byref(done))
        pieces.append(out[:written].tobytes())
        first += done.value
        if first < len(values):  # a value the C code could not certify: repr writes it
            pieces.append((repr(float(values[first])) + ("\n" if first % columns == columns - 1 else ","))
                          .encode("ascii"))
            first += 1
    return b"".join(pieces)
