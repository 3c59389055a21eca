"""Hostile FMU states (docs/fmus.md): a serialized state, or a state pointer, that no live
instance of the FMU could hold is refused before any of it is taken, for the Python FMUs
(FMI 2.0) and the native ones (FMI 2.0 and 3.0), each of the three models.

Each hostile state is built here from a valid one: a valid header with a corrupt mode (taken
unchecked, the next doStep would read out of bounds and crash), truncated or extended
data, another model's state, a parameter outside the range its setter enforces (a negative
mass, which no setter lets through), a NaN in the integrator state, a non-finite time, a broken
refusal text. The refusal names the field; the FMU keeps its own state, its next doStep is
discarded with the refusal (as for a refused value), and a good state set afterwards runs.
The native FMUs return Error from the deserialization; pythonfmu cannot return Error, so the
Python FMUs log the same refusal when the state is set and return OK there.

Then fuzzing (tests/state_fuzz): many thousand mutations of valid states, each process on its
own so that a crash fails the test instead of ending pytest; the native FMUs under
AddressSanitizer and UndefinedBehaviorSanitizer, and a subset under valgrind.
"""

import json
import math
import re
import struct
import sys
import time
from pathlib import Path

import pytest

from auv_cosim import registry

from orchestrate.fmi.driver import DISCARD, ERROR, OK
from orchestrate.fmi.driver import FmuDriver as Driver

sys.path.insert(0, str(Path(__file__).parent / "state_fuzz"))
from state_fuzz import (build_native_fuzzer, run_native_fuzzer, run_python_fuzzer,  # noqa: E402
                        sanitizers_available)

#: Every registered model with a native twin: its misuses are answered by Python and C alike.
MODELS = tuple(name for name, model in registry.MODELS.items() if model.native)
CONTROLLERS = tuple(model.name for model in registry.controllers() if model.native)
IMPLEMENTATIONS = ("python", "native-fmi2", "native-fmi3")
NATIVE_HEADER = struct.Struct("<8sII64s64s")  # fmu_state.c: magic, format, payload bytes, identifier, token
ELEMENT = {"d": struct.Struct("<d"), "i": struct.Struct("<i"), "b": struct.Struct("<B")}
STEP = 0.01
SUFFIX = {2: "_native", 3: "_fmi3"}


def native(native_fmus, model, fmi_version):
    return native_fmus[model + SUFFIX[fmi_version]]


# ------------------------------------------------------------------ the two serialized forms
def native_records(blob):
    """{name: (type, count, offset of the first element)} of a native serialized state."""
    records, at = {}, NATIVE_HEADER.size
    while at < len(blob):
        length = blob[at]
        name = blob[at + 1:at + 1 + length].decode()
        kind = chr(blob[at + 1 + length])
        count = int.from_bytes(blob[at + 2 + length:at + 6 + length], "little")
        records[name] = (kind, count, at + 6 + length)
        at += 6 + length + count * (ELEMENT[kind].size if kind in ELEMENT else 1)
    return records


def native_with(blob, field, value):
    """``blob`` with one element of a record replaced: ``field`` is a name or (name, index);
    a Python internal name ('phi') finds the native record of its part ('guidance.phi'), before
    a variable of the same name (the ME state variable 'xi_q' shows 'law.xi_q')."""
    name, index = field if isinstance(field, tuple) else (field, 0)
    records = native_records(blob)
    (name,) = [n for n in records if n.endswith("." + name)] or [n for n in records if n == name]
    kind, count, offset = records[name]
    blob = bytearray(blob)
    if kind == "t":
        blob[offset:offset + count] = value
    else:
        ELEMENT[kind].pack_into(blob, offset + index * ELEMENT[kind].size, value)
    return bytes(blob)


def python_with(blob, field, value):
    """``blob`` (a Python FMU's JSON state) with the entry at ``field`` replaced: a top-level
    key, or a parameter or input name, or an internal name with an optional index."""
    state = json.loads(blob)
    name, index = field if isinstance(field, tuple) else (field, None)
    owner = (state if name in state else state["values"] if name in state["values"] else state["internal"])
    if index is None:
        owner[name] = value
    else:
        owner[name][index] = value
    return json.dumps(state).encode()


def fmu_of(implementation, model, project_fmus, native_fmus):
    if implementation == "python":
        if model not in project_fmus:
            pytest.skip(f"{model} is not part of this build")
        return project_fmus[model]
    return native(native_fmus, model, int(implementation[-1]))


_DRIVERS = []


@pytest.fixture(autouse=True)
def free_drivers():
    """Each test's instances freed, their extracted FMUs removed."""
    yield
    while _DRIVERS:
        _DRIVERS.pop().free()


def running(fmu_path, name="instance", steps=20):
    """An instance initialized and stepped ``steps`` times: a live state to start from."""
    driver = Driver(fmu_path, name).initialize()
    _DRIVERS.append(driver)
    for k in range(steps):
        driver.do_step(k * STEP, STEP)
    assert set(driver.statuses) == {OK}, driver.messages
    return driver


def serialized(driver):
    return bytes(driver.serialize(driver.get_state()))


def offered(driver, blob):
    """Hand ``blob`` to the FMU as a master restoring it would: deserialize and, if a state
    comes back, set it. The messages logged on the way."""
    before = len(driver.messages)
    state = driver.call(driver.deserialize, blob)
    if state is not None:
        driver.call(driver.set_state, state)
    return [message for _, message in driver.messages[before:]]


def assert_refused_and_kept(driver, implementation, blob, fragment):
    """``blob`` is refused with a message naming ``fragment``; the FMU keeps its state, discards
    its next step, and runs again from a good state."""
    good = driver.get_state()
    outputs = driver.get(*driver.outputs)
    statuses = len(driver.statuses)
    messages = offered(driver, blob)
    assert any(re.search(r"fmi(2DeSerializeFMUstate|3DeserializeFMUState): state refused: .*" + re.escape(fragment), m)
               for m in messages), messages
    # native: Error from the deserialization; Python: OK from both calls, the refusal logged
    assert driver.statuses[statuses:] == ([ERROR] if implementation != "python" else [OK, OK])
    assert driver.get(*driver.outputs) == outputs
    time_now = 20 * STEP
    driver.do_step(time_now, STEP)
    assert driver.statuses[-1] == DISCARD and driver.logged("discarded", "state refused")
    driver.set_state(good)
    driver.do_step(time_now, STEP)
    assert driver.statuses[-1] == OK
    driver.set_state(good)  # as it was


# ------------------------------------------------------------------ the hostile states
#: (what, models, field, (Python value, native value), the refusal's words). A field is a name
#: (a top-level entry or record, a parameter, an input, an internal entry) or (name, index), or
#: {"python": field, "native": field} where the two name it differently.
HOSTILE_FIELDS = [
    ("valid header, corrupt mode", MODELS, "mode", ("flying", 7), "mode = "),
    ("negative mass", MODELS, "m", (-1.0, -1.0), "parameter 'm' = -1.0: it must be > 0"),
    ("damping of the wrong sign", MODELS, "Y_v", (300.0, 300.0), "parameter 'Y_v' = 300.0: it must be <= 0"),
    ("pitch bound above 1", ("AuvPlant",), "plant_min_cos_theta", (1.5, 1.5),
     "parameter 'plant_min_cos_theta' = 1.5: it must be <= 1"),
    ("path type out of range", CONTROLLERS, "path_type", (3, 3), "parameter 'path_type' = 3: it must be <= 2"),
    ("NaN input", ("AuvPlant",), "tau_q", (math.nan, math.nan), "input 'tau_q' = nan: it is not finite"),
    ("NaN integrator state", ("AuvPlant",), ("state", 3), (math.nan, math.nan),
     "internal 'state[3]' = nan: it must be finite"),
    ("infinite applied torque", ("AuvPlant",), {"python": ("applied", 0), "native": "applied_q"},
     (math.inf, math.inf), "= inf: it must be finite"),
    ("infinite helix angle", CONTROLLERS, "phi", (math.inf, math.inf), "= inf: it must be finite"),
    ("non-finite time", MODELS, "time", (math.inf, -math.inf), "time = "),
]
CASES = [pytest.param(model, field, values, fragment, id=f"{what}-{model}")
         for what, models, field, values, fragment in HOSTILE_FIELDS for model in models]


@pytest.mark.parametrize("implementation", IMPLEMENTATIONS)
@pytest.mark.parametrize("model, field, values, fragment", CASES)
def test_a_state_with_a_field_no_live_instance_holds_is_refused_naming_the_field(
        project_fmus, native_fmus, implementation, model, field, values, fragment):
    driver = running(fmu_of(implementation, model, project_fmus, native_fmus))
    blob = serialized(driver)
    if isinstance(field, dict):
        field = field["python" if implementation == "python" else "native"]
    if implementation == "python":
        hostile = python_with(blob, field, values[0])
    else:
        hostile = native_with(blob, field, values[1])
    assert_refused_and_kept(driver, implementation, hostile, fragment)


@pytest.mark.parametrize("implementation", IMPLEMENTATIONS)
@pytest.mark.parametrize("model", MODELS)
def test_truncated_or_extended_data_is_refused(project_fmus, native_fmus, implementation, model):
    driver = running(fmu_of(implementation, model, project_fmus, native_fmus))
    blob = serialized(driver)
    for size in (0, 1, 100, NATIVE_HEADER.size, NATIVE_HEADER.size + 1, len(blob) // 2, len(blob) - 1):
        assert_refused_and_kept(driver, implementation, blob[:size], "")
    assert_refused_and_kept(driver, implementation, blob + b"\0", "")


@pytest.mark.parametrize("implementation", IMPLEMENTATIONS)
@pytest.mark.parametrize("source, target", [("AuvPlant", "SpController"), ("SpController", "AuvPlant"),
                                            ("SpController", "BacksteppingController")])
def test_another_models_state_is_refused(project_fmus, native_fmus, implementation, source, target):
    blob = serialized(running(fmu_of(implementation, source, project_fmus, native_fmus), "source"))
    driver = running(fmu_of(implementation, target, project_fmus, native_fmus), "target")
    identifier = source if implementation == "python" else source + ("_native" if implementation[-1] == "2" else "_fmi3")
    assert_refused_and_kept(driver, implementation, blob, f"it is a state of '{identifier}'")


@pytest.mark.parametrize("implementation", IMPLEMENTATIONS)
def test_a_state_pointer_of_another_model_is_refused_by_set_fmu_state(project_fmus, native_fmus, implementation):
    plant = running(fmu_of(implementation, "AuvPlant", project_fmus, native_fmus), "plant")
    controller = running(fmu_of(implementation, "SpController", project_fmus, native_fmus), "controller")
    before = len(controller.statuses)
    controller.call(controller.set_state, plant.get_state())
    assert controller.statuses[before:] == ([OK] if implementation == "python" else [ERROR])
    assert controller.logged("SetFMUstate: state refused: it is not a state of SpController") or controller.logged(
        "fmi3SetFMUState: state refused: it is not a state of SpController")
    controller.do_step(20 * STEP, STEP)
    assert controller.statuses[-1] == DISCARD


def test_a_native_fmi2_state_is_refused_by_the_fmi3_twin(native_fmus):
    blob = serialized(running(native(native_fmus, "AuvPlant", 2)))
    driver = running(native(native_fmus, "AuvPlant", 3))
    assert_refused_and_kept(driver, "native-fmi3", blob,
                            "it is not a state of AuvPlant_fmi3: it is a state of 'AuvPlant_native'")


@pytest.mark.parametrize("fmi_version", (2, 3))
def test_a_native_refusal_text_must_be_terminated_and_kept_only_with_its_flag(native_fmus, fmi_version):
    driver = running(native(native_fmus, "SpController", fmi_version))
    blob = serialized(driver)
    size = native_records(blob)["refusal"][1]
    assert_refused_and_kept(driver, "native", native_with(blob, "refusal", b"A" * size),
                            "'refusal' is not a text: no NUL in its 2048 bytes")
    assert_refused_and_kept(driver, "native", native_with(blob, "refusal", b"stale\0" + bytes(size - 6)),
                            "a refusal text but flag 'refused' = 0")
    assert_refused_and_kept(driver, "native", native_with(blob, "refused", 2), "flag 'refused' = 2: it must be 0 or 1")
    assert_refused_and_kept(driver, "native", native_with(blob, "has_phi_0", 7),
                            "internal 'guidance.has_phi_0' = 7: it must be 0 or 1")


def test_the_deserialized_state_is_taken_whole_and_only_then(native_fmus, project_fmus):
    """A state read back from its own bytes, after a refused one, continues the run exactly."""
    for path in (native(native_fmus, "AuvPlant", 2), native(native_fmus, "AuvPlant", 3), project_fmus["AuvPlant"]):
        driver = running(path)
        blob = serialized(driver)
        reference = [driver.do_step(20 * STEP + k * STEP, STEP) or driver.get("x", "theta", "q") for k in range(5)]
        offered(driver, native_with(blob, "mode", 9) if "native" in path.stem or "fmi3" in path.stem
                else python_with(blob, "mode", 9))
        offered(driver, blob)
        again = [driver.do_step(20 * STEP + k * STEP, STEP) or driver.get("x", "theta", "q") for k in range(5)]
        assert again == reference


# ------------------------------------------------------------------ what a live instance can hold
@pytest.mark.parametrize("implementation", IMPLEMENTATIONS)
@pytest.mark.parametrize("model", CONTROLLERS)
def test_python_and_native_declare_the_same_internal_state(project_fmus, native_fmus, implementation, model):
    """Every internal entry of the Python FMU exists in the native one, and a NaN there is
    refused by both or taken by both: the law's integrator states, and the unlimited commands
    of a law whose actuators saturate, may overflow in a live instance (taken), the guidance
    angles and rates cannot (refused)."""
    internal = json.loads(serialized(running(project_fmus[model])))["internal"]
    verdicts = {}
    for key, value in internal.items():
        field = (key, 0) if isinstance(value, list) else key
        driver = running(fmu_of(implementation, model, project_fmus, native_fmus))
        blob = serialized(driver)
        hostile = python_with(blob, field, math.nan) if implementation == "python" else native_with(blob, field, math.nan)
        verdicts[key] = any("state refused" in m for m in offered(driver, hostile))
    assert verdicts == {key: not key.startswith(("xi_", "rates", "estimate", "law_commands")) for key in internal}


@pytest.mark.parametrize("implementation", IMPLEMENTATIONS)
@pytest.mark.parametrize("field, value, words", [
    ("integration_step", 1e-12, "takes up to 1e+10 RK4 steps, more than 1000000"),
    ("noise_slot", 1e-9, "noise slots of 1e-09 s takes up to 1e+07 RK4 steps, more than 1000000"),
    ("time", 1e300, "noise slots of 0.1 s from t = 0, beyond 2^53")])
def test_a_state_a_live_plant_can_hold_but_not_step_is_taken_and_its_step_refused_at_once(
        project_fmus, native_fmus, implementation, field, value, words):
    """A tiny integration step or noise slot (in range: > 0) or a huge time is a state a live
    plant can reach through its setters; it is taken, and its step is refused at once instead
    of running for hours or indexing noise slots the time cannot tell apart."""
    driver = running(fmu_of(implementation, "AuvPlant", project_fmus, native_fmus))
    blob = serialized(driver)
    hostile = python_with(blob, field, value) if implementation == "python" else native_with(blob, field, value)
    assert not any("state refused" in m for m in offered(driver, hostile))
    started = time.perf_counter()
    driver.do_step(value if field == "time" else 20 * STEP, STEP)
    assert driver.statuses[-1] == DISCARD and driver.logged(words), driver.messages[-2:]
    assert time.perf_counter() - started < 5.0


# ------------------------------------------------------------------ fuzzing, each run in a process of its own
NATIVE_FUZZ_COUNT = 20_000
PYTHON_FUZZ_COUNT = 10_000
VALGRIND_FUZZ_COUNT = 200


def assert_ran_clean(run, count):
    assert not run.crashed, f"{run.summary()}\n{run.stderr}"
    total = run.total
    assert total["tried"] == count and total["refused"] + total["accepted"] == count
    assert total["stepped"] == total["accepted"]
    assert total["refused"] > count // 4 and total["accepted"] > count // 20, run.counts  # both paths exercised


@pytest.fixture(scope="module")
def native_fuzzers(native_fmus, tmp_path_factory):
    folder = tmp_path_factory.mktemp("state_fuzz")
    if not sanitizers_available(folder):
        pytest.fail("AddressSanitizer's runtime is needed (libasan8; `make setup-test` installs it)")
    return {name: build_native_fuzzer(path, folder) for name, path in native_fmus.items()}


@pytest.mark.parametrize("name", [f"{model}{suffix}" for model in MODELS for suffix in ("_native", "_fmi3")])
def test_fuzzed_native_states_never_crash_under_address_sanitizer(native_fuzzers, name):
    if name not in native_fuzzers:
        pytest.skip(f"{name} is not part of this build")
    run = run_native_fuzzer(native_fuzzers[name], NATIVE_FUZZ_COUNT, seed=13)
    assert_ran_clean(run, NATIVE_FUZZ_COUNT)
    truncated = run.counts["truncation/extension"]
    assert truncated["refused"] == truncated["tried"]  # a native state has one size


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.slow
def test_fuzzed_python_states_never_crash(project_fmus, model):
    if model not in project_fmus:
        pytest.skip(f"{model} is not part of this build")
    run = run_python_fuzzer(project_fmus[model], PYTHON_FUZZ_COUNT, seed=13)
    assert_ran_clean(run, PYTHON_FUZZ_COUNT)


def test_fuzzed_native_states_run_clean_under_valgrind(native_fmus, tmp_path):
    for name, path in native_fmus.items():
        run = run_native_fuzzer(build_native_fuzzer(path, tmp_path, sanitize=False), VALGRIND_FUZZ_COUNT, seed=31,
                                valgrind=True, watchdog=60)
        assert_ran_clean(run, VALGRIND_FUZZ_COUNT)
        assert "ERROR SUMMARY: 0 errors" in run.stderr, run.stderr
