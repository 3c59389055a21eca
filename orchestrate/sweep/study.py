"""Study files of ``orchestrate sweep``: which parameters vary, how they are sampled, the
runs' experiment and the metrics kept (TOML; see ssp/studies/ for examples).

    description = "what the study asks"
    parameter_set = "paper"        # the SSP parameter set the runs start from (default: first)
    stop_time = 600.0              # s
    step_size = 0.01               # s, communication step
    output_interval = 0.01         # s, rows the metrics see (default: every step)
    metrics = ["rms_e_v", "converged"]   # the application's metric names (default: all)
    transient = 200.0              # an option of the application's metrics (here the AUV's:
    settling_band = 0.1            # start of the steady state, s; the settling band, m)

    [sampling]
    method = "grid"                # or "random", "latin_hypercube" (these need runs, seed)

    [parameters]
    "controller.k1" = { range = [0.02, 0.2], points = 10, unit = "rad/m" }
    "plant.m55" = { factor = [0.8, 1.2] }      # times the value the run would otherwise have
    "plant.noise_seed" = { seeds_from = 1 }    # run k gets 1 + k (random, latin_hypercube)
    "plant.bias_enabled" = { values = [true, false] }

Values and ranges are in ``unit``, converted to the FMU variable's unit; a unit that does not
convert, or a Real value with a unit but none given, is refused before any run. A grid is
the product of its axes (``values``, or ``range`` or ``factor`` with ``points``); random and
Latin hypercube draw ``runs`` points, uniform over each range or among the values.
"""

import hashlib
import itertools
import json
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import apps
from ..errors import OrchestrateError, one_line
from ..fmi.values import checked_value
from ..fmi.variables import named_variable, variable_unit
from ..master.plan import find_unit, split_name
from ..unit_conversion import conversion

METHODS = ("grid", "random", "latin_hypercube")
STUDY_KEYS = {"name", "description", "parameter_set", "stop_time", "step_size", "output_interval",
              "metrics", "sampling", "parameters"}
SAMPLING_KEYS = {"method", "runs", "seed"}
#: What a parameter entry can say; exactly one of the first four gives its values.
VALUE_KEYS = ("values", "range", "factor", "seeds_from")
PARAMETER_KEYS = set(VALUE_KEYS) | {"points", "unit"}
#: The Python type a value of each FMU variable type is given as.
VALUE_TYPES = {"Real": float, "Float64": float, "Float32": float, "Integer": int, "Int32": int,
               "Int64": int, "UInt32": int, "UInt64": int, "Boolean": bool}


@dataclass
class VariedParameter:
    """One varied parameter of a study, checked against the system's FMU variable."""
    name: str            # "component.variable"
    component: str
    variable: object     # fmpy ModelVariable
    spec: dict           # the study file's entry
    to_fmu_unit: tuple   # (a, b): value in the FMU's unit = a * value in the study's + b
    nominal: object      # the value a run would have without the study (for factor)

    @property
    def value_type(self):
        return VALUE_TYPES[self.variable.type]


def load_study_document(path):
    """The mapping a study file holds: YAML for a .yaml or .yml file, TOML otherwise."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise OrchestrateError(f"{path}: no such study file") from None
    if path.suffix.lower() in (".yaml", ".yml"):
        import yaml
        try:
            study = yaml.safe_load(text)
        except yaml.YAMLError as error:
            raise OrchestrateError(f"{path}: not a YAML study file: {one_line(error)}") from None
    else:
        try:
            study = tomllib.loads(text)
        except tomllib.TOMLDecodeError as error:
            raise OrchestrateError(f"{path}: not a TOML study file: {error}") from None
    if not isinstance(study, dict):
        raise OrchestrateError(f"{path}: a study file holds keys and values (a TOML table or a "
                               f"YAML mapping), not a {type(study).__name__}")
    return study


def read_study(path):
    """The study file at ``path`` as a dict, its keys checked (values are checked against
    the system by ``varied_parameters``)."""
    path = Path(path)
    study = load_study_document(path)
    where = str(path)
    # besides the study's own keys, the options of the installed applications' metrics
    refuse_unknown_keys(study, STUDY_KEYS | metric_option_keys(), where)
    sampling = study.get("sampling", {})
    refuse_unknown_keys(sampling, SAMPLING_KEYS, f"{where} [sampling]")
    method = sampling.get("method", "grid")
    if method not in METHODS:
        raise OrchestrateError(f"{where}: sampling method '{method}' is not one of {', '.join(METHODS)}")
    if method == "grid" and "runs" in sampling:
        raise OrchestrateError(f"{where}: a grid has as many runs as its points; drop [sampling] runs")
    if method != "grid" and not (isinstance(sampling.get("runs"), int) and sampling["runs"] > 0):
        raise OrchestrateError(f"{where}: sampling '{method}' needs runs = a whole number > 0")
    seed = sampling.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise OrchestrateError(f"{where} [sampling]: seed {seed!r} must be a whole number >= 0")
    metrics = study.get("metrics", [])
    if not (isinstance(metrics, list) and all(isinstance(name, str) for name in metrics)):
        example = f"[{metrics!r}]" if isinstance(metrics, str) else '["rms_e_v", "converged"]'
        example = example.replace("'", '"')
        raise OrchestrateError(f"{where}: metrics = {metrics!r} must be a list of metric names, "
                               f"e.g. metrics = {example}")
    parameters = study.get("parameters")
    if not parameters:
        raise OrchestrateError(f"{where}: no [parameters] to vary")
    for name, spec in parameters.items():
        check_parameter_entry(name, spec, method, f"{where} parameter '{name}'")
    for key in ("stop_time", "step_size"):
        if not isinstance(study.get(key), (int, float)):
            raise OrchestrateError(f"{where}: {key} (s) is required, a number")
    study.setdefault("name", path.stem)
    return study


def metric_option_keys():
    return {key for app in apps.applications() for key in app.metric_options}


def refuse_unknown_keys(table, known, where):
    if not isinstance(table, dict):
        raise OrchestrateError(f"{where}: expected a table, got {table!r}")
    unknown = sorted(set(table) - known)
    if unknown:
        raise OrchestrateError(f"{where}: unknown key {', '.join(unknown)} (known: {', '.join(sorted(known))})")


def check_parameter_entry(name, spec, method, where):
    refuse_unknown_keys(spec, PARAMETER_KEYS, where)
    given = [key for key in VALUE_KEYS if key in spec]
    if len(given) != 1:
        raise OrchestrateError(f"{where}: give exactly one of {', '.join(VALUE_KEYS)} (got {', '.join(given) or 'none'})")
    kind = given[0]
    if kind == "values":
        if not (isinstance(spec["values"], list) and spec["values"]):
            raise OrchestrateError(f"{where}: values must be a non-empty list")
        check_listed_values(spec["values"], where)
    elif kind in ("range", "factor"):
        bounds = spec[kind]
        if not (isinstance(bounds, list) and len(bounds) == 2
                and all(isinstance(b, (int, float)) and math.isfinite(b) for b in bounds)
                and bounds[0] <= bounds[1]):
            raise OrchestrateError(f"{where}: {kind} must be [low, high], finite numbers, low <= high")
        if method == "grid" and not (isinstance(spec.get("points"), int) and spec["points"] >= 1):
            raise OrchestrateError(f"{where}: a grid axis over a {kind} needs points = a whole number >= 1")
    elif method == "grid":
        raise OrchestrateError(f"{where}: seeds_from gives each run its own seed; in a grid "
                               f"list the seeds as values = [...]")
    elif not isinstance(spec["seeds_from"], int):
        raise OrchestrateError(f"{where}: seeds_from must be a whole number")
    if "points" in spec and (kind not in ("range", "factor") or method != "grid"):
        raise OrchestrateError(f"{where}: points goes with a grid axis over a range or factor")
    if "unit" in spec and kind not in ("values", "range"):
        raise OrchestrateError(f"{where}: unit goes with values or range ({kind} has none)")


def check_listed_values(values, where):
    """A parameter's ``values`` are all numbers or all true / false, and finite: TOML lets
    a list mix texts and numbers, and reads 1e400 as infinity."""
    for value in values:
        if not isinstance(value, (bool, int, float)):
            raise OrchestrateError(f"{where}: value {value!r} is not a number or true / false; list "
                                   "numbers, or true / false, only")
        if isinstance(value, float) and not math.isfinite(value):
            beyond = " (a number beyond 1.8e308 reads as inf)" if math.isinf(value) else ""
            raise OrchestrateError(f"{where}: value {value!r} is not a finite number{beyond}; list finite "
                                   "numbers only")
    kinds = {isinstance(value, bool) for value in values}
    if len(kinds) > 1:
        raise OrchestrateError(f"{where}: values {values!r} mix true / false and numbers; list one kind only")


def varied_parameters(study, system, plan):
    """The study's parameters checked against the plan's FMUs: each a VariedParameter."""
    nominal = {(component, variable.name): value for component, variable, value in plan.parameter_values}
    varied = []
    for name, spec in study["parameters"].items():
        where = f"study '{study['name']}' parameter '{name}'"
        component_name, variable_name = split_name(name, plan.components)
        component = plan.components.get(component_name)
        if component is None:
            raise OrchestrateError(f"{where}: not 'component.variable' with a component of "
                                   f"{', '.join(plan.components)}")
        variable = named_variable(component.variables, component_name, variable_name, where)
        if variable.causality != "parameter" or variable.variability not in ("fixed", "tunable"):
            raise OrchestrateError(f"{where}: '{name}' is a {variable.variability} {variable.causality}, "
                                   f"not a parameter a run can be given")
        if variable.type not in VALUE_TYPES:
            raise OrchestrateError(f"{where}: {variable.type} variables cannot be varied")
        start = nominal.get((component_name, variable_name), variable.start)
        parameter = VariedParameter(name, component_name, variable, spec,
                                    unit_conversion(system, component, variable, spec, where),
                                    VALUE_TYPES[variable.type](parse_start(start, variable)))
        check_value_types(parameter, where)
        check_fmu_values(parameter, study, where, component.fmi_version == "3.0")
        varied.append(parameter)
    return varied


def check_fmu_values(parameter, study, where, fmi3):
    """Every value the study can give ``parameter``, as the FMU would take it, fits the
    variable's FMI type (an Integer in int32, a finite Real): the ends of a range or factor
    (the maps to the FMU's terms are linear), each listed value, the first and last seed."""
    spec = parameter.spec
    if "seeds_from" in spec:
        runs = study.get("sampling", {}).get("runs", 1)
        for seed in (spec["seeds_from"], spec["seeds_from"] + runs - 1):
            checked_value(parameter.variable, seed, f"{where}: seed", fmi3)
        return
    for value in spec.get("values") or spec.get("range") or spec["factor"]:
        checked_value(parameter.variable, in_fmu_terms(parameter, value), f"{where}: value {value!r}", fmi3)


def parse_start(value, variable):
    if isinstance(value, str):  # fmpy keeps start values as the XML's text
        if variable.type == "Boolean":
            return value in ("true", "1")
        return float(value) if VALUE_TYPES[variable.type] is float else int(value)
    return value


def unit_conversion(system, component, variable, spec, where):
    """(a, b) from the study's unit to the FMU variable's; refuses what does not convert."""
    if "values" not in spec and "range" not in spec:
        return 1.0, 0.0
    fmu_unit = variable_unit(variable)
    study_unit = spec.get("unit")
    if VALUE_TYPES[variable.type] is not float or fmu_unit in (None, "", "1"):
        if study_unit not in (None, "", "1", fmu_unit):
            raise OrchestrateError(f"{where}: unit '{study_unit}' given, but the FMU variable has none")
        return 1.0, 0.0
    if study_unit is None:
        raise OrchestrateError(f"{where}: give the unit of its values (the FMU variable is in '{fmu_unit}')")
    if study_unit == fmu_unit:
        return 1.0, 0.0
    text = f"{where}: unit conversion"
    result = conversion(find_unit(system, component, study_unit, text), find_unit(system, component, fmu_unit, text))
    if result is None:
        raise OrchestrateError(f"{where}: unit '{study_unit}' does not convert to the FMU variable's '{fmu_unit}'")
    return result


def check_value_types(parameter, where):
    spec, value_type = parameter.spec, parameter.value_type
    if "values" in spec:
        for value in spec["values"]:
            ok = isinstance(value, bool) if value_type is bool else \
                isinstance(value, int) and not isinstance(value, bool) if value_type is int else \
                isinstance(value, (int, float)) and not isinstance(value, bool)
            if not ok:
                raise OrchestrateError(f"{where}: value {value!r} is not a {parameter.variable.type}")
    elif "seeds_from" in spec and value_type is not int:
        raise OrchestrateError(f"{where}: seeds_from needs an Integer variable, '{parameter.name}' is {parameter.variable.type}")
    elif ("range" in spec or "factor" in spec) and value_type is not float:
        raise OrchestrateError(f"{where}: a range or factor needs a Real variable, "
                               f"'{parameter.name}' is {parameter.variable.type} (list its values)")


# ------------------------------------------------------------------------------ sampling
#: At most this many runs in a study unless the user says more (orchestrate sweep --run-limit).
DEFAULT_RUN_LIMIT = 100_000
#: Random points are drawn this many runs at a time (the same stream as all at once).
DRAW_CHUNK = 4096


class StudyRuns:
    """The runs of a study, each {parameter name: value in the FMU's unit and type}, in a
    fixed order (the same study gives the same runs), made one at a time as they are
    iterated: their number is known at once (``len``), a 10^5 x 10^5 grid is never a list.
    ``check(limit)`` refuses a study of more than ``limit`` runs, or of two runs alike,
    before any is made."""

    def __init__(self, study, varied):
        self.study, self.varied = study, varied
        sampling = study.get("sampling", {})
        self.method = sampling.get("method", "grid")
        self.seed = sampling.get("seed", 0)
        if self.method == "grid":
            sizes = [len(p.spec["values"]) if "values" in p.spec else p.spec["points"] for p in varied]
            self.count = math.prod(sizes)
        else:
            self.count = sampling["runs"]

    def __len__(self):
        return self.count

    def __iter__(self):
        names = [p.name for p in self.varied]
        if self.method == "grid":
            for point in itertools.product(*self.axes()):
                yield dict(zip(names, point))
            return
        drawn = [p for p in self.varied if "seeds_from" not in p.spec]
        column = {p.name: i for i, p in enumerate(drawn)}
        for k, unit_point in enumerate(uniform_points(self.method, self.count, len(drawn), self.seed)):
            yield {p.name: p.spec["seeds_from"] + k if "seeds_from" in p.spec else
                   in_fmu_terms(p, from_unit_interval(p.spec, unit_point[column[p.name]]))
                   for p in self.varied}

    def axes(self):
        return [[in_fmu_terms(p, u) for u in grid_axis(p.spec)] for p in self.varied]

    def check(self, limit=DEFAULT_RUN_LIMIT):
        name = self.study["name"]
        if self.count > limit:
            raise OrchestrateError(f"study '{name}' has {self.count} runs, more than the limit of {limit} "
                                   "(--run-limit N raises it)")
        if self.method == "grid":  # the product of axes of distinct values has distinct points
            for parameter, axis in zip(self.varied, self.axes()):
                seen = set()
                for value in axis:
                    if run_id({parameter.name: value}) in seen:
                        raise OrchestrateError(f"study '{name}': parameter '{parameter.name}' takes the "
                                               f"value {value!r} twice; a run is identified by its parameters")
                    seen.add(run_id({parameter.name: value}))
            return
        seen = {}
        for k, run in enumerate(self):
            key = run_id(run)
            if key in seen:
                raise OrchestrateError(f"study '{name}': runs {seen[key]} and {k} have the same "
                                       f"parameters {run}; a run is identified by its parameters")
            seen[key] = k


def sample_runs(study, varied):
    """The runs of the study (a StudyRuns: iterate it)."""
    return StudyRuns(study, varied)


def grid_axis(spec):
    """An axis of a grid in study terms: the values, or points spread over the range."""
    if "values" in spec:
        return spec["values"]
    low, high = spec["range"] if "range" in spec else spec["factor"]
    return [float(x) for x in np.linspace(low, high, spec["points"])]


def uniform_points(method, count, dimensions, seed):
    """``count`` points of [0, 1)^dimensions, one at a time: independent uniform (drawn
    DRAW_CHUNK at a time), or a Latin hypercube (all at once: its strata need them all)."""
    if method == "latin_hypercube":
        from scipy.stats import qmc
        yield from qmc.LatinHypercube(d=max(dimensions, 1), seed=seed).random(count)
        return
    generator = np.random.default_rng(seed)
    for start in range(0, count, DRAW_CHUNK):
        yield from generator.random((min(DRAW_CHUNK, count - start), max(dimensions, 1)))


def from_unit_interval(spec, u):
    if "values" in spec:
        return spec["values"][min(int(u * len(spec["values"])), len(spec["values"]) - 1)]
    low, high = spec["range"] if "range" in spec else spec["factor"]
    return low + u * (high - low)


def in_fmu_terms(parameter, value):
    """A study value as the FMU takes it: converted to its unit, a factor applied to the
    nominal value, in the variable's Python type."""
    if "factor" in parameter.spec:
        return float(value) * parameter.nominal
    if parameter.value_type is float:
        a, b = parameter.to_fmu_unit
        return a * float(value) + b
    return parameter.value_type(value)


def run_id(parameters):
    """A stable identity of a run: a hash of its parameter values (names sorted, values as
    JSON, so 0.1 is always the same text and the same run on every machine)."""
    text = json.dumps(sorted(parameters.items()), allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]
