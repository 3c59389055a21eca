"""Build the AUV SSP packages (build/ssp/auv_sp.ssp, auv_backstepping.ssp) from their
description in ``ssp/auv_systems.py`` and the project's FMUs."""

import importlib.util
from pathlib import Path

from .build import FMU_DIR, PROJECT_FMUS, REPOSITORY, build_project_fmus
from .errors import OrchestrateError
from .ssp_pack import SSP_DIR
from .ssp_write import write_ssp

SYSTEMS_SOURCE = REPOSITORY / "ssp" / "auv_systems.py"
#: What the archives are written from, besides the FMUs: a newer one means rewrite.
DESCRIPTION_SOURCES = (SYSTEMS_SOURCE, REPOSITORY / "fmu_src" / "auv_core" / "parameters.py",
                       Path(__file__), Path(__file__).with_name("ssp_write.py"))
_module = None


def auv_systems():
    """The module ``ssp/auv_systems.py`` (loaded from the repository, as the FMU scripts are)."""
    global _module
    if _module is None:
        spec = importlib.util.spec_from_file_location("auv_systems", SYSTEMS_SOURCE)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        _module = module
    return _module


def needed_fmus(name):
    systems = auv_systems()
    return [systems.PLANT_FMU, systems.VARIANTS[name][0]]


def write_auv_ssp(name, fmus, target):
    """Write the AUV system ``name`` ("auv_sp", "auv_backstepping") to ``target``;
    ``fmus``: {model identifier: .fmu path}."""
    return write_ssp(auv_systems().auv_system(name, fmus), target)


def build_auv_ssps(names=None, rebuild=False, fmu_dir=FMU_DIR, ssp_dir=SSP_DIR):
    """Write build/ssp/<name>.ssp for the AUV systems ``names`` (default: all), building
    first the FMUs they need (all of them if ``rebuild``, else the missing ones); an archive
    is written again when missing, older than its sources, or on ``rebuild``. {name: path}"""
    fmu_dir, ssp_dir = Path(fmu_dir), Path(ssp_dir)
    systems = auv_systems()
    names = list(systems.VARIANTS) if names is None else list(names)
    unknown_systems = [name for name in names if name not in systems.VARIANTS]
    if unknown_systems:
        raise OrchestrateError(f"no AUV system named {', '.join(unknown_systems)} "
                               f"(known: {', '.join(systems.VARIANTS)})")
    needed = list(dict.fromkeys(fmu for name in names for fmu in needed_fmus(name)))
    unknown = [fmu for fmu in needed if fmu not in PROJECT_FMUS]
    if unknown:
        raise OrchestrateError(f"{SYSTEMS_SOURCE}: no build recipe for {', '.join(unknown)}")
    missing = needed if rebuild else [fmu for fmu in needed if not (fmu_dir / f"{fmu}.fmu").is_file()]
    if missing:
        build_project_fmus(fmu_dir, names=missing)
    fmus = {fmu: fmu_dir / f"{fmu}.fmu" for fmu in needed}
    written = {}
    for name in names:
        target = ssp_dir / f"{name}.ssp"
        sources = [*DESCRIPTION_SOURCES, *(fmus[fmu] for fmu in needed_fmus(name))]
        if rebuild or not target.is_file() or \
                target.stat().st_mtime < max(p.stat().st_mtime for p in sources):
            write_auv_ssp(name, fmus, target)
        written[name] = target
    return written
