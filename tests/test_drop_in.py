"""docs/drop-in.md: its tables are what docs/make_drop_in.py writes from the FMUs
the project builds now, and its reference trajectory is what a fresh `orchestrate run` of
the default closed loop gives (to 1e-9, relative to the value's size where it exceeds 1)."""

import csv
import importlib.util
from pathlib import Path

import numpy as np

from orchestrate.fmi import platforms as fmi_platforms

GENERATOR = Path(__file__).resolve().parent.parent / "docs" / "make_drop_in.py"
TOLERANCE = 1e-9


def generator():
    spec = importlib.util.spec_from_file_location("make_drop_in", GENERATOR)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def read_csv(path):
    with open(path, newline="") as file:
        reader = csv.reader(file)
        header = next(reader)
        return header, np.array([[float(value) for value in row] for row in reader])


def test_the_drop_in_tables_are_what_the_generator_writes_from_the_current_fmus(project_fmus, native_fmus):
    make = generator()
    expected = make.generated_blocks({**project_fmus, **native_fmus})
    written = make.blocks_in(make.DOCUMENT.read_text())
    assert set(written) == set(expected)
    if fmi_platforms.unavailable_platforms():
        print(f"\nplatforms table not compared: {fmi_platforms.unavailable_platforms()}")
        del expected["platforms"], written["platforms"]
    for name in expected:
        assert written[name] == expected[name], f"docs/drop-in.md block '{name}' is out of date: run docs/make_drop_in.py"


def test_the_reference_trajectory_is_what_a_fresh_default_run_gives(native_fmus, tmp_path):
    from auv_cosim.systems import write_auv_ssp
    make = generator()
    ssp = write_auv_ssp("auv_sp", {"AuvPlant": native_fmus["AuvPlant_native"],
                                   "SpController": native_fmus["SpController_native"]}, tmp_path / "auv_sp.ssp")
    fresh_header, fresh = read_csv(make.reference_run(ssp, tmp_path / "run"))
    header, reference = read_csv(make.REFERENCE)
    assert header == fresh_header == ["time", *make.RECORDED]
    assert reference.shape == fresh.shape == (round(make.STOP / make.INTERVAL) + 1, len(header))
    assert np.array_equal(reference[:, 0], fresh[:, 0])
    scale = np.maximum(1.0, np.abs(reference))
    worst = float(np.max(np.abs(fresh - reference) / scale))
    print(f"\nreference trajectory vs a fresh run: max difference {worst:.3g} (relative where |value| > 1)")
    assert worst <= TOLERANCE
