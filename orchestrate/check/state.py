"""Behaviour checks of the FMU's state: two runs agree, a reset, a state got and set or
serialized restores the run, two instances keep theirs apart."""

import pickle

from ..fmi.termination import TerminateRequested
from .declare import Finding, Questionable, behaviour_check, passed, skipped
from .driver import Driver, instantiated, start_values
from .runs import (Experiment, comparison_steps, continue_run, first_difference, perturbed, reference_trace_file,
                   run, terminated_note)

@behaviour_check(
    "determinism",
    fmi2="no clause: FMI 2.0.3 does not require two runs to agree; a master and §2.1.8 (FMU state) "
         "rely on it, so a difference is a warning",
    fmi3="no clause: FMI 3.0 does not require two runs to agree; a difference is a warning",
    warns="two runs with the same inputs differ (bit for bit, NaN equal to NaN)")
def determinism(unzip_dir, md):
    """A run gives the outputs of the call-sequence run, made in another process, bit for bit
    (without that run, e.g. when it failed: two runs here, one instance after the other)."""
    experiment = Experiment(md)
    steps = comparison_steps(experiment)
    reference = reference_trace_file()
    traces = []
    if reference is not None and reference.exists():
        with open(reference, "rb") as file:
            traces.append(pickle.load(file)[:steps + 1])
    where = "this process and the call-sequence run's" if traces else "both in this process"
    while len(traces) < 2:
        driver = instantiated(unzip_dir, md, f"determinism_{len(traces) + 1}")
        traces.append(run(driver, experiment, steps))
        driver.free()
    difference = first_difference(driver, experiment, *traces)
    if difference:
        raise Questionable(f"two runs with the same inputs differ: {difference}")
    return passed(f"two runs of {len(traces[1]) - 1} steps ({where}) are identical{terminated_note(driver)}")


@behaviour_check(
    "reset",
    fmi2="FMI 2.0.3 §2.1.6 fmi2Reset: the FMU goes into the same state as after fmi2Instantiate",
    fmi3="FMI 3.0 fmi3Reset: the FMU goes into the same state as after instantiation",
    fails="the run after reset differs from the first run: in an output, or in where it asks to "
          "terminate")
def reset(unzip_dir, md):
    """Run, reset, initialize again and rerun: the same outputs as the first run (a run that
    ended on a terminate request is terminated first, as the standard asks of a master)."""
    experiment = Experiment(md)
    steps = comparison_steps(experiment)
    driver = instantiated(unzip_dir, md, "reset")
    first = run(driver, experiment, steps)
    first_end, driver.terminated_at = driver.terminated_at, None
    if first_end is not None:
        driver.require(driver.status(driver.fmu.terminate), f"{driver.prefix}Terminate")
    driver.reset()
    second = run(driver, experiment, steps)
    driver.free()
    if first_end != driver.terminated_at:
        def ending(end, rows):
            return (f"asked to terminate in the step from t = {end:g} s" if end is not None
                    else f"ran {len(rows) - 1} steps")
        raise Finding(f"the run after {driver.prefix}Reset differs from the first run: the first "
                      f"{ending(first_end, first)}, the one after reset {ending(driver.terminated_at, second)} "
                      f"(a reset FMU must be in the state it had after instantiation)")
    difference = first_difference(driver, experiment, first, second)
    if difference:
        raise Finding(f"the run after {driver.prefix}Reset differs from the first run: {difference}")
    return passed(f"the run after reset equals the first ({len(second) - 1} steps){terminated_note(driver)}")


@behaviour_check(
    "get/set FMU state",
    fmi2="FMI 2.0.3 §2.1.8 fmi2GetFMUstate / fmi2SetFMUstate (canGetAndSetFMUstate)",
    fmi3="FMI 3.0 'Getting and Setting the Complete FMU State' (canGetAndSetFMUState)",
    fails="after setting back the state taken halfway, the run differs from the one after taking it",
    skips="canGetAndSetFMUstate is not declared")
def fmu_state(unzip_dir, md):
    """Get the state halfway, run on, set it back and rerun: the same outputs."""
    not_declared = state_not_declared(md, "canGetAndSetFMUstate")
    if not_declared:
        return not_declared
    driver, experiment, middle, steps = halfway(unzip_dir, md, "fmu_state")
    state = driver.get_state()
    first = continue_run(driver, experiment, middle, steps)
    driver.set_state(state)
    second = continue_run(driver, experiment, middle, steps)
    driver.free_state(state)
    driver.free()
    difference = first_difference(driver, experiment, first, second, middle)
    if difference:
        raise Finding(f"the FMU state taken at t = {experiment.time(middle):g} s does not restore "
                      f"the run: after setting it back, {difference}")
    return passed(f"state taken at t = {experiment.time(middle):g} s restores the run "
                  f"({steps - middle} steps compared)")


@behaviour_check(
    "serialized FMU state",
    fmi2="FMI 2.0.3 §2.1.8 fmi2SerializeFMUstate / fmi2DeSerializeFMUstate (canSerializeFMUstate)",
    fmi3="FMI 3.0 'Getting and Setting the Complete FMU State' (canSerializeFMUState)",
    fails="the state serialized halfway, deserialized into a new instance, does not give the run of"
          " the original",
    skips="canSerializeFMUstate is not declared")
def serialized_state(unzip_dir, md):
    """Serialize the state halfway, run on, deserialize into a fresh instance and rerun there."""
    not_declared = state_not_declared(md, "canSerializeFMUstate")
    if not_declared:
        return not_declared
    original, experiment, middle, steps = halfway(unzip_dir, md, "serialized_state_original")
    state = original.get_state()
    data = original.serialize(state)
    original.free_state(state)
    first = continue_run(original, experiment, middle, steps)
    original.free()
    copy = instantiated(unzip_dir, md, "serialized_state_copy")
    run(copy, experiment, 0)
    restored = copy.deserialize(data)
    copy.set_state(restored)
    copy.free_state(restored)
    second = continue_run(copy, experiment, middle, steps)
    copy.free()
    difference = first_difference(copy, experiment, first, second, middle)
    if difference:
        raise Finding(f"the serialized state of t = {experiment.time(middle):g} s ({len(data)} bytes), "
                      f"deserialized into a new instance, does not restore the run: {difference}")
    return passed(f"the serialized state ({len(data)} bytes) restores the run in a new instance")


@behaviour_check(
    "two instances",
    fmi2="FMI 2.0.3 §2.1.5, §4.3.1: several instances per process unless "
         "canBeInstantiatedOnlyOncePerProcess",
    fmi3="FMI 3.0 'Creation, Destruction and Logging of FMU Instances' "
         "(canBeInstantiatedOnlyOncePerProcess)",
    fails="an instance stepped in turn with another (different inputs) differs from its run alone",
    skips="canBeInstantiatedOnlyOncePerProcess is declared")
def two_instances(unzip_dir, md):
    """Two instances alive at once, stepped in turn with different inputs, each give what
    they give alone."""
    if md.coSimulation.canBeInstantiatedOnlyOncePerProcess:
        return skipped("canBeInstantiatedOnlyOncePerProcess is declared")
    experiment = Experiment(md)
    steps = comparison_steps(experiment)
    probe = Driver(unzip_dir, md, "probe")
    inputs_a = start_values(probe.input_variables)
    inputs_b = {}
    for variable, value in inputs_a.items():
        moved = perturbed(variable, value, 0.1)
        inputs_b[variable] = value if moved is None else moved
    alone = []
    for label, inputs in (("a", inputs_a), ("b", inputs_b)):
        driver = instantiated(unzip_dir, md, f"alone_{label}")
        alone.append(run(driver, experiment, steps, inputs))
        driver.free()
    a, b = instantiated(unzip_dir, md, "side_by_side_a"), instantiated(unzip_dir, md, "side_by_side_b")
    a.initialize(experiment.start, experiment.stop, inputs_a)
    b.initialize(experiment.start, experiment.stop, inputs_b)
    together = ([a.read_outputs()], [b.read_outputs()])
    ended = set()
    for k in range(steps):
        for driver, rows in zip((a, b), together):
            if driver in ended:
                continue
            try:
                driver.require_step(experiment.time(k), experiment.step)
            except TerminateRequested:
                ended.add(driver)
                continue
            rows.append(driver.read_outputs())
        if len(ended) == 2:
            break
    a.free()
    b.free()
    for label, expected, actual in zip(("first", "second"), alone, together):
        difference = first_difference(a, experiment, expected, actual)
        if difference:
            raise Finding(f"the {label} of two instances stepped side by side (different inputs) "
                          f"differs from its run alone: {difference}")
    changed = [v.name for v in inputs_a if inputs_a[v] != inputs_b[v]]
    return passed(f"two instances stepped in turn for {len(together[0]) - 1} steps equal their separate runs"
                  + (f" (inputs differing: {', '.join(changed)})" if changed else " (no inputs)")
                  + terminated_note(a))


def state_not_declared(md, fmi2_flag):
    """A skip result if the capability flag (FMI 2.0 spelling) is not declared, else None."""
    if getattr(md.coSimulation, fmi2_flag):  # fmpy's name in both versions
        return None
    flag = fmi2_flag.replace("FMUstate", "FMUState") if md.fmiVersion.startswith("3") else fmi2_flag
    return skipped(f"{flag} is not declared")


def halfway(unzip_dir, md, instance_name):
    """A new instance run halfway through the comparison steps: (driver, experiment, middle, steps)."""
    experiment = Experiment(md)
    steps = comparison_steps(experiment)
    middle = steps // 2
    driver = instantiated(unzip_dir, md, instance_name)
    rows = run(driver, experiment, middle)
    if driver.terminated_at is not None:
        # the FMU asked to terminate before the middle: take the state halfway to that point
        steps = len(rows) - 1
        middle = steps // 2
        driver.free()
        driver = instantiated(unzip_dir, md, instance_name)
        run(driver, experiment, middle)
    return driver, experiment, middle, steps
