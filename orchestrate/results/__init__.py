"""A run's results: the writers the master streams rows to, results files and the sidecar."""

from .files import (RunFolder, check_output_folder, load_result, read_results, results_path, sidecar_path,
                    tool_versions, write_sidecar)
from .table import Result, resolve_column
from .writers import (FORMATS, CsvWriter, DiscardingWriter, MemoryWriter, ParquetWriter, RowWriter, TeeWriter,
                      file_writer)

__all__ = ["Result", "resolve_column", "FORMATS", "CsvWriter", "DiscardingWriter", "MemoryWriter", "ParquetWriter", "RowWriter", "TeeWriter",
           "file_writer", "RunFolder", "check_output_folder", "load_result", "read_results", "results_path", "sidecar_path", "tool_versions", "write_sidecar"]
