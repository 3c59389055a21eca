"""Where a run's rows go: one writer protocol, ``RowWriter``, and its kinds.

The master calls ``start(columns, arrays, types)`` once (the column names after "time", the
ctypes arrays whose current values make a row, and each column's type: "Real", "Integer",
"Boolean" or "String"), then ``append(time)`` for each row it
records (the Python loop) or ``append_rows(rows)`` with whole rows (the compiled loop), and
``close()`` at the end, after a failure too. Rows are gathered in a fixed block and handed
to ``write_block`` whenever it is full and at ``close``, so a run that stops at t = T has
every row up to T in the writer. Rows are doubles (the master refuses an integer a double
would round); a String cell holds the index of its text in ``strings`` (each distinct text
kept once, ``text_id``). Each writer gives a column back its type: CSV writes an Integer as
an integer, a Boolean as true / false and a String as a quoted text (csv_header), Parquet
stores int64, bool and UTF-8 columns.
"""

import ctypes
import zlib
from abc import ABC, abstractmethod
from pathlib import Path

import numpy as np

from ..errors import OrchestrateError
from .csv_format import format_rows
from .csv_header import header_line, text_cell
from .parquet import GROUP_ROWS, StreamingParquetFile, truncate_quietly, write_fully

BLOCK_ROWS = 1000


class RowWriter(ABC):
    """The base of every result writer; a subclass says what to do with a block of rows."""

    columns = None           # "time" and the recorded variables, once started
    types = None             # each column's type: "Real", "Integer", "Boolean" or "String"
    strings = None           # the texts a String cell's index points into
    rows_written = 0
    rows_in_file = 0         # a file writer's: the rows its file holds, whole, on disk
    on_rows_in_file = None   # called with rows_in_file when it grows

    def start(self, columns, arrays, types=None):
        """Fix the columns ("time" first, then one per value), the arrays read per row and
        the columns' types (default: all Real)."""
        self.columns = ["time", *columns]
        self.types = ["Real", *(types if types is not None else ["Real"] * len(columns))]
        if len(self.types) != len(self.columns):
            raise ValueError(f"{len(self.columns) - 1} columns for {len(self.types) - 1} types")
        self._views, self._slices, self._texts, offset = [], [], [], 1
        for array in arrays:
            columns = slice(offset, offset + len(array))
            if getattr(array, "_type_", None) is ctypes.c_char_p:  # String values: their texts
                self._texts.append((array, columns))
            else:
                self._views.append(np.ctypeslib.as_array(array))
                self._slices.append(columns)
            offset += len(array)
        if offset != len(self.columns):
            raise ValueError(f"{len(self.columns) - 1} columns for {offset - 1} values")
        self.strings, self._string_index = [], {}
        if self._texts:  # the rows of a run without texts pay nothing for them
            self.append = self._append_with_texts
        self._block = np.empty((BLOCK_ROWS, offset))
        self._filled = 0
        self.open()

    def text_id(self, text):
        """The index of ``text`` in ``strings`` (added the first time it comes)."""
        index = self._string_index.get(text)
        if index is None:
            index = self._string_index[text] = len(self.strings)
            self.strings.append(text)
        return index

    def append(self, time):
        """One row: ``time`` and the arrays' values now."""
        row = self._block[self._filled]
        row[0] = time
        for view, columns in zip(self._views, self._slices):
            row[columns] = view
        self._filled += 1
        if self._filled == BLOCK_ROWS:
            self.flush()

    def _append_with_texts(self, time):
        """``append`` where String columns are: their cells get their texts' indices first."""
        row = self._block[self._filled]
        for texts, columns in self._texts:  # UTF-8: the master checked each when it got it
            row[columns] = [self.text_id(text.decode("utf-8")) for text in texts]
        RowWriter.append(self, time)

    def append_rows(self, rows):
        """Whole rows (a 2-D array: time, then the values in ``start``'s order)."""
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
        self.write_block(self._block[:self._filled])
        self.rows_written += self._filled
        self._filled = 0

    def close(self):
        """Write what is gathered and finish (idempotent; a writer never started writes nothing);
        finished even when the last write fails."""
        try:
            if self.columns is not None:
                self.flush()
        finally:
            self.finish()

    @property
    def rows_stored(self):
        """The rows a reader finds in what this writer wrote: each block is written whole
        or not at all (a file writer takes a failed write back)."""
        return self.rows_written

    def open(self):
        """Called once the columns are known."""

    def file_holds(self, rows):
        """A file writer's file now holds ``rows`` rows, whole, on disk."""
        self.rows_in_file = rows
        if self.on_rows_in_file is not None:
            self.on_rows_in_file(self.rows_in_file)

    @abstractmethod
    def write_block(self, block):
        """Take the rows of ``block`` (a view: copy what you keep)."""

    def finish(self):
        """Called by ``close`` after the last block."""

    def record(self):
        """After ``close``: what the sidecar records of the file written (``results_file``),
        for its readers to check it against; None: nothing to check."""
        return None


class DiscardingWriter(RowWriter):
    """Keeps nothing: the loop without result I/O (benchmarks)."""

    def write_block(self, block):
        pass


class MemoryWriter(RowWriter):
    """Keeps every row in memory; ``keep`` names the columns to store (default all: the
    others are read by the master but dropped, to save memory on long runs)."""

    def __init__(self, keep=None):
        self.keep = list(keep) if keep is not None else None
        self._blocks = []

    def open(self):
        if self.keep is None:
            self._indices = slice(None)
            return
        wanted = ["time", *self.keep]
        missing = [name for name in wanted if name not in self.columns]
        if missing:
            raise OrchestrateError(f"the run records no {', '.join(missing)}")
        self._indices = [self.columns.index(name) for name in wanted]
        self.kept_columns = wanted

    def write_block(self, block):
        self._blocks.append(block[:, self._indices].copy())

    @property
    def names(self):
        """The columns kept."""
        return self.columns if self.keep is None else self.kept_columns

    def data(self):
        """The rows kept, a 2-D array."""
        if not self._blocks:
            return np.empty((0, 0 if self.columns is None else len(self.names)))
        if len(self._blocks) > 1:
            self._blocks = [np.concatenate(self._blocks)]
        return self._blocks[0]

    def table(self):
        """{column: array} of the rows kept (a String column's texts as an object array)."""
        data, texts = self.data(), self.texts()
        return {name: texts[name] if name in texts else data[:, i] for i, name in enumerate(self.names)}

    def texts(self):
        """{column: object array of its texts} of the String columns kept."""
        if self.columns is None or "String" not in self.types:
            return {}
        kept = range(len(self.columns)) if self.keep is None else self._indices  # column of each kept
        data = self.data()
        return {name: np.array([self.strings[int(index)] for index in data[:, i]], dtype=object)
                for i, (name, column) in enumerate(zip(self.names, kept)) if self.types[column] == "String"}


class CsvWriter(RowWriter):
    """A CSV file: a header line (names quoted where they need it, csv_header), then one
    line per row. A Real value is written as ``repr`` writes it, by compiled code
    (csv_format): it reads back as exactly the double the FMU returned. Each write's end,
    rows so far and CRC-32 go into ``record`` for the sidecar, so a reader can tell a
    damaged file and where it is damaged."""

    def __init__(self, path):
        self.path = Path(path)
        self._file = None
        self._blocks = None

    def open(self):
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "wb", buffering=0)  # each write reaches the file, or fails here
        self._blocks, self._end = [], 0
        self._write(header_line(self.columns).encode("utf-8"), 0)

    def _write(self, data, rows):
        """Append ``data``, which ends the file's first ``rows`` rows, whole; or (a full disk)
        cut the file back to its last whole write and raise, so that it never ends in part
        of a row and its record stays true (none if even the cut failed)."""
        try:
            write_fully(self._file, data)
        except OSError:
            if not truncate_quietly(self._file, self._end):
                self._blocks = None
            raise
        if self._blocks is not None:
            self._end += len(data)
            self._blocks.append(f"{self._end} {rows} {zlib.crc32(data)}")
        self.file_holds(rows)

    def open_formats(self):
        """One formatting function per column, by its type."""
        strings = self.strings
        by_type = {"Real": repr, "Integer": lambda value: str(int(value)),
                   "Boolean": lambda value: "true" if value else "false",
                   "String": lambda value: text_cell(strings[int(value)])}
        return [by_type[column_type] for column_type in self.types]

    def write_block(self, block):
        if all(column_type == "Real" for column_type in self.types):
            self._write(format_rows(block), self.rows_written + len(block))
        else:
            formats = self.open_formats()
            lines = (",".join(f(value) for f, value in zip(formats, row)) for row in block.tolist())
            self._write("".join(line + "\n" for line in lines).encode("utf-8"), self.rows_written + len(block))

    def finish(self):
        if self._file is not None:
            self._file.close()
            self._file = None

    def record(self):
        """What the sidecar says of the finished file: its name, rows and, per write, "the
        byte it ends at, the rows up to there, the CRC-32 of its bytes" (one line each in
        the sidecar; None when a write failed: what is on disk is then not known)."""
        if self._blocks is None:
            return None
        return {"name": self.path.name, "rows": self.rows_written, "blocks": self._blocks}


class ParquetWriter(RowWriter):
    """A Parquet file streamed in row groups of parquet.GROUP_ROWS rows, each followed by a
    footer (results/parquet.py): a run killed mid-way leaves every finished group readable;
    each page carries its CRC-32. Written without pyarrow; reading it back needs pyarrow."""

    def __init__(self, path):
        self.path = Path(path)
        self._file = None
        self._pending = []
        self._stream = None      # the file, kept for its row count once closed

    @property
    def rows_stored(self):
        """The rows of the row groups the file holds (the rows gathered for the next are not)."""
        return 0 if self._stream is None else self._stream.rows

    def open(self):
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = self._stream = StreamingParquetFile(self.path, self.columns, self.types)

    def write_block(self, block):
        self._pending.append(block.copy())
        if sum(len(b) for b in self._pending) >= GROUP_ROWS:
            self._write_pending()

    def _write_pending(self):
        if self._pending:
            group = np.concatenate(self._pending)
            self._file.write_group(group, self.strings)
            self._pending = []
            self.file_holds(self.rows_in_file + len(group))

    def finish(self):
        if self._file is None:
            return
        try:
            self._write_pending()
        except BaseException:
            self._file.abandon()  # what is on disk stays readable; the first error is raised
            self._file = None
            raise
        self._file.close()
        self._file = None

    def record(self):
        """What the sidecar says of the finished file, after a failed write too: its name,
        the rows its last footer describes and "that footer's length and CRC-32" (the
        format checksums pages, not the footer: the column names, types and where each page
        is)."""
        if self._stream is None:
            return None
        tail = self._stream.last_footer
        return {"name": self.path.name, "rows": self._stream.rows, "footer": f"{len(tail)} {zlib.crc32(tail)}"}


FILE_WRITERS = {"csv": CsvWriter, "parquet": ParquetWriter}
FORMATS = tuple(FILE_WRITERS)


def file_writer(path, format_name="csv"):
    """The writer of a results file of ``format_name`` (csv or parquet) at ``path``."""
    if format_name not in FILE_WRITERS:
        raise OrchestrateError(f"unknown result format '{format_name}' (choose from {', '.join(FORMATS)})")
    return FILE_WRITERS[format_name](path)


class TeeWriter(RowWriter):
    """Hands every block to several writers (a results file and a MemoryWriter, say), so a
    run is written and kept without reading the file back."""

    def __init__(self, *writers):
        self.writers = writers

    def open(self):
        for writer in self.writers:
            writer.columns, writer.types, writer.strings = self.columns, self.types, self.strings
            writer.open()

    def write_block(self, block):
        for writer in self.writers:
            writer.write_block(block)
            writer.rows_written += len(block)

    def finish(self):
        failure = None
        for writer in self.writers:
            try:
                writer.finish()
            except Exception as error:  # noqa: BLE001 (finish the others; the first error wins)
                failure = failure or error
        if failure is not None:
            raise failure
