"""The results' Parquet writer (orchestrate/results/parquet.py) beside pyarrow's
``pyarrow.parquet.ParquetWriter``: the time to write a run's rows, the file's size, and
what a reader gets back from a writer killed with SIGKILL after some row groups; and what
the CRC-32 that both results formats carry costs per value.

    python benchmarks/results_writers.py [--rows 200000] [--columns 33] [--repeat 3]

Both write the same rows in row groups of parquet.GROUP_ROWS rows. pyarrow is timed as it
would be used for results (uncompressed, PLAIN, no dictionary, page checksums) and with its
defaults (dictionary, Snappy). The kill: a child process writes groups, saying after each
that it is on disk; it is killed with SIGKILL once three groups are, as a run would be.
"""

import argparse
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
import zlib
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from orchestrate.results.files import read_results
from orchestrate.results.parquet import GROUP_ROWS, StreamingParquetFile

PYARROW_AS_RESULTS = {"compression": "none", "use_dictionary": False, "write_page_checksum": True,
                      "write_statistics": False}


def rows_like_a_run(rows, columns):
    rng = np.random.default_rng(17)
    return np.column_stack([np.arange(rows) * 0.01,
                            np.cumsum(rng.standard_normal((rows, columns - 1)), axis=0) * 1e-3])


def names(columns):
    return ["time", *(f"c.v{i}" for i in range(columns - 1))]


def write_ours(path, block, after_group=None):
    writer = StreamingParquetFile(path, names(block.shape[1]))
    for start in range(0, len(block), GROUP_ROWS):
        writer.write_group(block[start:start + GROUP_ROWS])
        if after_group:
            after_group()
    writer.close()


def write_pyarrow(path, block, options, after_group=None):
    schema = pa.schema([(name, pa.float64()) for name in names(block.shape[1])])
    with pq.ParquetWriter(path, schema, **options) as writer:
        for start in range(0, len(block), GROUP_ROWS):
            group = block[start:start + GROUP_ROWS]
            writer.write_table(pa.Table.from_arrays(list(group.T), schema=schema))
            if after_group:
                after_group()


WRITERS = {
    "ours (streamed footers, CRC)": lambda path, block, after=None: write_ours(path, block, after),
    "pyarrow as results (plain, CRC)": lambda path, block, after=None:
        write_pyarrow(path, block, PYARROW_AS_RESULTS, after),
    "pyarrow defaults (dictionary, snappy)": lambda path, block, after=None: write_pyarrow(path, block, {}, after),
}


def timed(writer, block, repeat):
    with tempfile.TemporaryDirectory() as scratch:
        path = Path(scratch) / "results.parquet"
        times = []
        for _ in range(repeat):
            started = time.perf_counter()
            WRITERS[writer](path, block)
            times.append(time.perf_counter() - started)
        back = pq.read_table(path, page_checksum_verification=True)
        exact = np.array_equal(np.column_stack([c.to_numpy() for c in back.columns]).view(np.uint64),
                               block.view(np.uint64))
        return statistics.median(times), path.stat().st_size, exact


def crc_cost(block, repeat):
    """(ns per value of the CSV writer, of its CRC-32 alone; of the Parquet writer, of its
    CRC-32 alone): the writers on ``block`` to a file, the CRC-32 over the bytes each writes."""
    import ctypes
    from orchestrate.results.csv_format import format_rows
    from orchestrate.results.parquet import plain_values
    from orchestrate.results.writers import BLOCK_ROWS, CsvWriter
    values = block.size
    csv_lines = [format_rows(block[start:start + BLOCK_ROWS]) for start in range(0, len(block), BLOCK_ROWS)]
    pages = [plain_values(column, "Real") for column in block.T]
    figures = {"csv": [], "csv crc": [], "parquet": [], "parquet crc": []}
    with tempfile.TemporaryDirectory() as scratch:
        for _ in range(repeat):
            writer, started = CsvWriter(Path(scratch) / "results.csv"), time.perf_counter()
            writer.start(names(block.shape[1])[1:], [(ctypes.c_double * (block.shape[1] - 1))()])
            writer.append_rows(block)
            writer.close()
            figures["csv"].append(time.perf_counter() - started)
            started = time.perf_counter()
            for lines in csv_lines:
                zlib.crc32(lines)
            figures["csv crc"].append(time.perf_counter() - started)
            started = time.perf_counter()
            write_ours(Path(scratch) / "results.parquet", block)
            figures["parquet"].append(time.perf_counter() - started)
            started = time.perf_counter()
            for page in pages:
                zlib.crc32(page)
            figures["parquet crc"].append(time.perf_counter() - started)
    return {name: 1e9 * statistics.median(times) / values for name, times in figures.items()}


def child(writer, path, rows, columns):
    """Write groups until killed, a line on stdout after each."""
    block = rows_like_a_run(rows, columns)

    def said():
        print("group", flush=True)
        time.sleep(0.05)
    WRITERS[writer](path, block, said)


def killed(writer, columns):
    """(rows on disk when killed, what pyarrow reads, what orchestrate's reader reads)."""
    with tempfile.TemporaryDirectory() as scratch:
        path = Path(scratch) / "results.parquet"
        process = subprocess.Popen([sys.executable, __file__, "--child", writer, str(path), str(columns)],
                                   stdout=subprocess.PIPE, text=True)
        for _ in range(3):
            process.stdout.readline()
        process.send_signal(signal.SIGKILL)
        process.wait()
        try:
            by_pyarrow = f"{pq.read_table(path).num_rows} rows"
        except (OSError, ValueError) as error:
            by_pyarrow = f"unreadable ({str(error).splitlines()[0][:60]})"
        try:
            by_ours = f"{len(read_results(path)[1])} rows"
        except Exception as error:  # noqa: BLE001 (the outcome is the figure)
            by_ours = f"unreadable ({str(error).splitlines()[0][:60]})"
        return 3 * GROUP_ROWS, path.stat().st_size, by_pyarrow, by_ours


def main():
    options = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    options.add_argument("--rows", type=int, default=200000)
    options.add_argument("--columns", type=int, default=33)
    options.add_argument("--repeat", type=int, default=3)
    options.add_argument("--child", nargs=3, help=argparse.SUPPRESS)
    arguments = options.parse_args()
    if arguments.child:
        writer, path, columns = arguments.child
        child(writer, path, 100 * GROUP_ROWS, int(columns))
        return
    block = rows_like_a_run(arguments.rows, arguments.columns)
    values = block.size
    print(f"{arguments.rows} rows x {arguments.columns} columns, groups of {GROUP_ROWS} rows, "
          f"median of {arguments.repeat}; pyarrow {pa.__version__}, {os.cpu_count()} cores")
    print(f"| writer | ns per value | file MB | values read back exactly |\n|---|---:|---:|---|")
    for writer in WRITERS:
        seconds, size, exact = timed(writer, block, arguments.repeat)
        print(f"| {writer} | {1e9 * seconds / values:.1f} | {size / 1e6:.1f} | {exact} |")
    cost = crc_cost(block, arguments.repeat)
    print(f"\nCRC-32 per value: CSV writer {cost['csv']:.1f} ns, of which the CRC {cost['csv crc']:.1f} ns "
          f"({100 * cost['csv crc'] / cost['csv']:.0f} %); Parquet writer {cost['parquet']:.1f} ns, of which "
          f"the CRC {cost['parquet crc']:.1f} ns ({100 * cost['parquet crc'] / cost['parquet']:.0f} %)")
    print(f"\nSIGKILL once 3 groups are written:\n| writer | rows written | file bytes | pyarrow reads "
          f"| orchestrate reads |\n|---|---:|---:|---|---|")
    for writer in WRITERS:
        rows, size, by_pyarrow, by_ours = killed(writer, arguments.columns)
        print(f"| {writer} | {rows} | {size} | {by_pyarrow} | {by_ours} |")


if __name__ == "__main__":
    main()
