"""auv_sp.ssp in co-simulation engines we did not write: libcosim, Ecos (Python API and
command line) and fmpy's ``simulate_ssp``, each compared with ``orchestrate``'s Jacobi
scheme at the same step; and two small systems, of Integer and Boolean connections and of a
String connection (with a String parameter binding), in libcosim and Ecos, which both move
all four types.

Jacobi is the engines' own scheme (every FMU steps from the outputs of the previous
communication point), so where an engine's numbers differ from ours it is for a reason
stated here, per engine:

- libcosim: the same algorithm; its time-series observer samples each FMU right after that
  FMU's step, before the new inputs are set. An input (plant.tau_q) is therefore recorded
  one step late, and an output (controller.tau_q) as read before the controller's inputs
  change: the torque that goes to the plant, our plant.tau_q of the same point.
- Ecos: the same algorithm and the same recording; its clock adds the step (t += h), so
  its time stamps carry rounding (1e-15 s here), and its command line's CSV has six decimals.
- fmpy's simulate_ssp: Jacobi too (each FMU steps from the values the connections moved
  after the previous step), but
  (1) every connector starts at 0.0 and the initial outputs are never moved, so the
      controller's first step sees the vehicle at x = y = 0 (on the helix axis) at speed 0:
      it is not engaged yet (a warning, torques 0; path_controller.py) and engages one step
      late, latching its arc-length origin and initial rates at t = h; the plant gets zero
      torque over [0, 2h] (the controller's output after its first step is still 0);
  (2) a row is recorded after the step from t, with the values of t + h, stamped t; there
      is no row of the initial values; the outputs that feed through inputs (the
      controller's, and the plant's applied torques) are read right after the step, before
      the inputs change (as libcosim samples them);
  (3) its clock adds the step (t += h);
  (4) it applies no parameter set unless given one: the SSD's bindings are ignored (the
      FMUs' start values are the paper set's anyway, both from one table).
  Accounting for (1): our master with the connected inputs started at 0.0 and no initial
  moves is fmpy's algorithm, and agrees to 1e-12 relative (7.4e-13 measured) (row k + 1 of ours is fmpy's row
  k, for (2)). Against the ordinary Jacobi run, what remains is a start one step later:
  both follow the same path, |e_v|, |e_h| and the positions apart by less than a step's
  travel after 10 s, and less and less so.

Engines are optional extras (``pip install .[interop]``, which ``make test`` installs); a
missing one is a skip, one that is installed but does not load is a failure. The Ecos
command line, a host that is not Python, runs the Python FMUs with nothing preloaded: their
binaries load the libpython of the interpreter that built them where the host has no Python.
"""

import csv
import dataclasses
import importlib
import os
import shutil
import stat
import subprocess
from pathlib import Path

import numpy as np
import pytest

from auv_core.parameters import MODEL, defaults
from fmpy_loop import MEASURED
from auv_cosim.ssp import auv_systems
from auv_cosim.systems import auv_system, write_auv_ssp
from orchestrate.master import simulate
from orchestrate.master.plan import make_plan
from orchestrate.results import file_writer, read_results
from orchestrate.ssp.reader import open_system

STOP_TIME = 20.0
STEP = 0.01
STEPS = round(STOP_TIME / STEP)
#: Compared: the vehicle's position and the torques the plant receives.
POSITIONS = ("plant.x", "plant.y", "plant.z")
TORQUES = ("tau_q", "tau_r")
#: Measured 2026-12-15 and again 2026-12-23 over these 20 s runs, worst per engine: fmpy
#: 7.43e-13 (plant.d_q), Ecos 6.86e-14 and libcosim 6.37e-14 (plant.tau_r): the engines form
#: the communication times otherwise (t += h, not t0 + k h), which moves the noise slot edges
#: and the rounding by a few ulps. Ecos and libcosim are held to docs/ssp.md's 1e-13 (a margin
#: of 46 % over the worst), fmpy to 1e-12 (35 %).
RELATIVE = 1e-13
FMPY_RELATIVE = 1e-12
#: Relative errors are taken against max(|reference|, this), so that values crossing zero
#: (z at the start, torques changing sign) are not divided by ~0.
MAGNITUDE_FLOOR = 1e-3


@pytest.fixture(scope="module")
def auv_sp(project_fmus, tmp_path_factory):
    return write_auv_ssp("auv_sp", project_fmus, tmp_path_factory.mktemp("interop") / "auv_sp.ssp")


@pytest.fixture(scope="module")
def jacobi(auv_sp, tmp_path_factory):
    """orchestrate's Jacobi run: {column: array over the points t_k = k h, k = 0..STEPS}."""
    return jacobi_run(auv_sp, tmp_path_factory.mktemp("jacobi") / "results.csv")


def jacobi_run(auv_sp, results, change_plan=lambda plan: plan):
    """orchestrate's Jacobi run of ``auv_sp``, its plan passed through ``change_plan``."""
    with open_system(auv_sp) as system:
        # every connector, as the other tools record them
        plan = change_plan(make_plan(system, None, 0.0, STOP_TIME, STEP, "jacobi", record_all=True))
        writer = file_writer(results)
        try:
            simulate(plan, writer)
        finally:
            writer.close()
    columns, data = read_results(results)
    return {name: data[:, i] for i, name in enumerate(columns)}


def engine(module):
    """Import an engine's Python package: not installed is a skip (the ``interop`` extra
    is optional), installed but not loadable is a failure that says why."""
    try:
        return importlib.import_module(module)
    except ImportError as error:
        pytest.skip(f"{module} is not installed (pip install .[interop]): {error}")
    except OSError as error:  # its shared library did not load
        pytest.fail(f"{module} is installed but its library does not load: {error} "
                    "(Ecos needs Debian's libtbb12)")


def relative_error(values, reference):
    values, reference = np.asarray(values, dtype=float), np.asarray(reference, dtype=float)
    assert values.shape == reference.shape
    return float(np.max(np.abs(values - reference) / np.maximum(np.abs(reference), MAGNITUDE_FLOOR)))


def assert_agrees(values, reference, what, tolerance=RELATIVE):
    error = relative_error(values, reference)
    assert error <= tolerance, f"{what}: relative error {error:.3g} > {tolerance:g}"
    return error


# ------------------------------------------------------------------------------ libcosim
def test_libcosim_runs_auv_sp_as_orchestrate_jacobi(auv_sp, jacobi):
    cosim = engine("libcosimpy.CosimExecution")
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimObserver import CosimObserver

    # no step size given: libcosim takes it from the SSD's osp:FixedStepAlgorithm annotation
    execution = cosim.CosimExecution.from_ssp_file(str(auv_sp))
    observer = CosimObserver.create_time_series(buffer_size=STEPS + 10)
    execution.add_observer(observer)
    observed = {}
    for name in (*POSITIONS, *(f"{e}.{t}" for e in ("plant", "controller") for t in TORQUES)):
        element, variable = name.split(".")
        index = execution.slave_index_from_instance_name(element)
        references = {v.name.decode(): v.reference for v in execution.slave_variables(index)}
        observed[name] = (index, references[variable])
        assert observer.start_time_series(index, references[variable], CosimVariableType.REAL)
    assert execution.simulate_until(round(STOP_TIME * 1e9))  # libcosim's time: integer ns

    samples = {}
    for name, (index, reference) in observed.items():
        times, steps, values = time_series(observer, index, reference)
        assert steps == list(range(STEPS + 1))
        samples[name] = np.array(values)
    # integer nanoseconds: the communication points are exactly k h, as ours
    assert np.array_equal(np.array(times), np.arange(STEPS + 1) * round(STEP * 1e9))
    for name in POSITIONS:
        assert_agrees(samples[name], jacobi[name], f"libcosim {name}")
    for torque in TORQUES:
        # the controller's output as sampled is the torque the plant gets at that point...
        assert_agrees(samples[f"controller.{torque}"], jacobi[f"plant.{torque}"],
                      f"libcosim controller.{torque}")
        # ... and the plant's input is sampled before it is set: one point late
        assert_agrees(samples[f"plant.{torque}"][1:], jacobi[f"plant.{torque}"][:-1],
                      f"libcosim plant.{torque}, one point late")


def time_series(observer, index, reference):
    """(times in ns, step numbers, values) at steps 0 .. STEPS. libcosimpy trims what it
    returns by counting the step numbers that are 0, which the sample of step 0 is too: asked
    from step 0 it drops the last sample. So step 0 and steps 1 .. STEPS are asked apart."""
    first = observer.time_series_real_samples(index, reference, from_step=0, sample_count=2)
    rest = observer.time_series_real_samples(index, reference, from_step=1, sample_count=STEPS)
    return tuple(a[:1] + b for a, b in zip(first, rest))


def test_libcosim_applies_the_one_binding_of_each_component(project_fmus, tmp_path):
    """libcosim (its C API, which libcosimpy uses) applies each component's first parameter
    binding and offers no choice of set; our archives bind one set per element, the first
    named (here perturbed_model), so that is what it runs."""
    cosim = engine("libcosimpy.CosimExecution")
    from libcosimpy.CosimObserver import CosimObserver
    from orchestrate.ssp.writer import write_ssp

    system = auv_system("auv_sp", project_fmus)
    system.parameter_sets = {"perturbed_model": system.parameter_sets["perturbed_model"],
                             "paper": system.parameter_sets["paper"]}
    execution = cosim.CosimExecution.from_ssp_file(str(write_ssp(system, tmp_path / "reordered.ssp")))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    plant = execution.slave_index_from_instance_name("plant")
    m11 = {v.name.decode(): v.reference for v in execution.slave_variables(plant)}["m11"]
    assert execution.step(1)
    assert observer.last_real_values(plant, [m11]) == [pytest.approx(1.2 * defaults(MODEL).m11, rel=1e-15)]


# ------------------------------------------------------------------------------ Ecos
def test_ecos_python_api_runs_auv_sp_as_orchestrate_jacobi(auv_sp, jacobi):
    ecospy = engine("ecospy")

    names = (*POSITIONS, *(f"plant.{t}" for t in TORQUES))
    rows = []
    with ecospy.EcosSimulation(ssp_path=str(auv_sp), step_size=STEP) as simulation:
        def sample(time):
            rows.append([time] + [simulation.get_real(name.replace(".", "::")) for name in names])

        class Recorder(ecospy.SimulationListener):
            def post(self, info):
                sample(info.time)

        simulation.add_listener("recorder", Recorder())
        assert simulation.init()
        sample(simulation.get_time())
        simulation.step(STEPS)  # a step count, not step_until: Ecos' clock adds up the steps
        simulation.terminate()
    data = np.array(rows)
    assert data.shape == (STEPS + 1, len(names) + 1)
    # t += h rounding, nothing more
    assert np.allclose(data[:, 0], jacobi["time"], rtol=0, atol=1e-9)
    for i, name in enumerate(names, start=1):
        assert_agrees(data[:, i], jacobi[name], f"Ecos {name}")


@pytest.mark.slow
def test_ecos_applies_a_named_parameter_set_and_by_default_none(auv_sp, project_fmus, tmp_path):
    """Ecos applies a binding only when asked by name; without one the FMUs keep their
    start values, which are the paper set's values too (both come from the one table). The
    shipped archive binds only paper; an archive binding perturbed_model gets it."""
    ecospy = engine("ecospy")
    from orchestrate.ssp.writer import write_ssp
    nominal = defaults(MODEL)
    system = auv_system("auv_sp", project_fmus)
    system.parameter_sets = {"perturbed_model": system.parameter_sets["perturbed_model"]}
    perturbed = write_ssp(system, tmp_path / "perturbed.ssp")
    for archive, parameter_set, m11 in ((auv_sp, None, nominal.m11), (auv_sp, "paper", nominal.m11),
                                        (perturbed, "perturbed_model", 1.2 * nominal.m11)):
        with ecospy.EcosSimulation(ssp_path=str(archive), step_size=STEP) as simulation:
            assert simulation.init(parameter_set=parameter_set)
            assert simulation.get_real("plant::m11") == pytest.approx(m11, rel=1e-15)
            assert simulation.get_real("controller::m11") == nominal.m11
            simulation.terminate()


def ecos_command(tmp_path):
    """The ecos executable of the ecospy wheel. The wheel installs it without the execute
    bit (under <prefix>/Scripts, as on Windows), so an executable copy is made."""
    ecospy = engine("ecospy")
    shipped = Path(ecospy.__file__).parent / "binaries" / "ecos"
    if not shipped.is_file():
        pytest.skip(f"ecospy has no command line binary at {shipped}")
    command = tmp_path / "ecos"
    shutil.copy(shipped, command)
    command.chmod(command.stat().st_mode | stat.S_IXUSR)
    return command


@pytest.mark.slow
def test_ecos_command_line_runs_auv_sp_as_orchestrate_jacobi(auv_sp, jacobi, tmp_path):
    command = ecos_command(tmp_path)
    # nothing preloaded: the Python FMUs' binaries find libpython themselves (linked to it when built)
    environment = {key: value for key, value in os.environ.items() if key != "LD_PRELOAD"}
    run = subprocess.run([str(command), "simulate", "--path", str(auv_sp), "--stepSize", str(STEP),
                          "--stopTime", str(STOP_TIME), "--logLevel", "warn"],
                         cwd=tmp_path, env=environment, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, f"ecos simulate failed ({run.returncode}): {run.stderr[-2000:]}"
    with open(tmp_path / "auv_sp.csv", newline="") as file:
        reader = csv.reader(file, skipinitialspace=True)
        header = [name.split("[")[0] for name in next(reader)]
        data = np.array([[float(value) for value in row] for row in reader])
    # rows at t = 0 .. stopTime - h: the state after the last step is not written
    assert len(data) == STEPS
    column = {name: data[:, header.index(name)] for name in header}
    assert np.allclose(column["time"], jacobi["time"][:STEPS], rtol=0, atol=1e-9)
    for name in (*POSITIONS, *(f"plant.{t}" for t in TORQUES)):
        # "%f": six decimals, so agreement to half a unit of the sixth decimal
        reference = jacobi[name][:STEPS]
        error = float(np.max(np.abs(column[name.replace(".", "::")] - reference)))
        assert error <= 0.5e-6 + 1e-9 * float(np.max(np.abs(reference))), \
            f"Ecos command line {name}: absolute error {error:.3g}"


# ------------------------------------------------------------------------------ fmpy
#: After FMPY_SETTLED s, fmpy's run and our Jacobi run, one step apart at the start, are
#: apart by less than a step's travel at the surge speed (U h = 0.01 m; measured at 20 s:
#: |e_v| 5.1e-3 m, |e_h| 1.9e-3 m, x, y, z 1.7e-3, 2.7e-3, 5.7e-3 m), and less and less so.
FMPY_SETTLED = 10.0


@pytest.fixture(scope="module")
def fmpy_run(auv_sp):
    """fmpy's simulate_ssp of auv_sp: a structured array, one row per step (see (2) above)."""
    from fmpy.ssp.simulation import simulate_ssp

    return simulate_ssp(str(auv_sp), stop_time=STOP_TIME, step_size=STEP)


def start_connectors_at_zero(plan):
    """The plan as fmpy starts it: every connected input set to 0.0 before initialization,
    and no initial moves (the first step runs on those zeros)."""
    zeros = [(link.target_component, link.target, 0.0) for link in plan.links]
    return dataclasses.replace(plan, parameter_values=plan.parameter_values + zeros, initial_stages=[])


def test_fmpy_simulate_ssp_is_our_jacobi_from_zero_connectors(auv_sp, fmpy_run, tmp_path):
    ours = jacobi_run(auv_sp, tmp_path / "results.csv", start_connectors_at_zero)
    assert len(fmpy_run) == STEPS  # rows at t = 0 .. stop - h, each the state after the step
    assert np.allclose(fmpy_run["time"], ours["time"][:-1], rtol=0, atol=1e-9)  # t += h
    applied = {f"plant.{torque}_applied" for torque in TORQUES}

    def agrees(values, reference, name):
        assert_agrees(values, reference, f"fmpy {name}", tolerance=FMPY_RELATIVE)

    for name in fmpy_run.dtype.names[1:]:
        if name not in applied and (name.startswith("plant.") or name.split(".")[1] in MEASURED):
            agrees(fmpy_run[name], ours[name][1:], name)  # (2)
    # the plant's applied torques are read with the command of the step, before the new one
    # is set: our previous row's command (no limits here)
    for torque in TORQUES:
        agrees(fmpy_run[f"plant.{torque}_applied"], ours[f"plant.{torque}"][:-1], f"plant.{torque}_applied")
    # fmpy reads the controller's outputs right after its step, before its inputs change
    # (as libcosim records them): the torques are those the plant gets next...
    for torque in TORQUES:
        agrees(fmpy_run[f"controller.{torque}"], ours[f"plant.{torque}"][1:], f"controller.{torque}")
    # ... and the guidance errors are those of the inputs of the step, our previous row.
    # (tau_q2, tau_r2 are read with the ESO one step ahead of its inputs: no row of ours.)
    for error in ("e_v", "e_h", "theta_e", "psi_e"):
        agrees(fmpy_run[f"controller.{error}"], ours[f"controller.{error}"][:-1], f"controller.{error}")
    # (1): the plant got zero torque over [0, 2h]; then the engaged controller's
    assert fmpy_run["plant.tau_q"][0] == 0.0 and fmpy_run["plant.tau_r"][0] == 0.0
    assert fmpy_run["plant.tau_q"][1] != 0.0 and fmpy_run["plant.tau_r"][1] != 0.0


def test_fmpy_simulate_ssp_follows_the_path_of_our_jacobi_run_one_step_late(fmpy_run, jacobi):
    one_step_of_travel = defaults(MODEL).surge_speed * STEP
    time = jacobi["time"][:-1]  # fmpy's row stamps; its row k holds plant values of t_(k+1)
    later = [(time >= FMPY_SETTLED) & (time < 15.0), time >= 15.0]
    for name in ("e_v", "e_h", *POSITIONS):
        if name in POSITIONS:
            theirs, ours = fmpy_run[name], jacobi[name][1:]
        else:  # |error| at the controller's inputs: fmpy's row k, our row k (see above)
            theirs, ours = np.abs(fmpy_run[f"controller.{name}"]), np.abs(jacobi[f"controller.{name}"][:-1])
        differences = [float(np.max(np.abs(theirs[part] - ours[part]))) for part in later]
        assert max(differences) < one_step_of_travel, f"fmpy {name} differs by {differences} m"
        assert differences[1] <= differences[0], f"fmpy {name}: the difference grows {differences}"


def test_fmpy_start_from_zero_connectors_engages_the_controller_one_step_late(project_fmus):
    """The warning the controller gives in fmpy's first step (fmpy instantiates without a
    logger, so the controller is asked directly with fmpy's zeros as its inputs)."""
    from fmpy_loop import Instance

    controller = Instance(project_fmus["SpController"], "controller")
    try:
        controller.initialize()
        for name in MEASURED:
            controller.set(name, 0.0)
        assert controller.get("tau_q", "tau_r") == [0.0, 0.0]
        controller.slave.doStep(0.0, STEP)  # OK: no exception
    finally:
        controller.slave.freeInstance()
    assert controller.messages[0] == (1, (
        "controller: inputs at t = 0 s give no path point (vehicle on the helix axis at x = 0 m, "
        "y = 0 m, speed 0 m/s): the controller is not engaged yet, torques are 0 and its "
        "references latch at the first step with a measurable state"))
    assert all(status == 1 for status, _ in controller.messages), controller.messages


def test_the_interop_archive_is_the_default_auv_system(auv_sp):
    """What the engines run is auv_sp as ``orchestrate build`` writes it."""
    systems = auv_systems
    with open_system(auv_sp) as system:
        assert system.name == systems.DEFAULT_SYSTEM
        assert (system.start_time, system.stop_time, system.step_size) == (0.0, 600.0, 0.01)
        assert [(c.start, c.end) for c in system.connections] == systems.CONNECTIONS


# ------------------------------------------------------------------------------ Integer and Boolean
#: counter.count (Integer) -> switch.count, switch.enabled (Boolean) -> counter.enabled: the
#: counter counts steps while enabled, the switch drops "enabled" once the count reaches the
#: limit; switch.mode (Integer) = count mod 3.
MODES_LIMIT, MODES_STEPS = 4, 10


@pytest.fixture(scope="module")
def modes_ssp(tmp_path_factory):
    from conftest import TESTS
    from orchestrate.fmi.pythonfmu_build import build_python_fmu
    from orchestrate.ssp.writer import SystemDescription, write_ssp
    folder = tmp_path_factory.mktemp("modes")
    fmus = {name: build_python_fmu(TESTS / "fmus_ssp" / f"{name}.py", folder) for name in ("Counter", "ModeSwitch")}
    system = SystemDescription("modes", {"counter": fmus["Counter"], "switch": fmus["ModeSwitch"]},
                               [("counter.count", "switch.count"), ("switch.enabled", "counter.enabled")],
                               {"base": {"switch": {"limit": MODES_LIMIT}}}, 0.0, MODES_STEPS * 0.1, 0.1)
    return write_ssp(system, folder / "modes.ssp")


def modes_run(modes_ssp, algorithm):
    from orchestrate.api import run
    outcome = run(modes_ssp, algorithm=algorithm, record_all=True)
    assert outcome.status == "ok", outcome.error
    return outcome.result


@pytest.mark.slow
def test_integer_and_boolean_system_runs_in_orchestrate_as_derived_by_hand(modes_ssp):
    """default (and gauss-seidel, counter first): the switch sees the count of the point, so
    count(k+1) = count(k) + [count(k) < limit]: min(k, limit). jacobi: it sees the count of
    the point before, so count(k+1) = count(k) + [count(k-1) < limit]: one count more."""
    k = np.arange(MODES_STEPS + 1)
    for algorithm, final in (("default", MODES_LIMIT), ("gauss-seidel", MODES_LIMIT), ("jacobi", MODES_LIMIT + 1)):
        result = modes_run(modes_ssp, algorithm)
        count = result["counter.count"]
        assert count.dtype == np.int64 and result["switch.enabled"].dtype == bool
        assert np.array_equal(count, np.minimum(k, final)), (algorithm, count)
        assert np.array_equal(result["switch.mode"], result["switch.count"] % 3)


def ecos_samples(ssp, steps, getters):
    """Ecos's run of ``ssp`` (step 0.1 s, the set "base"): [(getter(simulation) for getters)]
    after initialization and after each of ``steps`` steps."""
    ecospy = engine("ecospy")
    rows = []
    with ecospy.EcosSimulation(ssp_path=str(ssp), step_size=0.1) as simulation:
        def sample():
            rows.append(tuple(getter(simulation) for getter in getters))

        class Recorder(ecospy.SimulationListener):
            def post(self, info):
                sample()

        simulation.add_listener("recorder", Recorder())
        assert simulation.init(parameter_set="base")
        sample()
        simulation.step(steps)
        simulation.terminate()
    return rows


def libcosim_samples(ssp, steps, readers):
    """libcosim's run of ``ssp``: after each of ``steps`` steps, [reader(observer, index of the
    instance, its value reference) for (instance, variable, reader) in readers], read by its
    last-value observer."""
    cosim = engine("libcosimpy.CosimExecution")
    from libcosimpy.CosimObserver import CosimObserver
    execution = cosim.CosimExecution.from_ssp_file(str(ssp))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    indices = {name: execution.slave_index_from_instance_name(name) for name, _, _ in readers}
    references = {name: {v.name.decode(): v.reference for v in execution.slave_variables(index)}
                  for name, index in indices.items()}
    samples = []
    for _ in range(steps):
        assert execution.step(1)
        samples.append(tuple(read(observer, indices[name], [references[name][variable]])[0]
                             for name, variable, read in readers))
    return samples


def test_ecos_runs_the_integer_and_boolean_system_as_orchestrate_jacobi(modes_ssp):
    rows = ecos_samples(modes_ssp, MODES_STEPS, [lambda s: s.get_integer("counter::count"),
                                                 lambda s: s.get_bool("switch::enabled"),
                                                 lambda s: s.get_integer("switch::mode")])
    ours = modes_run(modes_ssp, "jacobi")
    assert [row[0] for row in rows] == ours["counter.count"].tolist()
    assert [row[1] for row in rows] == ours["switch.enabled"].tolist()
    assert [row[2] for row in rows] == ours["switch.mode"].tolist()


def test_libcosim_runs_the_integer_and_boolean_system_as_orchestrate_jacobi(modes_ssp):
    """libcosim applies the one binding (limit 4) and samples each FMU right after its step:
    the counter's output at the point, the switch's outputs before its new input (one
    point late, as for the AUV's torques)."""
    samples = libcosim_samples(modes_ssp, MODES_STEPS, [
        ("counter", "count", lambda o, i, r: o.last_integer_values(i, r)),
        ("switch", "enabled", lambda o, i, r: o.last_boolean_values(i, r)),
        ("switch", "mode", lambda o, i, r: o.last_integer_values(i, r))])
    ours = modes_run(modes_ssp, "jacobi")
    assert [s[0] for s in samples] == ours["counter.count"].tolist()[1:]
    assert [s[1] for s in samples] == ours["switch.enabled"].tolist()[:-1]
    assert [s[2] for s in samples] == ours["switch.mode"].tolist()[:-1]


# ------------------------------------------------------------------------------ String
#: src.text (the test FMU Texts: its prefix and t in steps of 0.1 s) -> dst.text_in, which dst
#: echoes and measures (length, Integer); the prefix (a String parameter binding) has letters
#: beyond ASCII, quotes and a comma.
TEXTS_PREFIX, TEXTS_STEPS = 'Ω "über", ', 5


@pytest.fixture(scope="module")
def texts_ssp(tmp_path_factory, texts_fmu):
    from orchestrate.ssp.writer import SystemDescription, write_ssp
    system = SystemDescription("texts", {"src": texts_fmu, "dst": texts_fmu}, [("src.text", "dst.text_in")],
                               {"base": {"src": {"prefix": TEXTS_PREFIX}}}, 0.0, TEXTS_STEPS * 0.1, 0.1)
    return write_ssp(system, tmp_path_factory.mktemp("texts") / "texts.ssp")


def texts_run(texts_ssp):
    """orchestrate's Jacobi run: dst gets src's text of the point (src has no input)."""
    from orchestrate.api import run
    outcome = run(texts_ssp, algorithm="jacobi", record_all=True)
    assert outcome.status == "ok", outcome.error
    expected = [f"{TEXTS_PREFIX}{k}" for k in range(TEXTS_STEPS + 1)]
    assert list(outcome.result["src.text"]) == list(outcome.result["dst.text_in"]) == expected
    return outcome.result


def test_ecos_moves_the_string_as_orchestrate_jacobi_does(texts_ssp):
    rows = ecos_samples(texts_ssp, TEXTS_STEPS, [lambda s: s.get_string("src::text"),
                                                 lambda s: s.get_string("dst::text_in"),
                                                 lambda s: s.get_string("dst::echo"),
                                                 lambda s: s.get_integer("dst::length")])
    ours = texts_run(texts_ssp)
    for i, name in enumerate(("src.text", "dst.text_in", "dst.echo", "dst.length")):
        assert [row[i] for row in rows] == list(ours[name]), name


def test_libcosim_moves_the_string_as_orchestrate_jacobi_does(texts_ssp):
    """libcosim samples each FMU right after its step: src's text of the point after, dst's
    input of the point before (as for the AUV's torques)."""
    def text(observer, index, references):
        return [value.decode("utf-8") for value in observer.last_string_values(index, references)]
    samples = libcosim_samples(texts_ssp, TEXTS_STEPS, [("src", "text", text), ("dst", "text_in", text)])
    ours = texts_run(texts_ssp)
    assert [s[0] for s in samples] == list(ours["src.text"])[1:]
    assert [s[1] for s in samples] == list(ours["dst.text_in"])[:-1]
