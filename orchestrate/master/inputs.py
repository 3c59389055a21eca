"""Inputs of one FMU from a table (``orchestrate run X.fmu --input inputs.csv``), as fmpy's
``simulate_fmu(input=...)`` sets them: a table whose first column is time and whose others
are input variables, a row per time (two rows of one time: a jump there).

The values are set by fmpy's own ``fmpy.simulation.Input``, so they are what fmpy would
set: a continuous Real input is interpolated linearly between rows, a discrete one (and
every Integer, Boolean and Enumeration input) holds the value of the last row at or before
the time; before the first row the first is held, after the last the last. They are set at
initialization and right before each step from a point, where fmpy sets them: the row of a
point shows the inputs set before the step that led to it.
"""

import contextlib
import io
from dataclasses import dataclass

import numpy as np
from fmpy.simulation import Input

from ..errors import OrchestrateError, did_you_mean, one_line
from ..fmi.variables import MOVABLE_TYPES, REAL_TYPES
from ..results.files import read_typed_results
from .steps import call


@dataclass
class InputTable:
    """The checked table: ``component`` (its name), ``signals`` (a structured array: "time",
    then each input by its variable name), ``source`` (where it came from, for messages)."""
    component: str
    signals: np.ndarray
    source: str

    def interpolation(self, variable):
        """How the table's values reach ``variable`` between rows: "linear" or "held"."""
        continuous = variable.type in REAL_TYPES and variable.variability not in ("discrete", "tunable")
        return "linear" if continuous else "held"


def input_table(table, components):
    """The InputTable of ``table`` (a CSV file's path, or a structured array as fmpy takes it)
    for the system of ``components`` ({name: ComponentPlan}): one FMU alone, every column
    after time one of its input variables (its bare name, or "component.variable"), the
    times finite and in order."""
    source = str(table) if not isinstance(table, np.ndarray) else "the input table"
    if len(components) != 1:
        raise OrchestrateError(f"{source}: inputs from a table are for one FMU run alone; this system has "
                               f"{len(components)} components (connect them in the SSD instead)")
    (name, component), = components.items()
    columns, data = table_columns(table, source)
    if not columns or columns[0] != "time":
        raise OrchestrateError(f"{source}: the first column must be 'time', not {columns[0]!r}" if columns else
                               f"{source}: no columns")
    names = []
    for column in columns[1:]:
        variable_name = column[len(name) + 1:] if column.startswith(f"{name}.") else column
        variable = component.variables.get(variable_name)
        inputs = [v for v in component.variables.values() if v.causality == "input"]
        if variable is None or variable.causality != "input":
            raise OrchestrateError(f"{source}: column '{column}' is no input of component '{name}'"
                                   + did_you_mean(variable_name, [v.name for v in inputs]))
        if variable.type not in MOVABLE_TYPES or variable.type == "String":
            raise OrchestrateError(f"{source}: input '{column}' is {variable.type}; a table sets only "
                                   "Real, integer, Boolean and Enumeration inputs")
        names.append(variable.name)
    time = data[:, 0]
    if len(time) == 0:
        raise OrchestrateError(f"{source}: no rows")
    if not np.all(np.isfinite(data)):
        raise OrchestrateError(f"{source}: holds a value that is not a finite number")
    if np.any(np.diff(time) < 0):
        row = int(np.argmax(np.diff(time) < 0)) + 1  # the first row whose time is smaller
        raise OrchestrateError(f"{source}: the times must not decrease (line {row + 2} goes back to {time[row]:g} s)")
    signals = np.zeros(len(time), dtype=[("time", np.float64)] + [(n, np.float64) for n in names])
    for index, column in enumerate(["time"] + names):
        signals[column] = data[:, index]
    return InputTable(name, signals, source)


def table_columns(table, source):
    """(column names, 2-D array of doubles) of a CSV file or a structured array."""
    if isinstance(table, np.ndarray):
        if table.dtype.names is None:
            raise OrchestrateError(f"{source}: a structured array (fields time, then the inputs) is needed")
        try:
            return list(table.dtype.names), np.column_stack([np.asarray(table[n], dtype=np.float64)
                                                             for n in table.dtype.names])
        except (TypeError, ValueError) as error:
            raise OrchestrateError(f"{source}: not numbers: {one_line(error)}") from None
    columns, data, types, _ = read_typed_results(table)
    texts = [column for column, kind in types.items() if kind == "String"]
    if texts:
        raise OrchestrateError(f"{source}: column '{texts[0]}' holds texts; a table sets numbers only")
    return columns, data


class InputSetter:
    """Sets an InputTable's values into its FMU's instance at a time (fmpy's Input)."""

    def __init__(self, table, instance, model_description):
        self.instance = instance
        with contextlib.redirect_stdout(io.StringIO()):  # fmpy prints each input the table leaves out
            self.input = Input(instance.fmu, model_description, table.signals)

    def apply(self, time):
        # after_event: at a time given twice, the value after the jump, as fmpy's loop asks
        call(lambda: self.input.apply(time, after_event=True), self.instance,
             f"{self.instance.prefix}Set (the inputs of the table)", time)
