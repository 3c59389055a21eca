"""Co-simulations of the AUV systems through the master's Python API, kept in memory, timed;
shared by the convergence study and the paper reproduction report.

The rows never touch the disk: a results file at h = 1 ms is 600 000 rows of repr'd
doubles, whose writing would be part of the wall time we compare across step sizes."""

import sys
import time as clock
from pathlib import Path

import numpy as np

REPOSITORY = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(REPOSITORY), str(REPOSITORY / "fmu_src")]

from orchestrate import master  # noqa: E402
from orchestrate.auv_ssp import build_auv_ssps  # noqa: E402
from orchestrate.build import FMU_DIR  # noqa: E402
from orchestrate.plan import make_plan  # noqa: E402
from orchestrate.ssp_reader import open_system  # noqa: E402

#: The reference's plant overrides that reproduce each SSP parameter set used here.
REFERENCE_PLANT_VALUES = {"paper": None, "no_disturbance": {"disturbance_enabled": False}}


def auv_ssps(folder, fmu_dir=None):
    """{system name: .ssp} of both AUV systems, written into ``folder`` from the FMUs of
    ``fmu_dir`` (default build/fmu; missing ones are built). A private copy, so an
    engineer rebuilding build/ concurrently cannot change the FMUs under a running study."""
    return build_auv_ssps(fmu_dir=Path(fmu_dir or FMU_DIR), ssp_dir=Path(folder))


class MemoryWriter:
    """The master's result writer (start, append), keeping rows in memory; ``keep`` names
    the columns to store (default all), the others are read by the master but dropped."""

    BLOCK_ROWS = 100_000

    def __init__(self, keep=None):
        self.keep = keep
        self.columns = None
        self.rows_written = 0

    def start(self, columns, arrays):
        every = ["time", *columns]
        self.columns = every if self.keep is None else ["time", *self.keep]
        missing = [name for name in self.columns if name not in every]
        if missing:
            raise ValueError(f"the run records no {', '.join(missing)}")
        self._arrays = [np.ctypeslib.as_array(array) for array in arrays]
        self._row = np.empty(len(every))
        self._indices = np.array([every.index(name) for name in self.columns])
        self._blocks = []
        self._filled = self.BLOCK_ROWS

    def append(self, time):
        if self._filled == self.BLOCK_ROWS:
            self._blocks.append(np.empty((self.BLOCK_ROWS, len(self.columns))))
            self._filled = 0
        self._row[0] = time
        self._row[1:] = np.concatenate(self._arrays)
        self._blocks[-1][self._filled] = self._row[self._indices]
        self._filled += 1
        self.rows_written += 1

    def table(self):
        """{column: array} of the rows kept."""
        data = np.concatenate(self._blocks)[:self.rows_written] if self._blocks else \
            np.empty((0, len(self.columns)))
        return {name: data[:, i] for i, name in enumerate(self.columns)}


def cosimulate(ssp, parameter_set, stop_time, step_size, algorithm="default", tolerance=None,
               keep=None):
    """One run of ``ssp``: ({column: array}, wall time of master.simulate in s, the adaptive
    step statistics). The wall time covers instantiation to termination, as
    ``orchestrate run`` reports it, without reading the SSP or writing results."""
    statistics = {}
    with open_system(ssp) as system:
        plan = make_plan(system, parameter_set, 0.0, stop_time, step_size, algorithm,
                         tolerance=tolerance)
        writer = MemoryWriter(keep)
        started = clock.perf_counter()
        master.simulate(plan, writer, statistics=statistics)
        wall_time = clock.perf_counter() - started
    return writer.table(), wall_time, statistics


#: The plant's outputs; every other variable of a run is the controller's output.
PLANT_OUTPUTS = ("x", "y", "z", "theta", "psi", "u", "v", "w", "q", "r", "d_q", "d_r")


def variable(table, name):
    """The column of output ``name`` ("plant.x", "controller.e_v"): a measured value or a
    torque also has a column as the input it is connected to; take the output's."""
    return table[f"{'plant' if name in PLANT_OUTPUTS else 'controller'}.{name}"]
