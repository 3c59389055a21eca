"""SSP archives out: writing one atomically; packing an SSD folder and its FMUs. (Archives
in, at any depth, are extracted by ``orchestrate.extraction``.)"""

import zipfile
from pathlib import Path

from ..errors import OrchestrateError
from ..overwrite import replacing
from .schema import NS, SSD_NAME, parse_xml


def fmu_sources(ssd_path):
    """The ``source`` of every component in the SSD (e.g. "resources/AuvPlant.fmu")."""
    root = parse_xml(ssd_path).getroot()
    return [c.get("source") for c in root.iter(f"{{{NS['ssd']}}}Component")]


def pack_ssp(ssd_path, fmu_dir, target):
    """Write ``target`` from ``ssd_path`` and the FMUs it names, found in ``fmu_dir`` by file name."""
    ssd_path, fmu_dir = Path(ssd_path), Path(fmu_dir)
    members = {SSD_NAME: ssd_path}
    for source in fmu_sources(ssd_path):
        fmu = fmu_dir / Path(source).name
        if not fmu.is_file():
            raise OrchestrateError(f"{ssd_path}: component source '{source}': {fmu} does not exist")
        members[source] = fmu
    return write_archive(target, members)


def write_archive(target, members, inputs=(), may_replace=True, rule=""):
    """Write the zip archive ``target`` from ``members`` ({name in the archive: a Path to
    copy, or bytes}) by orchestrate.overwrite's rule: never over one of the member files or
    ``inputs``, never over what is not a regular file, over an existing file only if
    ``may_replace`` (else ``rule`` says why not). It is written beside ``target`` and
    renamed, so it is never seen half-written; returns ``target`` as a Path."""
    target = Path(target)
    inputs = [*inputs, *(content for content in members.values() if isinstance(content, Path))]
    with replacing(target, inputs, may_replace, rule) as scratch:
        with zipfile.ZipFile(scratch, "w", zipfile.ZIP_DEFLATED) as archive:
            for name, content in members.items():
                if isinstance(content, Path):
                    archive.write(content, name)
                else:
                    archive.writestr(name, content)
    return target


def is_ssp_archive(path):
    """Whether the regular file ``path`` is a zip archive with an SSD at its root."""
    try:
        with zipfile.ZipFile(path) as archive:
            return SSD_NAME in archive.namelist()
    except (OSError, zipfile.BadZipFile):
        return False
