"""Results of a run: rows streamed to CSV (default) or Parquet, and a JSON sidecar.

Rows are gathered in a fixed block and written out whenever it is full and when the writer
is closed, so a run that stops at t = T leaves every row up to T on disk. CSV values are
written with ``repr``: they read back as exactly the doubles the FMUs returned.
"""

import json
import os
import platform
import sys
from pathlib import Path

import numpy as np

from .errors import OrchestrateError

FORMATS = ("csv", "parquet")
BLOCK_ROWS = 1000


def results_path(directory, format_name):
    return Path(directory) / f"results.{format_name}"


def sidecar_path(results_file):
    return Path(results_file).with_suffix(".json")


class ResultWriter:
    """Append rows of (time, the values of some ctypes arrays) and stream them to a file."""

    def __init__(self, path, format_name="csv"):
        if format_name not in FORMATS:
            raise OrchestrateError(f"unknown result format '{format_name}' (choose from {', '.join(FORMATS)})")
        if format_name == "parquet":
            try:
                import pyarrow  # noqa: F401  (checked here so the error comes before the run)
            except ImportError:
                raise OrchestrateError("--format parquet needs pyarrow: pip install pyarrow") from None
        self.path = Path(path)
        self.format = format_name
        self.columns = None
        self.rows_written = 0
        self._file = None
        self._parquet = None

    def start(self, columns, arrays):
        """Fix the columns ("time" first, then one per value) and the arrays read per row."""
        self.columns = ["time"] + list(columns)
        self._views = [np.ctypeslib.as_array(array) for array in arrays]
        self._slices = []
        offset = 1
        for view in self._views:
            self._slices.append(slice(offset, offset + len(view)))
            offset += len(view)
        if offset != len(self.columns):
            raise ValueError("columns and arrays do not match")
        self._block = np.empty((BLOCK_ROWS, offset))
        self._filled = 0
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if self.format == "csv":
            self._file = open(self.path, "w", encoding="utf-8", newline="\n")
            self._file.write(",".join(self.columns) + "\n")
            self._file.flush()

    def append(self, time):
        row = self._block[self._filled]
        row[0] = time
        for view, columns in zip(self._views, self._slices):
            row[columns] = view
        self._filled += 1
        if self._filled == BLOCK_ROWS:
            self.flush()

    def append_rows(self, rows):
        """Append whole rows (a 2-D array: time, then the values in ``start``'s order), as
        the compiled loop makes them."""
        done = 0
        while done < len(rows):
            count = min(len(rows) - done, BLOCK_ROWS - self._filled)
            self._block[self._filled:self._filled + count] = rows[done:done + count]
            self._filled += count
            done += count
            if self._filled == BLOCK_ROWS:
                self.flush()

    def flush(self):
        if self.columns is None or self._filled == 0:
            return
        block = self._block[:self._filled]
        if self.format == "csv":
            self._file.write("".join(",".join(map(repr, row)) + "\n" for row in block.tolist()))
            self._file.flush()
        else:
            self._write_parquet(block)
        self.rows_written += self._filled
        self._filled = 0

    def _write_parquet(self, block):
        import pyarrow as pa
        import pyarrow.parquet as pq
        table = pa.table({name: block[:, i] for i, name in enumerate(self.columns)})
        if self._parquet is None:
            self._parquet = pq.ParquetWriter(self.path, table.schema)
        self._parquet.write_table(table)

    def close(self):
        self.flush()
        if self._file is not None:
            self._file.close()
            self._file = None
        if self._parquet is not None:
            self._parquet.close()
            self._parquet = None


def read_results(path):
    """(columns, 2-D array) of a results file written by ResultWriter."""
    path = Path(path)
    if not path.is_file():
        raise OrchestrateError(f"{path}: no such results file")
    if path.suffix == ".parquet":
        import pyarrow.parquet as pq
        table = pq.read_table(path)
        return list(table.column_names), np.column_stack([table[c].to_numpy() for c in table.column_names])
    with open(path, encoding="utf-8") as file:
        header = file.readline().strip()
        if not header:
            raise OrchestrateError(f"{path}: empty results file")
        columns = header.split(",")
        try:
            data = np.loadtxt(file, delimiter=",", ndmin=2)
        except ValueError as error:
            raise OrchestrateError(f"{path}: not a results table: {error}") from None
    if data.size == 0:
        data = np.empty((0, len(columns)))
    return columns, data


def tool_versions():
    import fmpy
    from . import __version__
    versions = {"orchestrate": __version__, "fmpy": fmpy.__version__, "numpy": np.__version__,
                "python": sys.version.split()[0], "platform": platform.platform()}
    try:
        import pythonfmu
        versions["pythonfmu"] = pythonfmu.__version__
    except ImportError:
        pass
    return versions


def write_sidecar(path, info):
    """Write the run's JSON sidecar atomically (a reader never sees half of it)."""
    path = Path(path)
    scratch = path.with_suffix(".json.tmp")
    scratch.write_text(json.dumps(info, indent=2, allow_nan=False, default=str) + "\n", encoding="utf-8")
    os.replace(scratch, path)
