"""Every coupling scheme's results, kept as a reference that a change of the master must
match bit for bit (tests/test_schemes.py compares against scheme_reference.json).

A case is one run: a system, the options of ``orchestrate.run`` and the loop ("python" or
"compiled", each where it applies). Its record holds, per results column, a SHA-256 digest
of the column's doubles and the last row's value in full ``repr``, so that a mismatch says
which column of which case differs, and by how much at the end.

The systems: the native AUV system (its FMUs built from C here, as CI builds them) and a
toy system with an algebraic loop (two feedthrough gains feeding each other, an integrator
fed by the loop), built from tests/fmus.

    python tests/scheme_reference.py --write   # record the current code's results
    python tests/scheme_reference.py           # compare against the file, print differences
"""

import argparse
import hashlib
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

TESTS = Path(__file__).resolve().parent
REFERENCE = TESTS / "scheme_reference.json"
if str(TESTS) not in sys.path:
    sys.path.insert(0, str(TESTS))

#: The AUV system for this long: enough steps for every scheme to part from the others.
AUV_STOP_TIME = 5.0
GAIN = [("u", "input"), ("y", "output")]
ACCUMULATOR = [("u", "input", "m/s"), ("x", "output", "m")]
#: (case name, system, options, loops): "auv" or "loop"; the loops it runs with.
BOTH, PYTHON = ("python", "compiled"), ("python",)
CASES = [
    ("auv default", "auv", dict(algorithm="default"), BOTH),
    ("auv jacobi", "auv", dict(algorithm="jacobi"), BOTH),
    ("auv gauss-seidel", "auv", dict(algorithm="gauss-seidel"), BOTH),
    ("auv gauss-seidel controller first", "auv", dict(algorithm="gauss-seidel", order=["controller", "plant"]), BOTH),
    ("auv default every 10th step", "auv", dict(algorithm="default", output_interval=0.1), BOTH),
    ("auv adaptive", "auv", dict(algorithm="adaptive", tolerance=1e-4), PYTHON),
    ("loop default iterated", "loop", dict(algorithm="default", iterate_loops=True), PYTHON),
    ("loop jacobi", "loop", dict(algorithm="jacobi"), BOTH),
    ("loop jacobi iterated", "loop", dict(algorithm="jacobi", iterate_loops=True), BOTH),
    ("loop gauss-seidel", "loop", dict(algorithm="gauss-seidel"), BOTH),
    ("loop gauss-seidel iterated", "loop", dict(algorithm="gauss-seidel", iterate_loops=True), BOTH),
    ("loop adaptive iterated", "loop", dict(algorithm="adaptive", iterate_loops=True, step_size=0.1), PYTHON),
]


def auv_system(folder):
    """The native AUV system (auv_sp_native), its FMUs built from C into ``folder``."""
    from auv_cosim.native_build import build_native_fmus, build_native_ssps
    fmus = build_native_fmus(Path(folder) / "fmus")
    return build_native_ssps(fmu_dir=Path(next(iter(fmus.values()))).parent,
                             ssp_dir=Path(folder) / "ssp")["auv_sp_native"]


def toy_fmus(folder):
    """The toy FMUs the loop system needs, built from tests/fmus into ``folder``."""
    from orchestrate.fmi.pythonfmu_build import build_python_fmu
    return {name: build_python_fmu(TESTS / "fmus" / f"{name}.py", folder) for name in ("Gain", "Accumulator")}


def loop_system(folder, fmus):
    """g1.y = 0.5 g2.y + 1 and g2.y = 0.4 g1.y + 2, an algebraic loop; acc integrates g2.y.
    Iterated, the loop sits at g1.y = 2.5 from the start; as a delay (jacobi, gauss-seidel)
    it reaches that point by point, and acc.x shows the difference."""
    from conftest import parameter_bindings_xml, write_ssd
    bindings = parameter_bindings_xml(inline=[("loop", {"g1.k": 0.5, "g1.b": 1.0, "g2.k": 0.4, "g2.b": 2.0})])
    return write_ssd(Path(folder) / "loop", fmus,
                     {"g1": ("Gain", GAIN), "g2": ("Gain", GAIN), "acc": ("Accumulator", ACCUMULATOR)},
                     [("g1.y", "g2.u"), ("g2.y", "g1.u"), ("g2.y", "acc.u")],
                     experiment=(0.0, 2.0, 0.1), system_bindings=bindings)


def column_record(values):
    """A column as its digest and its last value."""
    values = np.ascontiguousarray(values, dtype=np.float64)
    return {"sha256": hashlib.sha256(values.tobytes()).hexdigest(),
            "last": repr(float(values[-1])) if len(values) else None}


def case_record(ssp, options, loop):
    """The record of one run: its row count and each column's record."""
    from orchestrate import api
    outcome = api.run(ssp, loop=loop, record_all=True, **options)
    if not outcome.ok:
        raise RuntimeError(f"{ssp} {options} {loop}: {outcome.error}")
    result = outcome.result
    return {"rows": len(result.data),
            "columns": {name: column_record(result.data[:, i]) for i, name in enumerate(result.columns)}}


def records(auv_ssp, loop_folder):
    """{"case name / loop": record} of every case, on these systems."""
    systems = {"auv": (auv_ssp, {"stop_time": AUV_STOP_TIME}), "loop": (loop_folder, {})}
    return {f"{name} / {loop}": case_record(systems[system][0], {**systems[system][1], **options}, loop)
            for name, system, options, loops in CASES for loop in loops}


def differences(expected, found):
    """Lines saying where ``found`` parts from ``expected`` (none: they agree)."""
    lines = []
    for case in sorted(set(expected) | set(found)):
        if case not in found or case not in expected:
            lines.append(f"{case}: only in the {'reference' if case in expected else 'new results'}")
            continue
        old, new = expected[case], found[case]
        if old["rows"] != new["rows"]:
            lines.append(f"{case}: {new['rows']} rows, the reference has {old['rows']}")
        if list(old["columns"]) != list(new["columns"]):
            lines.append(f"{case}: columns {list(new['columns'])}, the reference has {list(old['columns'])}")
        for column, record in old["columns"].items():
            if new["columns"].get(column, record) != record:
                lines.append(f"{case}: column {column} differs, last value {new['columns'][column]['last']} "
                             f"where the reference has {record['last']}")
    return lines


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--write", action="store_true", help=f"record the results into {REFERENCE.name}")
    arguments = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        found = records(auv_system(folder), loop_system(folder, toy_fmus(Path(folder) / "toy")))
    if arguments.write:
        REFERENCE.write_text(json.dumps(found, indent=1) + "\n")
        print(f"{len(found)} runs recorded in {REFERENCE}")
        return 0
    lines = differences(json.loads(REFERENCE.read_text()), found)
    print("\n".join(lines) or f"all {len(found)} runs agree with {REFERENCE}")
    return 1 if lines else 0


if __name__ == "__main__":
    sys.exit(main())
