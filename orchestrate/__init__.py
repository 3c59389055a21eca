"""orchestrate: an fmpy-based co-simulation master for SSP systems, and the project's build."""

__version__ = "0.1.0"
