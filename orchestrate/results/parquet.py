"""A Parquet file that stays readable while it is written, so that a run killed mid-way
keeps every finished row group (pyarrow's writer puts the only footer at the end, at close).

Layout: "PAR1" and a footer of no rows, then row groups, each followed at once by a footer
describing every group so far; the next group goes after that footer, which it supersedes
(readers go by the last footer and the offsets in it). A group and its footer are one write, so the file ends in a
valid footer except during that write; ``truncations`` lets a reader of a file cut short
there go back to the last whole footer. ``close`` copies the groups together, without the superseded
footers, when they take more than ``COMPACT_SHARE`` of the file.

Columns are REQUIRED DOUBLE, INT64, BOOLEAN or BYTE_ARRAY annotated UTF8 / STRING (a results
column of type Real, Integer, Boolean or String), PLAIN-encoded, uncompressed, one data page
per column chunk, whose header carries the CRC-32 of the page's bytes: a reader that checks
it (pyarrow's ``page_checksum_verification``) refuses a page damaged on disk instead of
reading its bytes as values.
The metadata is encoded with the little of Thrift's compact protocol it needs
(https://github.com/apache/parquet-format, parquet.thrift); pyarrow reads what this writes.
"""

import os
import zlib
from pathlib import Path

import numpy as np

from ..version import __version__

MAGIC = b"PAR1"
#: rows per row group: a killed run loses at most the group being gathered
GROUP_ROWS = 10000
COMPACT_SHARE = 0.01
# Thrift compact protocol type codes
I32, I64, BINARY, LIST, STRUCT = 5, 6, 8, 9, 12
# Parquet enums
DOUBLE, REQUIRED, PLAIN, UNCOMPRESSED, DATA_PAGE, RLE = 5, 0, 0, 0, 0, 3
BOOLEAN, INT64, BYTE_ARRAY = 0, 2, 6
UTF8 = 0                 # ConvertedType
STRING = 1               # the LogicalType union's field of StringType


def plain_values(values, column_type, strings=None):
    """A column of the row block (doubles) PLAIN-encoded as its Parquet type: little-endian
    doubles or 64-bit integers, Booleans one bit each, the first value in the lowest bit, a
    String's UTF-8 bytes after their length in 4 little-endian bytes (the cell holds the
    text's index in ``strings``)."""
    if column_type == "String":
        encoded = (strings[int(index)].encode("utf-8") for index in values)
        return b"".join(len(text).to_bytes(4, "little") + text for text in encoded)
    if column_type == "Integer":
        return np.ascontiguousarray(values, dtype="<f8").astype("<i8").tobytes()
    if column_type == "Boolean":
        return np.packbits(np.asarray(values) != 0.0, bitorder="little").tobytes()
    return np.ascontiguousarray(values, dtype="<f8").tobytes()


#: the Parquet physical type of each results column type
PHYSICAL_TYPES = {"Real": DOUBLE, "Integer": INT64, "Boolean": BOOLEAN, "String": BYTE_ARRAY}


class Compact:
    """Thrift compact-protocol writer: fields of structs, lists, integers and strings."""

    def __init__(self):
        self.out = bytearray()
        self._last = [0]

    def varint(self, n):
        while True:
            byte = n & 0x7F
            n >>= 7
            if n:
                self.out.append(byte | 0x80)
            else:
                self.out.append(byte)
                return

    def field(self, field_id, kind):
        delta = field_id - self._last[-1]
        if 0 < delta <= 15:
            self.out.append(delta << 4 | kind)
        else:
            self.out.append(kind)
            self.varint((field_id << 1) ^ (field_id >> 15))
        self._last[-1] = field_id

    def i32(self, field_id, value):
        self.field(field_id, I32)
        self.varint((value << 1) ^ (value >> 31))

    def i64(self, field_id, value):
        self.field(field_id, I64)
        self.varint((value << 1) ^ (value >> 63))

    def string(self, field_id, text):
        self.field(field_id, BINARY)
        self.raw_string(text)

    def raw_string(self, text):
        data = text.encode("utf-8")
        self.varint(len(data))
        self.out += data

    def list_header(self, field_id, kind, size):
        self.field(field_id, LIST)
        if size < 15:
            self.out.append(size << 4 | kind)
        else:
            self.out.append(0xF0 | kind)
            self.varint(size)

    def begin(self, field_id=None):
        """A struct: as field ``field_id``, or as a list element (None)."""
        if field_id is not None:
            self.field(field_id, STRUCT)
        self._last.append(0)

    def end(self):
        self.out.append(0)
        self._last.pop()


def page_header(values, rows):
    """The PageHeader of a data page holding ``values`` (its bytes) of ``rows`` rows."""
    size, crc = len(values), zlib.crc32(values)
    header = Compact()
    header.i32(1, DATA_PAGE)
    header.i32(2, size)
    header.i32(3, size)
    header.i32(4, crc - (1 << 32) if crc >= 1 << 31 else crc)  # Thrift's i32 is signed
    header.begin(5)          # DataPageHeader
    header.i32(1, rows)
    header.i32(2, PLAIN)
    header.i32(3, RLE)
    header.i32(4, RLE)
    header.end()
    header.out.append(0)     # end of PageHeader
    return bytes(header.out)


def row_group_metadata(columns, types, chunks, rows):
    """The encoded RowGroup (a list element) of ``chunks``: [(offset, size)] per column."""
    group = Compact()
    group.begin()
    group.list_header(1, STRUCT, len(chunks))
    for name, column_type, (offset, size) in zip(columns, types, chunks):
        group.begin()        # ColumnChunk
        group.i64(2, offset)
        group.begin(3)       # ColumnMetaData
        group.i32(1, PHYSICAL_TYPES[column_type])
        group.list_header(2, I32, 1)
        group.varint(PLAIN << 1)
        group.list_header(3, BINARY, 1)
        group.raw_string(name)
        group.i32(4, UNCOMPRESSED)
        group.i64(5, rows)
        group.i64(6, size)
        group.i64(7, size)
        group.i64(9, offset)
        group.end()
        group.end()
    group.i64(2, sum(size for _, size in chunks))
    group.i64(3, rows)
    group.end()
    return bytes(group.out)


def footer(columns, types, groups, rows):
    """FileMetaData of ``groups`` (encoded RowGroups), its length and the magic."""
    meta = Compact()
    meta.i32(1, 1)
    meta.list_header(2, STRUCT, len(columns) + 1)
    meta.begin()
    meta.string(4, "schema")
    meta.i32(5, len(columns))
    meta.end()
    for name, column_type in zip(columns, types):
        meta.begin()
        meta.i32(1, PHYSICAL_TYPES[column_type])
        meta.i32(3, REQUIRED)
        meta.string(4, name)
        if column_type == "String":  # text, not bytes: the old annotation and the new one
            meta.i32(6, UTF8)
            meta.begin(10)
            meta.begin(STRING)
            meta.end()
            meta.end()
        meta.end()
    meta.i64(3, rows)
    meta.list_header(4, STRUCT, len(groups))
    head = bytes(meta.out)
    tail = Compact()
    tail._last = [4]
    tail.string(6, f"orchestrate {__version__}")
    tail.out.append(0)
    body = head + b"".join(groups) + bytes(tail.out)
    return body + len(body).to_bytes(4, "little") + MAGIC


class StreamingParquetFile:
    """Append row groups to ``path``, readable after every group; ``types``: each column's
    "Real", "Integer", "Boolean" or "String" (default all Real)."""

    def __init__(self, path, columns, types=None):
        self.path, self.columns = Path(path), list(columns)
        self.types = list(types) if types is not None else ["Real"] * len(self.columns)
        self._file = open(self.path, "wb", buffering=0)  # each write reaches the file, or fails here
        empty = footer(self.columns, self.types, [], 0)  # readable from the start: no rows yet
        self._end = 0
        try:
            write_fully(self._file, MAGIC + empty)
        except OSError:  # a full disk: an empty file, rather than part of a footer
            truncate_quietly(self._file, 0)
            self.abandon()
            raise
        self._end = len(MAGIC) + len(empty)  # where the next group goes
        self._groups, self._chunks, self._rows = [], [], 0
        self._superseded, self._last_footer = 0, len(empty)  # bytes of footers a later one replaced
        self.last_footer = empty  # the bytes the file ends in

    def write_group(self, block, strings=None):
        """One row group of ``block`` (rows x columns; a String cell: the index of its text in
        ``strings``), and the footer after it."""
        block = np.asarray(block, dtype="<f8")
        rows = len(block)
        if rows == 0:
            return
        data, chunks, offset = [], [], self._end
        for column, column_type in zip(block.T, self.types):
            values = plain_values(column, column_type, strings)
            chunk = page_header(values, rows) + values
            data.append(chunk)
            chunks.append((offset, len(chunk)))
            offset += len(chunk)
        self._groups.append(row_group_metadata(self.columns, self.types, chunks, rows))
        self._chunks.append((chunks, rows))
        self._rows += rows
        tail = footer(self.columns, self.types, self._groups, self._rows)
        self._file.seek(self._end)
        try:
            write_fully(self._file, b"".join(data) + tail)   # the file ends in this footer
        except OSError:  # a full disk: back to the last footer, so the file stays readable
            self._groups.pop()
            self._chunks.pop()
            self._rows -= rows
            truncate_quietly(self._file, self._end)
            raise
        self._superseded += self._last_footer
        self._last_footer = len(tail)
        self._end = offset + len(tail)
        self.last_footer = tail

    @property
    def rows(self):
        """The rows of the groups written (the file's last footer describes them)."""
        return self._rows

    def close(self):
        """Finish the file: a file with no group gets its empty footer; superseded footers
        taking more than COMPACT_SHARE of it are dropped (the groups copied together)."""
        if self._file is None:
            return
        self._file.close()
        self._file = None
        if self._superseded > COMPACT_SHARE * self._end:
            self.compact()

    def abandon(self):
        """Close after a failed write, raising nothing: the file ends in its last footer."""
        try:
            self._file.close()
        except OSError:
            pass
        self._file = None

    def compact(self):
        """Copy the groups together with one footer, beside the file, then rename; if that
        fails (a full disk), the file as it is stays, readable."""
        scratch = self.path.with_name(self.path.name + ".compact")
        try:
            tail = self._copy_groups(scratch)
        except OSError:
            scratch.unlink(missing_ok=True)
            return
        os.replace(scratch, self.path)
        self.last_footer = tail

    def _copy_groups(self, scratch):
        groups, position = [], len(MAGIC)
        with open(self.path, "rb") as source, open(scratch, "wb") as target:
            target.write(MAGIC)
            for chunks, rows in self._chunks:
                moved = []
                for offset, size in chunks:
                    source.seek(offset)
                    target.write(source.read(size))
                    moved.append((position, size))
                    position += size
                groups.append(row_group_metadata(self.columns, self.types, moved, rows))
            tail = footer(self.columns, self.types, groups, self._rows)
            target.write(tail)
        return tail


def write_fully(file, data):
    """All of ``data`` to the unbuffered ``file`` (a raw write may take only part of it)."""
    view = memoryview(data)
    while view:
        view = view[file.write(view):]


def truncate_quietly(file, size):
    """``file`` cut back to ``size`` bytes after a failed write, raising nothing (the
    failure is the error to report); whether it was."""
    try:
        os.ftruncate(file.fileno(), size)
        file.seek(size)
    except OSError:
        return False
    return True


def truncations(data):
    """The ways to read a Parquet file cut short after some footer: ``data`` up to each
    candidate footer end ("PAR1" whose length field fits), the last first."""
    position = len(data)
    while True:
        position = data.rfind(MAGIC, len(MAGIC), position)
        if position < 0:
            return
        length = int.from_bytes(data[position - 4:position], "little")
        if len(MAGIC) < position - 4 - length:
            yield data[:position + len(MAGIC)]
