"""Misuse of the FMUs (docs/fmus.md, error handling): every misuse below is driven on the
Python FMU (FMI 2.0) and on its native twins (FMI 2.0 and 3.0), for all three models, and the
answers compared.

The rule both implementations follow (fmu_src/c/fmi/fmi_common.h, orchestrate/python_fmu/slave.py):
a misused call (a value set on an output or a calculated parameter, a value reference that is
not a variable of the call's type, a call in a state where the FMI state machine does not allow
it) changes nothing, is logged with status Error and the same message naming the call (and the
state, or the variable), and is kept, so the next doStep returns Discard with that message.
Both give the same status for every misuse that pythonfmu lets the Python FMU answer alike:
a doStep with a bad step or from the wrong time (Discard), a String access (Error, not
kept), the calls the state machine allows (OK).

What pythonfmu 0.7 does not let the Python FMU answer, and the standard does not let the native
one answer otherwise, is pinned in PYTHONFMU_ANSWERS: the misused call itself returns fmi2OK
from the Python FMU (fmi2Discard from a doStep), where the native FMU returns Error, as FMI 3.0
requires of a call "not allowed in the current state" and FMI 2.0 and 3.0 of "a wrong value
reference". pythonfmu returns fmi2Fatal for any Python exception and OK or Discard otherwise:
Fatal ("the model computations are irreparably corrupted for all FMU instances") would be a
lie, so the Python FMU logs, keeps and answers OK.
"""

import math
from dataclasses import dataclass, field

import pytest

from auv_cosim import registry
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from orchestrate.fmi.driver import DISCARD, ERROR, OK
from orchestrate.fmi.driver import FmuDriver as Driver
from orchestrate.fmi.log import shared_callbacks

#: Every registered model with a native twin: its misuses are answered by Python and C alike.
MODELS = tuple(name for name, model in registry.MODELS.items() if model.native)
STEP = 0.01
NO_VARIABLE = 9999
SUFFIX = {2: "_native", 3: "_fmi3"}
#: An output of each model, and a parameter, that misuses set.
OUTPUT = {"AuvPlant": "x", "SpController": "tau_q", "BacksteppingController": "tau_r", "SpAntiWindupController": "tau_q",
          "BacksteppingAntiWindupController": "tau_r"}
#: (Python FMU's status, native FMU's status) of a misused call where they cannot be the same.
PYTHONFMU_ANSWERS = {"call": (OK, ERROR), "doStep": (DISCARD, ERROR)}
FMI3_NAMES = {"fmi3GetFloat64": "fmi2GetReal", "fmi3SetFloat64": "fmi2SetReal", "fmi3GetInt32": "fmi2GetInteger",
              "fmi3SetInt32": "fmi2SetInteger", "fmi3GetBoolean": "fmi2GetBoolean", "fmi3SetBoolean": "fmi2SetBoolean",
              "fmi3DoStep": "fmi2DoStep", "fmi3EnterInitializationMode": "fmi2EnterInitializationMode",
              "fmi3ExitInitializationMode": "fmi2ExitInitializationMode", "fmi3Terminate": "fmi2Terminate"}


# ------------------------------------------------------------------ the misuses
@dataclass(frozen=True)
class Misuse:
    state: str    # where the FMU is when it is misused
    kind: str     # "call" or "doStep": which PYTHONFMU_ANSWERS pair applies
    act: object   # act(driver, model)
    fmi2_only: bool = False  # FMI 3.0 has no such call (setupExperiment) or no Python twin
    models: tuple = MODELS


MISUSES = {}


def misuse(state, kind="call", **options):
    def register(act):
        MISUSES[act.__name__.replace("_", " ")] = Misuse(state, kind, act, **options)
        return act
    return register


def typed(driver, verb, type_name):
    """The driver's fmpy getter or setter of an FMI 2.0 type, under its FMI version's name."""
    fmi3 = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}
    return getattr(driver.slave, verb + (type_name if driver.version == 2 else fmi3[type_name]))


@misuse("stepping")
def set_an_output(driver, model):
    driver.set(OUTPUT[model], 1.0)


@misuse("stepping", models=("SpController",))
def set_a_calculated_parameter(driver, model):
    driver.set("k8", 1.0)


@misuse("stepping")
def set_a_fixed_parameter_after_initialization(driver, model):
    driver.set("m", 200.0)


@misuse("stepping")
def set_a_nan_input(driver, model):
    driver.set("tau_q" if model == "AuvPlant" else "theta", math.nan)


@misuse("stepping")
def get_a_value_reference_that_is_no_variable(driver, model):
    driver.call(typed(driver, "get", "Real"), [NO_VARIABLE])


@misuse("stepping")
def set_a_value_reference_that_is_no_variable(driver, model):
    driver.call(typed(driver, "set", "Real"), [NO_VARIABLE], [1.0])


@misuse("stepping")
def get_an_integer_that_is_no_variable(driver, model):
    driver.call(typed(driver, "get", "Integer"), [NO_VARIABLE])


@misuse("stepping")
def set_a_boolean_that_is_no_variable(driver, model):
    driver.call(typed(driver, "set", "Boolean"), [NO_VARIABLE], [True])


@misuse("stepping")
def get_a_real_as_an_integer(driver, model):
    driver.call(typed(driver, "get", "Integer"), [driver.references["m"]])


@misuse("stepping")
def set_a_real_as_a_boolean(driver, model):
    driver.call(typed(driver, "set", "Boolean"), [driver.references["m"]], [True])


@misuse("stepping", fmi2_only=True)
def get_a_string(driver, model):
    driver.call(driver.slave.getString, [driver.references["m"]])


@misuse("stepping", fmi2_only=True)
def set_a_string(driver, model):
    driver.call(driver.slave.setString, [driver.references["m"]], ["text"])


@misuse("stepping", kind="doStep")
def step_by_zero(driver, model):
    driver.do_step(STEP, 0.0)


@misuse("stepping", kind="doStep")
def step_by_nan(driver, model):
    driver.do_step(STEP, math.nan)


@misuse("stepping", kind="doStep")
def step_from_the_wrong_time(driver, model):
    driver.do_step(5.0, STEP)


@misuse("instantiated")
def get_before_initialization(driver, model):
    driver.get(OUTPUT[model])


@misuse("terminated")
def set_an_input_after_terminate(driver, model):
    driver.set("tau_q" if model == "AuvPlant" else "x", 1.0)


#: The life-cycle calls, each with the states in which the FMI 2.0 and 3.0 co-simulation state
#: machines do not allow it: every pair is a misuse.
LIFE_CYCLE = {
    "set up the experiment": (lambda driver: driver.setup(3.0), ("initialization", "stepping", "terminated")),
    "enter initialization": (lambda driver: driver.enter_initialization(), ("initialization", "stepping", "terminated")),
    "exit initialization": (lambda driver: driver.exit_initialization(), ("instantiated", "stepping", "terminated")),
    "terminate": (lambda driver: driver.call(driver.slave.terminate), ("instantiated", "initialization", "terminated")),
    "step": (lambda driver: driver.do_step(STEP if driver.stepped else 0.0, STEP),
             ("instantiated", "initialization", "terminated")),
}
for _call, (_act, _states) in LIFE_CYCLE.items():
    for _state in _states:
        MISUSES[f"{_call} in state {_state}"] = Misuse(
            _state, "doStep" if _call == "step" else "call", lambda driver, model, act=_act: act(driver),
            fmi2_only=_call == "set up the experiment")  # FMI 3.0 takes the start time on entering


# what the state machine allows: the same OK from both, nothing logged
@misuse("terminated")
def get_an_output_after_terminate(driver, model):
    driver.get(OUTPUT[model])


@misuse("instantiated")
def get_the_fmu_state_before_initialization(driver, model):
    driver.call(driver.get_state)


# ------------------------------------------------------------------ driving them
@dataclass
class Answers:
    statuses: list = field(default_factory=list)   # of the misused call(s)
    messages: list = field(default_factory=list)   # logged by them
    follow_up: list = field(default_factory=list)  # statuses of the calls on to the next step


def in_state(driver, state):
    if state in ("initialization", "stepping", "terminated"):
        driver.setup()
        driver.enter_initialization()
    driver.stepped = state in ("stepping", "terminated")
    if driver.stepped:
        driver.exit_initialization()
        driver.do_step(0.0, STEP)
    if state == "terminated":
        driver.call(driver.slave.terminate)
    assert set(driver.statuses) <= {OK}, driver.messages
    del driver.statuses[:]


def on_to_the_next_step(driver, state):
    """The calls a master that goes on makes, up to and including the next step."""
    if state == "terminated":
        driver.call(driver.slave.reset)
    if state in ("instantiated", "terminated"):
        driver.setup()
        driver.enter_initialization()
    if state != "stepping":
        driver.exit_initialization()
    driver.do_step(STEP if state == "stepping" else 0.0, STEP)


def answers(fmu_path, model, name):
    chosen = MISUSES[name]
    driver = Driver(fmu_path, "instance")
    in_state(driver, chosen.state)
    logged = len(driver.messages)
    chosen.act(driver, model)
    result = Answers(list(driver.statuses), [text for _, text in driver.messages[logged:]])
    done = len(driver.statuses)
    on_to_the_next_step(driver, chosen.state)
    result.follow_up = driver.statuses[done:]
    driver.free()
    return result


def as_python_says_it(message, identifier, model):
    for fmi3_name, fmi2_name in FMI3_NAMES.items():
        message = message.replace(fmi3_name, fmi2_name)
    return message.replace(identifier, model)


def native(native_fmus, model, fmi_version):
    return native_fmus[model + SUFFIX[fmi_version]]


CASES = [pytest.param(name, model, version, id=f"{name}-{model}-native-fmi{version}")
         for name, chosen in MISUSES.items() for model in chosen.models for version in (2, 3)
         if version == 2 or not chosen.fmi2_only]


@pytest.mark.parametrize("name, model, fmi_version", CASES)
def test_python_and_native_fmus_answer_each_misuse_alike(project_fmus, native_fmus, name, model, fmi_version):
    if model not in project_fmus:
        pytest.skip(f"{model} is not part of this build")
    python = answers(project_fmus[model], model, name)
    native_answers = answers(native(native_fmus, model, fmi_version), model, name)
    identifier = model + SUFFIX[fmi_version]
    # the same message, naming the call and the state or the variable
    assert [as_python_says_it(m, identifier, model) for m in native_answers.messages] == python.messages
    # the same status, or the pair pythonfmu leaves (Error is what the standard asks for)
    limit = PYTHONFMU_ANSWERS[MISUSES[name].kind]
    assert len(python.statuses) == len(native_answers.statuses)
    for python_status, native_status in zip(python.statuses, native_answers.statuses):
        assert python_status == native_status or (python_status, native_status) == limit, \
            (python.statuses, native_answers.statuses)
    # a misuse is kept by both: the same answers on the way to the next step, which is
    # discarded (after terminate the master resets first, which clears it)
    assert native_answers.follow_up == python.follow_up
    if python.messages:
        kept = ERROR in native_answers.statuses and "not provided" not in python.messages[0]
        expected = DISCARD if kept and MISUSES[name].state != "terminated" else OK
        assert python.follow_up[-1] == expected, python.messages
    else:
        assert python.statuses == native_answers.statuses == [OK]


def test_every_refused_misuse_names_the_call_and_where_it_went_wrong(project_fmus):
    """The messages themselves, on the Python plant (the native ones equal them, above)."""
    expected = {
        "set an output": "fmi2SetReal: output 'x' cannot be set",
        "get a value reference that is no variable": "fmi2GetReal: value reference 9999 is not a variable of AuvPlant",
        "get a real as an integer": "fmi2GetInteger: value reference 0 is 'm' of type Real, not Integer",
        "step in state terminated": "fmi2DoStep called in state 'terminated'; it is allowed in state 'stepping' only",
        "set an input after terminate": "fmi2SetReal called in state 'terminated'; it is allowed in state "
                                        "'instantiated', 'initialization', 'stepping' only",
        "enter initialization in state stepping": "fmi2EnterInitializationMode called in state 'stepping'; it is "
                                                  "allowed in state 'instantiated' only",
        "step in state instantiated": "fmi2DoStep called in state 'instantiated'; initialization must be exited first",
        "set up the experiment in state initialization": "fmi2SetupExperiment called in state 'initialization'; it "
                                                         "is allowed in state 'instantiated' only",
        "get a string": "fmi2GetString is not provided by AuvPlant: it has no String variables",
    }
    for name, words in expected.items():
        assert answers(project_fmus["AuvPlant"], "AuvPlant", name).messages == [f"instance: {words}"], name


# ------------------------------------------------------------------ what only pythonfmu's C side answers
def bare_python_fmu(fmu_path, guid):
    description = read_model_description(str(fmu_path))
    slave = FMU2Slave(guid=guid, unzipDirectory=extract(str(fmu_path)),
                      modelIdentifier=description.coSimulation.modelIdentifier, instanceName="bare")
    return slave


def test_what_pythonfmu_answers_without_the_python_fmu_is_as_documented(project_fmus, native_fmus):
    """Calls pythonfmu 0.7's C++ answers itself, never reaching the Python FMU: it instantiates
    whatever GUID it is given, and refuses fmi2GetStatus with Error ('not supported'), where the
    native FMU refuses the wrong GUID and answers Discard ('not able to return the required
    status information', FMI 2.0). If this fails, pythonfmu has changed and the README's list
    of differences must follow."""
    python = bare_python_fmu(project_fmus["AuvPlant"], "{00000000-0000-0000-0000-000000000000}")
    python.instantiate(callbacks=shared_callbacks())  # the wrong GUID is not seen
    python.freeInstance()
    with pytest.raises(Exception):
        Driver(native(native_fmus, "AuvPlant", 2), "native", token="{00000000-0000-0000-0000-000000000000}")
    python_driver = Driver(project_fmus["AuvPlant"], "python").initialize()
    native_driver = Driver(native(native_fmus, "AuvPlant", 2), "native").initialize()
    for driver, expected in ((python_driver, [ERROR, OK, OK]), (native_driver, [DISCARD, OK, OK])):
        driver.call(driver.slave.getStatus, 0)         # fmi2DoStepStatus, with no asynchronous step
        driver.call(driver.slave.getBooleanStatus, 3)  # fmi2Terminated
        driver.call(driver.slave.getRealStatus, 2)     # fmi2LastSuccessfulTime
        assert driver.statuses[-3:] == expected
        driver.free()
