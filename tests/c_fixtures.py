"""The C fixture FMUs of tests/check_fixtures, compiled for the tests that use them
(the compliance checks', the master's Model Exchange tests)."""

import sys
import tempfile
import zipfile
from pathlib import Path

import fmpy

FIXTURES = Path(__file__).resolve().parent / "check_fixtures"
#: the folder of misbehave.h (the hostile test FMUs' misdeeds)
MISBEHAVE = Path(__file__).resolve().parent / "fmus" / "c"

#: C fixture FMU name -> (source, the BROKEN_* macro compiled in, or None for the correct one[,
#: its modelDescription when not <source>.xml])
C_FIXTURES = {
    "Lag2": ("Lag2", None),
    "Lag3": ("Lag3", None),
    "Lag2_segfault": ("Lag2", "BROKEN_SEGFAULT_IN_DO_STEP"),
    "Lag2_endless": ("Lag2", "BROKEN_ENDLESS_DO_STEP"),
    "Lag2_missing_exports": ("Lag2", "BROKEN_MISSING_EXPORTS"),
    "Lag2_shared_state": ("Lag2", "BROKEN_SHARED_STATE"),
    "Lag2_unreadable_parameter": ("Lag2", "BROKEN_UNREADABLE_PARAMETER"),
    "Lag3_unreadable_time": ("Lag3", "BROKEN_UNREADABLE_TIME"),
    "Lag2_ignored_start": ("Lag2", "BROKEN_IGNORED_START"),
    "LagME2": ("LagME2", None),
    "LagME2_nan_derivative": ("LagME2", "BROKEN_NAN_DERIVATIVE"),
    "LagME2_states_ignored": ("LagME2", "BROKEN_STATES_IGNORED"),
    "LagME2_zero_nominal": ("LagME2", "BROKEN_ZERO_NOMINAL"),
    "LagME2_wrong_derivative": ("LagME2", "BROKEN_WRONG_DERIVATIVE"),
    "LagME2_no_continuous_time": ("LagME2", "BROKEN_NO_CONTINUOUS_TIME"),
    "LagME2_idle_indicator": ("LagME2", "BROKEN_IDLE_EVENT_INDICATOR", "LagME2_indicator"),
    "LagME2_exit_in_derivatives": ("LagME2", "MISBEHAVE_IN_DERIVATIVES=EXIT"),
    "LagME2_abort_in_derivatives": ("LagME2", "MISBEHAVE_IN_DERIVATIVES=ABORT"),
    "LagME2_crash_in_derivatives": ("LagME2", "MISBEHAVE_IN_DERIVATIVES=NULL_WRITE"),
    "LagME2_spin_in_derivatives": ("LagME2", "MISBEHAVE_IN_DERIVATIVES=SPIN"),
}


def build_c_fixture(name, dest_dir):
    """Compile C fixture ``name`` into ``dest_dir``/<name>.fmu with the C test FMUs' helper
    (FMI 3.0 fixtures get fmi3Error stubs for the functions they do not define)."""
    if str(MISBEHAVE) not in sys.path:
        sys.path.insert(0, str(MISBEHAVE))
    from c_fmus import build_library, missing_function_stubs
    source, broken, *description = C_FIXTURES[name]
    fmi3 = source.endswith("3")
    with tempfile.TemporaryDirectory() as scratch:
        sources = [FIXTURES / f"{source}.c"]
        if fmi3:
            stubs = Path(scratch) / "stubs.c"
            stubs.write_text(missing_function_stubs((FIXTURES / f"{source}.c").read_text(), "3.0"))
            sources.append(stubs)
        library = build_library(sources, Path(scratch) / f"{source}.so", [FIXTURES, MISBEHAVE], [broken] if broken else [])
        target = Path(dest_dir) / f"{name}.fmu"
        with zipfile.ZipFile(target, "w") as fmu:
            fmu.write(FIXTURES / f"{(description or [source])[0]}.xml", "modelDescription.xml")
            platform = fmpy.platform_tuple if fmi3 else fmpy.platform
            fmu.write(library, f"binaries/{platform}/{source}.so")
    return target
