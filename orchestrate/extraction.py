"""Opening archives written by others (an .ssp, an .fmu: zip files) without letting one write
outside its folder or fill the disk: the one extraction function of orchestrate.

Every archive opened, at any depth (an SSP, each FMU in it, an FMU given on its own), goes
through ``extract_archive`` or, where nothing needs writing yet, ``inspect_archive``. Both
check the whole central directory before a byte is written:

- names: no absolute path, no ``..``, no backslash, no drive; no symbolic links, no
  encrypted entries; no name twice (nor two that differ only in case);
- size: the entries' number, the bytes they expand to, and each entry's compression ratio
  (entries above ``RATIO_FLOOR`` bytes), against ``Limits``;
- a budget: the bytes and entries are charged to an ``ExtractionBudget`` that every archive
  of one task shares (an SSP and the FMUs inside it; the FMUs a run extracts), so archives
  inside archives do not multiply the limits.

While writing, no entry yields more than its declared size (zipfile stops there) and its
CRC is checked; a corrupt archive is one line naming it, never a traceback.

The limits come from the environment when a budget is made, so a command line, a Python
script and a sweep's workers (they inherit it) all see the same:
``ORCHESTRATE_MAX_EXTRACTED_BYTES`` (default 2 GiB), ``ORCHESTRATE_MAX_ARCHIVE_ENTRIES``
(10000) and ``ORCHESTRATE_MAX_COMPRESSION_RATIO`` (200).
"""

import os
import stat
import zipfile
import zlib
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

from .errors import OrchestrateError, one_line

#: environment variable -> (default, what it limits)
LIMIT_VARIABLES = {
    "ORCHESTRATE_MAX_EXTRACTED_BYTES": (2 * 1024 ** 3, "bytes extracted"),
    "ORCHESTRATE_MAX_ARCHIVE_ENTRIES": (10000, "archive entries"),
    "ORCHESTRATE_MAX_COMPRESSION_RATIO": (200, "compression ratio"),
}
#: The compression ratio is judged only for entries larger than this (bytes): small files
#: of repeated text compress far and do no harm.
RATIO_FLOOR = 1024 ** 2
CHUNK = 1 << 20


@dataclass(frozen=True)
class Limits:
    max_bytes: int
    max_entries: int
    max_ratio: float

    @classmethod
    def from_environment(cls, environment=None):
        environment = os.environ if environment is None else environment
        values = []
        for variable, (default, what) in LIMIT_VARIABLES.items():
            text = environment.get(variable)
            if text is None or text == "":
                values.append(default)
                continue
            try:
                value = float(text) if variable.endswith("RATIO") else int(text)
            except ValueError:
                value = None
            if value is None or not value > 0 or value != value:
                raise OrchestrateError(f"{variable}={text!r}: the limit of {what} must be a number > 0")
            values.append(value)
        return cls(*values)


class ExtractionBudget:
    """What the archives of one task may still expand to: bytes and entries."""

    def __init__(self, limits=None):
        self.limits = limits or Limits.from_environment()
        self.bytes_left = self.limits.max_bytes
        self.entries_left = self.limits.max_entries

    def charge(self, label, size, entries):
        if entries > self.entries_left:
            raise OrchestrateError(
                f"{label}: {entries} entries, more than the {self.entries_left} left of the limit of "
                f"{self.limits.max_entries} archive entries (ORCHESTRATE_MAX_ARCHIVE_ENTRIES)")
        if size > self.bytes_left:
            raise OrchestrateError(
                f"{label}: expands to {size} bytes, more than the {self.bytes_left} left of the limit "
                f"of {self.limits.max_bytes} bytes extracted (ORCHESTRATE_MAX_EXTRACTED_BYTES)")
        self.bytes_left -= size
        self.entries_left -= entries


def checked_entries(zip_file, label, limits):
    """The entries of an open ZipFile after checking names, kinds and sizes (see the module
    docstring); (entries, total bytes they expand to)."""
    entries = zip_file.infolist()
    total, seen = 0, {}
    for entry in entries:
        check_entry_name(label, entry)
        check_unique(label, entry, seen)
        if entry.flag_bits & 0x1:
            raise OrchestrateError(f"{label}: entry '{entry.filename}' is encrypted")
        ratio = entry.file_size / max(entry.compress_size, 1)
        if entry.file_size > RATIO_FLOOR and ratio > limits.max_ratio:
            raise OrchestrateError(
                f"{label}: entry '{entry.filename}' expands {ratio:.0f} times ({entry.file_size} bytes "
                f"from {entry.compress_size}), more than the limit of {limits.max_ratio:g} "
                f"(ORCHESTRATE_MAX_COMPRESSION_RATIO)")
        total += entry.file_size
    return entries, total


def check_entry_name(label, entry):
    name = entry.filename
    posix = PurePosixPath(name)
    if ("\\" in name or "\0" in name or posix.is_absolute() or ".." in posix.parts
            or (posix.parts and ":" in posix.parts[0])):
        raise OrchestrateError(f"{label}: entry '{name}' would be extracted outside the archive folder")
    if stat.S_ISLNK(entry.external_attr >> 16):
        raise OrchestrateError(f"{label}: entry '{name}' is a symbolic link, which archives here may not hold")


def check_unique(label, entry, seen):
    """Refuse a second entry of the same path (``seen``: the paths so far). Readers differ on
    which of two copies they take (zipfile the last, many tools the first), so one archive
    would be two different FMUs or systems. Paths that differ only in case are the same
    file where file names ignore case (Windows, macOS), and "a/./b" and "a/b" everywhere."""
    key = "/".join(PurePosixPath(entry.filename).parts).casefold()
    if key in seen:
        first = seen[key]
        same = "" if first == entry.filename else f" (the same file as '{first}')"
        raise OrchestrateError(f"{label}: entry '{entry.filename}' is in the archive twice{same}; an "
                               "archive must name each file once")
    seen[key] = entry.filename


def open_zip(archive, label, kind):
    try:
        return zipfile.ZipFile(archive)
    except FileNotFoundError:
        raise OrchestrateError(f"{label}: no such {kind}") from None
    except (zipfile.BadZipFile, EOFError, zipfile.LargeZipFile, ValueError) as error:
        raise OrchestrateError(f"{label}: not a valid {kind} (zip): {one_line(error)}") from None
    except OSError as error:
        raise OrchestrateError(f"{label}: cannot read the {kind}: {error.strerror or one_line(error)}") from None


@contextmanager
def checked_zip(archive, budget, label, kind):
    """``archive`` open, its whole central directory checked and charged to ``budget``
    before anything is read from it: (the ZipFile, its entries)."""
    with open_zip(archive, label, kind) as zip_file:
        entries, total = checked_entries(zip_file, label, budget.limits)
        budget.charge(label, total, len(entries))
        yield zip_file, entries


def inspect_archive(archive, budget=None, label=None, kind="archive"):
    """Check ``archive`` as ``extract_archive`` would, writing nothing; charges ``budget``
    (default: a fresh one) and returns the entry names."""
    label = label or str(archive)
    with checked_zip(archive, budget or ExtractionBudget(), label, kind) as (_, entries):
        return [entry.filename for entry in entries]


def extract_archive(archive, folder, budget=None, label=None, kind="archive"):
    """Extract ``archive`` into ``folder`` (made if missing) after the checks of the module
    docstring, charging ``budget`` (default: a fresh one); returns ``folder`` as a Path.
    ``label`` names the archive in messages (an FMU inside an SSP: "x.ssp!resources/a.fmu")."""
    label = label or str(archive)
    folder = Path(folder)
    with checked_zip(archive, budget or ExtractionBudget(), label, kind) as (zip_file, entries):
        try:
            folder.mkdir(parents=True, exist_ok=True)
            for entry in entries:
                target = folder.joinpath(*PurePosixPath(entry.filename).parts)
                if entry.is_dir():
                    target.mkdir(parents=True, exist_ok=True)
                    continue
                target.parent.mkdir(parents=True, exist_ok=True)
                with zip_file.open(entry) as source, open(target, "wb") as sink:
                    while chunk := source.read(CHUNK):
                        sink.write(chunk)
        except (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError, RuntimeError) as error:
            raise OrchestrateError(f"{label}: not a valid {kind} (zip): entry "
                                   f"'{entry.filename}': {one_line(error)}") from None
        except OSError as error:
            raise OrchestrateError(f"{label}: cannot extract into {folder}: "
                                   f"{error.strerror or one_line(error)}") from None
    return folder
