"""Results files: where they go, reading them back, the run's JSON sidecar, and the run's
folder (refused when it holds something; with ``overwrite`` the files of the earlier run
there are replaced, no others)."""

import collections
import csv
import io
import json
import math
import os
import platform
import sys
import zlib
from pathlib import Path

import numpy as np

from ..errors import OrchestrateError, listed, one_line, warn
from ..overwrite import replacing
from ..version import __version__
from .csv_header import read_header, records
from .parquet import truncations
from .table import LISTED_NAMES, Result
from .writers import TeeWriter, file_writer


def results_path(directory, format_name):
    return Path(directory) / f"results.{format_name}"


def sidecar_path(results_file):
    return Path(results_file).with_suffix(".json")


def read_results(path):
    """(columns, 2-D array) of a results file (CsvWriter, ParquetWriter); Integer and Boolean
    columns come as exact doubles, String columns as NaN (see ``read_typed_results``)."""
    return read_typed_results(path)[:2]


def read_typed_results(path):
    """(columns, 2-D array of doubles, {column: "Integer", "Boolean" or "String"} of the
    columns that are not Real, {column: object array of str} of the String columns, which
    the array holds as NaN) of a results file: Parquet says the types; in a CSV file an
    Integer is written without a decimal point, a Boolean as true / false and a String in
    quotes (CsvWriter, csv_header). A file whose sidecar says its run ended must hold the
    rows and bytes (a CSV file's blocks, a Parquet file's footer) the sidecar records: one
    that does not was damaged since."""
    path = Path(path)
    if not path.is_file():
        raise OrchestrateError(f"{path}: no such results file")
    if path.suffix == ".json":  # the sidecar given for the table it describes
        beside = [path.with_suffix(f".{suffix}") for suffix in ("csv", "parquet")]
        raise OrchestrateError(f"{path} is a run's sidecar (what ran, the units), not its results: give the results "
                               f"file beside it, {' or '.join(str(b) for b in beside if b.is_file()) or beside[0]}")
    described = described_by_sidecar(path)
    written = written_record(path, described)
    if path.suffix == ".parquet":
        columns, data, types, texts = read_typed_parquet(path, written)
    else:
        columns, data, types, texts = read_typed_csv(path, written, killed=described.get("status") == "running")
    if written is not None and written["rows"] != len(data):
        raise OrchestrateError(f"{path}: damaged: it holds {len(data)} rows where {sidecar_path(path).name} "
                               f"records {written['rows']}")
    return columns, data, types, texts


def described_by_sidecar(path):
    """The sidecar of results file ``path``, a dict ({} if it has none, or one of another shape)."""
    try:
        described = json.loads(sidecar_path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError):
        return {}
    return described if isinstance(described, dict) else {}


def written_record(path, described):
    """What sidecar ``described`` records of results file ``path`` once its run ended
    (name, rows, a Parquet file's footer, a CSV file's blocks: CsvWriter.record,
    ParquetWriter.record), or None: no sidecar, one of a killed run (status "running": its
    file is read as it is), of another file, or a record of another shape. Its "n n ..."
    texts come as tuples of integers."""
    record = described.get("results_file")
    if not isinstance(record, dict) or record.get("name") != path.name or type(record.get("rows")) is not int:
        return None
    try:
        blocks = [numbers(block, 3) for block in record.get("blocks", [])]
        footer = numbers(record["footer"], 2) if "footer" in record else None
    except (TypeError, ValueError, AttributeError):
        return None
    return {**record, "blocks": blocks, "footer": footer}


def numbers(text, count):
    """The ``count`` integers of a sidecar's "n n ..." text (ValueError if it holds others)."""
    values = tuple(int(n) for n in text.split(" "))
    if len(values) != count:
        raise ValueError(text)
    return values


def check_csv_bytes(path, raw, written):
    """Refuse CSV bytes ``raw`` of ``path`` that are not those its run wrote: of another
    length than ``written``'s blocks (written_record) say, or a block whose CRC-32 differs,
    named by its rows."""
    blocks = written["blocks"]
    if not blocks:
        return
    sidecar, end = sidecar_path(path).name, blocks[-1][0]
    if len(raw) != end:
        whole = max((rows for block_end, rows, _ in blocks if block_end <= len(raw)), default=0)
        where = f" (cut short after row {whole}?)" if len(raw) < end else ""
        raise OrchestrateError(f"{path}: damaged: it holds {len(raw)} bytes where {sidecar} records {end}{where}")
    data, start, before = memoryview(raw), 0, 0
    for block_end, rows, crc in blocks:
        if zlib.crc32(data[start:block_end]) != crc:
            place = "the header" if rows == 0 else f"rows {before + 1} to {rows}"
            raise OrchestrateError(f"{path}: damaged: {place} (bytes {start} to {block_end}) are not what "
                                   f"its run wrote (their CRC-32 differs from the one {sidecar} records)")
        start, before = block_end, rows


def read_typed_csv(path, written=None, killed=False):
    """read_typed_results of a CSV file; its bytes checked against the blocks ``written``
    (written_record) records. The file of a run ``killed`` outright (its sidecar says
    "running") may end inside the write of a block: it is read up to its last whole line,
    with a warning."""
    raw = path.read_bytes()
    if written is not None:
        check_csv_bytes(path, raw, written)
    elif killed and raw and not raw.endswith(b"\n"):
        raw = raw[:raw.rfind(b"\n") + 1]
        warn(f"{path} was cut short (a killed run?): read its rows up to its last whole line")
    try:
        file = io.StringIO(raw.decode("utf-8"), newline="")
        columns = read_header(file)
        if not columns:
            raise OrchestrateError(f"{path}: empty results file")
        rows = file.read()
        first = next(records(rows), [])
        if not rows.strip():  # a header only (a run that failed before its first row)
            data, texts = np.empty((0, len(columns))), {}
        elif any(was_quoted for _, was_quoted in first):
            data, texts = read_text_rows(path, columns, rows, first)
        else:
            data, texts = np.loadtxt(io.StringIO(rows), delimiter=",", ndmin=2, converters=csv_cell), {}
    except (ValueError, csv.Error) as error:  # UnicodeDecodeError is a ValueError
        raise OrchestrateError(f"{path}: not a results table: {one_line(error)}") from None
    if data.size == 0:
        data = np.empty((0, len(columns)))
    check_columns(path, columns, data.shape[1])
    types = {}
    for name, (cell, was_quoted) in zip(columns, first):
        if was_quoted:
            types[name] = "String"
        elif cell in ("true", "false"):
            types[name] = "Boolean"
        elif cell.lstrip("-").isdigit():
            types[name] = "Integer"
    return columns, data, types, texts


def read_text_rows(path, columns, rows, first):
    """(data, texts) of CSV rows with String cells: a column quoted in the first row is a
    String column and must be quoted in every row, the others never are."""
    quoted_columns = [was_quoted for _, was_quoted in first]
    numbers, texts = [], [[] for _ in columns]
    for number, record in enumerate(records(rows), start=2):
        if len(record) != len(columns):
            raise OrchestrateError(f"{path}: the header names {len(columns)} columns but record "
                                   f"{number} has {len(record)} values")
        values = []
        for name, (cell, was_quoted), text_column, kept in zip(columns, record, quoted_columns, texts):
            if was_quoted != text_column:
                raise OrchestrateError(f"{path}: record {number}, column '{name}': "
                                       f"{'a text' if was_quoted else 'a number'} in a column of "
                                       f"{'texts' if text_column else 'numbers'}")
            if text_column:
                kept.append(cell)
                values.append(math.nan)
            else:
                values.append(csv_cell(cell))
        numbers.append(values)
    data = np.array(numbers, dtype=np.float64).reshape(len(numbers), len(columns))
    return data, {name: np.array(kept, dtype=object) for name, kept, text_column
                  in zip(columns, texts, quoted_columns) if text_column}


def read_typed_parquet(path, written=None):
    """read_typed_results of a Parquet file (``written``: see read_parquet)."""
    import pyarrow.types as pa_types
    table = read_parquet(path, written)
    columns = list(table.column_names)
    types, texts = {}, {}
    for field in table.schema:
        if pa_types.is_integer(field.type):
            types[field.name] = "Integer"
        elif pa_types.is_boolean(field.type):
            types[field.name] = "Boolean"
        elif pa_types.is_string(field.type) or pa_types.is_large_string(field.type):
            types[field.name] = "String"
            texts[field.name] = np.array(table[field.name].to_pylist(), dtype=object)
    data = np.column_stack([np.full(table.num_rows, np.nan) if c in texts else
                            table[c].to_numpy().astype(np.float64) for c in columns]) \
        if table.num_rows else np.empty((0, len(columns)))
    check_columns(path, columns, data.shape[1])
    return columns, data, types, texts


def csv_cell(text):
    """One CSV cell as a double: true / false as 1 / 0."""
    text = text.strip()
    return 1.0 if text == "true" else 0.0 if text == "false" else float(text)


def check_columns(path, columns, width):
    """A table whose header does not name each column once is refused: a reader going by
    position would take one column for another."""
    if width != len(columns):
        raise OrchestrateError(f"{path}: the header names {len(columns)} columns but the rows have {width} values")
    if len(set(columns)) != len(columns):
        twice = sorted(name for name, count in collections.Counter(columns).items() if count > 1)
        raise OrchestrateError(f"{path}: the header names {listed(map(repr, twice), LISTED_NAMES, ', ')} "
                               "more than once")


def read_parquet(path, written=None):
    """The table of a Parquet file, every page's checksum checked (checked_table). One cut
    short after a footer (a killed run's, results/parquet.py) is read up to its last whole
    footer with a warning, unless its sidecar records it ``written`` whole (written_record):
    then it was cut short since, and is refused."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    if written is not None and written["footer"] is not None:
        check_parquet_footer(path, *written["footer"])
    try:
        pq.read_metadata(path)
    except (OSError, ValueError) as error:  # pyarrow's ArrowInvalid is a ValueError
        failure = one_line(error)
    else:
        return checked_table(path, path)
    if written is not None:
        raise OrchestrateError(f"{path}: damaged: its footer does not read ({failure}), though "
                               f"{sidecar_path(path).name} records its run wrote {written['rows']} rows")
    for candidate in truncations(Path(path).read_bytes()):
        try:
            pq.read_metadata(pa.BufferReader(candidate))
        except (OSError, ValueError):
            continue
        table = checked_table(candidate, path)
        warn(f"{path} was cut short (a killed run?): read its first {table.num_rows} rows, "
             f"up to its last whole row group")
        return table
    raise OrchestrateError(f"{path}: not a readable Parquet file: {failure}")


def check_parquet_footer(path, length, crc):
    """Refuse a Parquet file whose last ``length`` bytes, its footer, have another CRC-32
    than its sidecar records (the format checksums its pages, not its footer)."""
    with open(path, "rb") as file:
        size = file.seek(0, os.SEEK_END)
        file.seek(max(0, size - length))
        tail = file.read()
    if len(tail) != length or zlib.crc32(tail) != crc:
        raise OrchestrateError(f"{path}: damaged: its footer (its last {length} bytes: the columns and where "
                               f"their pages are) is not what its run wrote (cut short, or its CRC-32 differs "
                               f"from the one {sidecar_path(path).name} records)")


def checked_table(source, path):
    """The table of the Parquet file ``source`` (its path, or its bytes), each page's
    checksum checked where it has one: a file that does not read back is refused with one
    line naming ``path`` and, when its footer reads, the column and the row group that do not."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    def opened():
        return pa.BufferReader(source) if isinstance(source, bytes) else source
    try:
        return pq.read_table(opened(), page_checksum_verification=True)
    except (OSError, ValueError) as error:  # pyarrow's ArrowInvalid is a ValueError
        failure = one_line(error)
    try:
        file = pq.ParquetFile(opened(), page_checksum_verification=True)
    except (OSError, ValueError):
        raise OrchestrateError(f"{path}: not a readable Parquet file: {failure}") from None
    groups = file.metadata.num_row_groups
    for group in range(groups):
        for name in file.schema_arrow.names:
            try:
                file.read_row_group(group, columns=[name])
            except (OSError, ValueError) as error:
                raise OrchestrateError(f"{path}: damaged: column '{name}' of row group {group + 1} (of "
                                       f"{groups}) does not read back: {one_line(error)}") from None
    raise OrchestrateError(f"{path}: damaged: {failure}")


def load_result(path):
    """The results file at ``path`` as a Result, with the units, causalities, models and
    parameter sets its sidecar records (none if it has no sidecar)."""
    columns, data, types, texts = read_typed_results(path)
    described = read_sidecar(sidecar_path(path))
    return Result(columns, data, described["models"], described["units"], described["causalities"], types, texts,
                  described["parameter_sets_applied"])


#: What a results file's reader takes from its sidecar: {name: text} maps.
SIDECAR_MAPS = ("models", "units", "causalities")


def read_sidecar(sidecar):
    """{"models", "units", "causalities": {name: text}, "parameter_sets_applied": [text]} of
    the sidecar (empty where the sidecar is absent, not JSON or lacks them); a sidecar of
    another shape (a list, a map that is not of names to texts, arrays nested past what a
    reader follows) is refused in one line."""
    described = {}
    if sidecar.is_file():
        try:
            described = json.loads(sidecar.read_text(encoding="utf-8"))
        except ValueError:
            described = {}
        except RecursionError:
            raise OrchestrateError(f"{sidecar}: not a results sidecar: nested too deeply to read") from None
    if not isinstance(described, dict):
        raise OrchestrateError(f"{sidecar}: not a results sidecar: a JSON {type(described).__name__}, "
                               "expected an object")
    maps = {}
    for key in SIDECAR_MAPS:
        value = described.get(key) or {}
        if not isinstance(value, dict) or not all(isinstance(v, str) or v is None for v in value.values()):
            raise OrchestrateError(f"{sidecar}: not a results sidecar: '{key}' must map names to texts, "
                                   f"not be a JSON {type(value).__name__}" + (" of other values" if
                                                                             isinstance(value, dict) else ""))
        maps[key] = value
    applied = described.get("parameter_sets_applied") or []
    if not isinstance(applied, list) or not all(isinstance(name, str) for name in applied):
        raise OrchestrateError(f"{sidecar}: not a results sidecar: 'parameter_sets_applied' must be a list of names")
    return {**maps, "parameter_sets_applied": applied}


def tool_versions():
    import fmpy
    versions = {"orchestrate": __version__, "fmpy": fmpy.__version__, "numpy": np.__version__,
                "python": sys.version.split()[0], "platform": platform.platform()}
    try:
        import pythonfmu
        versions["pythonfmu"] = pythonfmu.__version__
    except ImportError:
        pass
    return versions


#: Bytes of trailing spaces the first sidecar of a run keeps as room for its last (JSON
#: allows them): on a full disk the last is written over the first, in space it holds.
SIDECAR_ROOM = 4096


def write_sidecar(path, info, room=0):
    """Write the run's JSON sidecar atomically (a reader never sees half of it), followed
    by ``room`` spaces. On a full disk, where the new file cannot be made, it is written in
    place over the one there, within that one's size (its error text shortened to fit if need
    be): the sidecar says how the run ended even then. No temporary file is left."""
    path = Path(path)
    text = sidecar_text(info)
    try:
        with replacing(path) as scratch:
            scratch.write_bytes(text + b" " * room)
    except OSError:
        if not rewrite_in_place(path, info):
            raise


def sidecar_text(info):
    return (json.dumps(info, indent=2, allow_nan=False, default=str) + "\n").encode("utf-8")


def rewrite_in_place(path, info):
    """``info`` written over the sidecar at ``path`` within its size; whether it was."""
    try:
        size = path.stat().st_size
    except OSError:
        return False
    text = sidecar_text(info)
    error = info.get("error") or ""
    while len(text) > size and error:  # a long error shortened, never the counts
        error = error[:max(0, len(error) - (len(text) - size) - 3)]
        text = sidecar_text({**info, "error": error + "..."})
    if len(text) > size:
        return False
    try:
        with open(path, "r+b", buffering=0) as sidecar:
            sidecar.write(text)
            sidecar.truncate(len(text))
    except OSError:
        return False
    return True


# ------------------------------------------------------------------------------ a run's folder
def check_output_folder(folder, overwrite=False):
    """Before a run: ``folder`` may take its results if it is absent or empty, or, with
    ``overwrite``, if it is the folder of an earlier run (it holds a results.json), whose
    files the run then replaces (``remove_earlier_run``: only those, every other file is
    kept). Anything else is refused, naming the folder and the flag."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise OrchestrateError(f"{folder} exists and is not a folder: give another --output (output=)")
    if not folder.is_dir() or not any(folder.iterdir()):
        return
    if not overwrite:
        raise OrchestrateError(f"{folder} is not empty: give --overwrite (overwrite=True) to replace it with "
                               "this run's results, or another --output (output=)")
    if not (folder / "results.json").is_file():
        raise OrchestrateError(f"{folder} holds no results.json: --overwrite (overwrite=True) replaces only "
                               "the files of an earlier run; give another --output (output=)")


#: What a run wrote, for a sidecar that does not list its files: its results file, whichever
#: format, and the sidecar.
RUN_FILES = ("results.csv", "results.parquet", "results.json")


def earlier_run_files(folder):
    """The files of ``folder`` its earlier run wrote, as its results.json lists them
    (``files``: the results file, the sidecar, the figures), each a plain name in the folder;
    a sidecar that lists none (or cannot be read) stands for RUN_FILES."""
    folder = Path(folder)
    try:
        listed = json.loads((folder / "results.json").read_text(encoding="utf-8")).get("files")
    except (OSError, ValueError, AttributeError):
        listed = None
    names = listed if isinstance(listed, list) else RUN_FILES
    # a name from the file is trusted as a name only: never a path out of the folder
    return [folder / name for name in names
            if isinstance(name, str) and name not in ("", ".", "..") and Path(name).name == name]


def remove_earlier_run(folder):
    """``folder`` made, without the files its earlier run wrote (earlier_run_files); the files
    it wrote not (notes, figures of ``orchestrate plot``) stay as they are."""
    folder = Path(folder)
    if (folder / "results.json").is_file():
        for path in earlier_run_files(folder):
            if path.is_symlink() or path.is_file():
                path.unlink()
    folder.mkdir(parents=True, exist_ok=True)


class RunFolder(TeeWriter):
    """A run's results folder, made when the first row comes (so a run that fails before
    leaves an earlier folder as it was): the folder (with ``replace``, the earlier run's files
    removed from it, remove_earlier_run), then the
    sidecar ``describe(columns)`` (status "running"), then the results file, in that order;
    the caller writes the sidecar again at the end. A killed run thus leaves a sidecar that
    says "running" beside its rows, never an earlier run's."""

    def __init__(self, folder, format_name, describe, replace=False):
        self.folder, self.describe, self.replace = Path(folder), describe, replace
        self.results = file_writer(results_path(folder, format_name), format_name)
        super().__init__(self.results)

    def open(self):
        if self.replace:
            remove_earlier_run(self.folder)
        else:
            self.folder.mkdir(parents=True, exist_ok=True)
        write_sidecar(sidecar_path(self.results.path), self.describe(self.columns), room=SIDECAR_ROOM)
        super().open()

    @property
    def rows_stored(self):
        """The rows the results file holds."""
        return self.results.rows_stored
