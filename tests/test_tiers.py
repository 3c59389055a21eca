"""The fast tier (`make test-fast`: pytest -m "not slow", the contributors' loop) leaves no
package untested: every package and module the distribution installs has a test there that
exercises it."""

import subprocess
import sys

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10: tomli, which pytest itself needs there
    import tomli as tomllib

from conftest import REPOSITORY

#: For each package and top-level module of pyproject.toml, a test of the fast tier that runs
#: its code (the FMU classes and the C sources through the FMUs built from them). A new package
#: fails test_every_package_has_a_test_in_the_fast_tier until it has a line here.
FAST_TEST_OF = {
    "orchestrate": "tests/test_api.py::test_run_gives_the_rows_with_units_causalities_and_models_in_memory",
    "orchestrate.fmi": "tests/test_pythonfmu_loader.py::test_a_python_fmu_runs_in_another_python_than_the_one_that_built_it",
    "orchestrate.ssp": "tests/test_ssp_reader.py::test_parameter_sets_from_ssv_files_and_inline_all_apply_in_order",
    "orchestrate.master": "tests/test_master.py::test_default_scheme_equals_a_hand_written_fmpy_loop_exactly",
    "orchestrate.master.schemes": "tests/test_schemes.py::test_iterate_loops_with_the_default_scheme_is_the_iterate_loops_scheme",
    "orchestrate.master.kernel": "tests/test_kernel.py::test_kernel_writes_the_python_loops_results_byte_for_byte",
    "orchestrate.master.isolation":
        "tests/test_isolation.py::test_an_isolated_fmu_ending_its_worker_fails_the_run_in_one_line_keeping_every_row",
    "orchestrate.results": "tests/test_csv_format.py::test_the_csv_writer_streams_rows_that_read_back_exactly",
    "orchestrate.check": "tests/test_check.py::test_state_round_trip_that_loses_state_is_caught",
    "orchestrate.sweep": "tests/test_hostile_bounds.py::test_a_grid_of_ten_billion_runs_is_refused_before_anything_is_made",
    "orchestrate.cli": "tests/test_cli.py::test_run_writes_results_and_a_complete_sidecar",
    "orchestrate.python_fmu": "tests/test_auv_fmus.py::test_setting_an_output_is_refused_and_the_value_is_not_taken",
    "auv_core": "tests/test_core_equations.py::test_slow_targets_and_quasi_steady_rates_hand_values",
    "auv_cosim": "tests/test_registry.py::test_a_python_fmu_older_than_its_sources_is_built_again_before_a_run",
    "auv_cosim.plant_fmu": "tests/test_auv_fmus.py::test_fmu_runs_on_the_code_it_carries",
    "auv_cosim.controller_fmu": "tests/test_auv_fmus.py::test_fmu_runs_on_the_code_it_carries",
    "auv_cosim.c": "tests/test_native_fmus.py::test_a_varying_communication_step_gives_the_python_plant_outputs",
    "auv_cosim.ssp": "tests/test_ssp_write.py::test_paper_set_is_the_table_defaults_and_the_default_set",
}


def distributed_packages():
    """The packages and top-level modules pyproject.toml installs."""
    setuptools = tomllib.loads((REPOSITORY / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["setuptools"]
    return set(setuptools["packages"]) | set(setuptools.get("py-modules", []))


def test_every_package_has_a_test_in_the_fast_tier():
    packages = distributed_packages()
    assert set(FAST_TEST_OF) == packages, (
        f"packages with no fast test named here: {sorted(packages - set(FAST_TEST_OF))}; "
        f"named here but not installed: {sorted(set(FAST_TEST_OF) - packages)}")
    completed = subprocess.run(
        [sys.executable, "-m", "pytest", "--collect-only", "-q", "-p", "no:cacheprovider", "-m", "not slow",
         *sorted(set(FAST_TEST_OF.values()))], cwd=REPOSITORY, capture_output=True, text=True, timeout=600)
    collected = completed.stdout.splitlines()
    missing = {package: test for package, test in FAST_TEST_OF.items()
               if not any(line == test or line.startswith(test + "[") for line in collected)}
    assert not missing, (f"not in the fast tier (marked slow, renamed or removed): {missing}\n"
                         f"{completed.stdout[-2000:]}{completed.stderr[-2000:]}")
