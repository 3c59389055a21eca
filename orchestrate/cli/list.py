"""``orchestrate list``: the systems and studies the installed applications ship, where each
is, and the parameter sets of each system built so far."""

from .. import apps, paths
from ..errors import OrchestrateError, one_line
from ..ssp.reader import open_system
from .info import aligned


def add_arguments(listing):
    """The arguments of ``orchestrate list``."""
    listing.set_defaults(command=list_command)


def list_command(arguments):
    print("\n".join(listing()))
    return 0


def listing():
    """The lines of ``orchestrate list``."""
    folder = paths.ssp_dir()
    lines = [f"systems (run one by name: orchestrate run NAME; built into {folder})"]
    rows = []
    shipped = apps.shipped_systems()
    for name in shipped:
        archive = folder / f"{name}.ssp"
        rows.append((name, *built_system_row(archive)) if archive.is_file()
                    else (name, "not built yet", "orchestrate build builds it, so does running it by name"))
    families = [family for app in apps.applications() for family in app.system_families()]
    others = sorted(path for path in folder.glob("*.ssp") if path.stem not in shipped) if folder.is_dir() else []
    rows += [(path.stem, *built_system_row(path)) for path in others]
    rows += [(pattern, "made when run by name", what) for pattern, what in families]
    lines += aligned(rows, indent="  ") if rows else ["  none"]
    studies = apps.shipped_studies()
    lines.append("studies (orchestrate sweep SYSTEM NAME)")
    lines += aligned([(name, str(path)) for name, path in studies.items()], indent="  ") if studies else ["  none"]
    return lines


def built_system_row(archive):
    """(path, its parameter sets) of a built system's archive, or what is wrong with it."""
    try:
        with open_system(archive) as system:
            sets = [s.name for s in system.parameter_sets] + [s.name for s in system.alternative_sets or ()]
    except OrchestrateError as error:
        return str(archive), f"unreadable: {one_line(error)}"
    return str(archive), "parameter sets: " + (", ".join(dict.fromkeys(sets)) or "none")
