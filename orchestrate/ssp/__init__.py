"""SSP 1.0 archives and folders: read a system (``reader``), write one from FMUs (``writer``),
write an archive and pack an SSD folder into one (``pack``); the documents' schema and XML
rules (``schema``)."""

from .reader import System, open_system
from .writer import SystemDescription, read_interface, write_folder, write_ssp

__all__ = ["System", "SystemDescription", "open_system", "read_interface", "write_folder", "write_ssp"]
