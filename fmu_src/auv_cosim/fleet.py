"""A fleet of vehicles in one system: N plant + controller pairs of the default AUV system
(``ssp/auv_systems.py``), vehicle i following a helix of its own, for systems that grow.

Vehicle i is the default vehicle moved by ``vehicle_offset(i)`` in the horizontal plane: its
helix axis (the controller's ``path_center_x``, ``path_center_y``) and its start (the
plant's ``x0``, ``y0``, and the controller's inputs ``x``, ``y`` that start where the plant
does) move together, so every vehicle flies the paper's scenario on its own helix and no two
paths meet. The axes sit on a grid of ``SPACING`` with ``ROW_LENGTH`` vehicles a row.

Components are ``plant_007`` and ``controller_007``, wired as the default system wires
``plant`` and ``controller``; the results name each vehicle's columns by them
(``plant_007.x``). Every vehicle's pair uses the same two FMUs, so the archive holds each
FMU once. A fleet binds one parameter set, ``paper`` (the default system's first), per
component: the other sets would multiply the archive by four for a system that exists to
measure scale.

    python -m auv_cosim.fleet 64                  # build/ssp/auv_fleet_64_native.ssp
    python -m auv_cosim.fleet 3 --fmi python      # auv_fleet_3.ssp, the Python FMUs
    orchestrate run auv_fleet_64_native --variables plant_000.x,plant_063.x

``orchestrate run auv_fleet_N_native`` (or ``_fmi3``, or no suffix: the Python FMUs) also
writes the archive first if it is missing or older than its FMUs (the application's
``system``; ``orchestrate list`` shows the family).
"""

import argparse
import re
import sys
from pathlib import Path

from auv_cosim.ssp.auv_systems import CONNECTIONS, DEFAULT_EXPERIMENT, DEFAULT_SYSTEM, PARAMETER_CHANGES
from orchestrate import paths
from orchestrate.errors import OrchestrateError
from orchestrate.ssp.writer import SystemDescription, write_ssp

from . import registry
from .build import build_python_fmus, model_fmu_is_up_to_date
from .native_build import build_native_fmu, native_fmu_is_up_to_date
from .systems import component_defaults, needed_models

MAX_VEHICLES = 256
#: m between neighbouring helix axes: a helix of radius 30 m leaves 40 m between two paths.
SPACING = 100.0
ROW_LENGTH = 16
#: --fmi: the FMUs of a fleet, the suffix of their model names and of the archive's name.
VARIANTS = {"2": registry.NATIVE_SUFFIX[2], "3": registry.NATIVE_SUFFIX[3], "python": ""}
#: The set a fleet binds (the default system's default).
PARAMETER_SET = next(iter(PARAMETER_CHANGES))
#: What moves with a vehicle's offset (dx, dy): {component role: {variable: axis}}.
MOVED = {"plant": {"x0": 0, "y0": 1}, "controller": {"path_center_x": 0, "path_center_y": 1, "x": 0, "y": 1}}


def vehicle_offset(index):
    """(dx, dy) in m of vehicle ``index`` (0-based) from the default vehicle."""
    return SPACING * (index % ROW_LENGTH), SPACING * (index // ROW_LENGTH)


def vehicle_name(role, index):
    return f"{role}_{index:03d}"


def default_vehicle(fmus):
    """{role: parameter values} of the default vehicle: the default system's first set."""
    vehicle = {}
    for role, fmu in fmus.items():
        values = component_defaults(role, fmu)
        for variable, change in PARAMETER_CHANGES[PARAMETER_SET].get(role, {}).items():
            values[variable] = change(values[variable]) if callable(change) else change
        vehicle[role] = values
    return vehicle


def moved_vehicle(vehicle, offset):
    """{role: parameter values} of ``vehicle`` (default_vehicle) moved by ``offset``."""
    return {role: values | {variable: values[variable] + offset[axis] for variable, axis in MOVED[role].items()}
            for role, values in vehicle.items()}


def fleet_name(count, fmi="2"):
    return f"auv_fleet_{count}{VARIANTS[fmi]}"


#: A fleet's name, as fleet_name spells it: its count and the suffix of its variant.
FLEET_NAME = re.compile(r"auv_fleet_(?P<count>[0-9]{1,6})(?P<suffix>" + "|".join(
    re.escape(suffix) for suffix in sorted(VARIANTS.values(), key=len, reverse=True)) + ")")


def parsed_fleet_name(name):
    """(count, fmi) of a fleet's name (``auv_fleet_64_native``), or None if it names none;
    a count out of range is kept, for fleet_system to refuse in its words."""
    match = FLEET_NAME.fullmatch(name)
    if match is None:
        return None
    return int(match["count"]), next(fmi for fmi, suffix in VARIANTS.items() if suffix == match["suffix"])


def fleet_system(count, fmus, fmi="2"):
    """The SystemDescription of a fleet of ``count`` vehicles; ``fmus``: {"plant": .fmu,
    "controller": .fmu}, shared by every vehicle."""
    checked_count(count)
    components, connections, parameters = {}, [], {}
    default = default_vehicle(fmus)
    for index in range(count):
        names = {role: vehicle_name(role, index) for role in fmus}
        values = moved_vehicle(default, vehicle_offset(index))
        for role, fmu in fmus.items():
            components[names[role]] = fmu
            parameters[names[role]] = values[role]
        for start, end in CONNECTIONS:
            connections.append(tuple(renamed(endpoint, names) for endpoint in (start, end)))
    return SystemDescription(name=fleet_name(count, fmi), components=components, connections=connections,
                             parameter_sets={PARAMETER_SET: parameters},
                             description=f"{count} vehicles of {DEFAULT_SYSTEM}, each on its own helix",
                             **DEFAULT_EXPERIMENT)


def checked_count(count):
    if not (isinstance(count, int) and 1 <= count <= MAX_VEHICLES):
        raise OrchestrateError(f"a fleet has 1 .. {MAX_VEHICLES} vehicles, not {count!r}")


def renamed(endpoint, names):
    """"plant.x" as one vehicle's "plant_007.x"."""
    role, _, connector = endpoint.partition(".")
    return f"{names[role]}.{connector}"


def fleet_fmus(fmi="2", fmu_dir=None):
    """{"plant": path, "controller": path} of the default system's models in the variant
    ``fmi``, built first if missing or older than what they are made from."""
    fmu_dir = Path(fmu_dir or paths.fmu_dir())
    plant, controller = needed_models(DEFAULT_SYSTEM)
    fmus = {"plant": fmu_dir / f"{plant}{VARIANTS[fmi]}.fmu", "controller": fmu_dir / f"{controller}{VARIANTS[fmi]}.fmu"}
    if fmi == "python":
        stale = [model for model in (plant, controller)
                 if not model_fmu_is_up_to_date(registry.MODELS[model], fmu_dir)]
        if stale:
            build_python_fmus(fmu_dir, names=stale)
    else:
        for model in (plant, controller):
            if not native_fmu_is_up_to_date(model, int(fmi), fmu_dir):
                build_native_fmu(model, int(fmi), fmu_dir)
    return fmus


def write_fleet(count, fmi="2", target=None):
    """Write the fleet of ``count`` vehicles (default: <build>/ssp/<fleet_name>.ssp); its path."""
    target = Path(target) if target else paths.ssp_dir() / f"{fleet_name(count, fmi)}.ssp"
    return write_ssp(fleet_system(count, fleet_fmus(fmi), fmi), target)


def fleet_by_name(name):
    """The archive of the fleet ``name`` names (parsed_fleet_name) in the build folder,
    written first if missing or older than its FMUs."""
    count, fmi = parsed_fleet_name(name)
    checked_count(count)  # before any FMU is built
    target = paths.ssp_dir() / f"{fleet_name(count, fmi)}.ssp"
    fmus = fleet_fmus(fmi)
    if target.is_file() and all(target.stat().st_mtime >= path.stat().st_mtime for path in fmus.values()):
        return target
    return write_ssp(fleet_system(count, fmus, fmi), target)


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m auv_cosim.fleet", description=(
        "Write an SSP of N AUVs (plant + controller pairs of the default system), each on its own "
        "helix, sharing one FMU file per model. Run it by name: orchestrate run auv_fleet_N_native."))
    parser.add_argument("count", type=int, help=f"vehicles, 1 .. {MAX_VEHICLES}")
    parser.add_argument("--fmi", choices=VARIANTS, default="2",
                        help="the FMUs: native FMI 2.0 (default), native FMI 3.0, or the Python FMUs")
    parser.add_argument("--output", metavar="FILE.ssp", help="where to write it (default: the build folder's ssp/)")
    arguments = parser.parse_args(argv)
    try:
        print(write_fleet(arguments.count, arguments.fmi, arguments.output))
    except OrchestrateError as error:
        print(f"python -m auv_cosim.fleet: error: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
