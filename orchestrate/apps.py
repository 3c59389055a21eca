"""Applications: what a domain adds on top of the generic master.

The generic layer co-simulates any SSP of any FMUs. An application (the AUV path-following
one is ``auv_cosim.app``) adds what only it knows: the system ``orchestrate run`` runs when
none is given and how to build it, the figures and summary lines of a run of its systems,
the metrics a sweep keeps, and which FMU messages mean a model left its region of validity
(orchestrate.outcomes). Applications are found through the entry-point group
``orchestrate.applications`` of the installed distributions (or ``register``ed by a
program), and asked in turn; the arrows point from the application to this layer only.
"""

import sys
from importlib.metadata import entry_points
from pathlib import Path

from . import paths
from .errors import OrchestrateError, did_you_mean, one_line

ENTRY_POINT_GROUP = "orchestrate.applications"
_registered = []
_loaded = None


class Application:
    """The hooks an application may provide; every one has a neutral default, so an
    application overrides only what it has."""

    #: A short name (the entry point's), for messages.
    name = "application"
    #: Options of ``metrics`` a study file may set: {key: (default, what it is)}.
    metric_options = {}

    def default_system(self):
        """The SSP ``orchestrate run`` runs when none is given, built first if needed; None
        if the application has none."""
        return None

    def system_names(self):
        """The names of the systems the application ships (each found by name from anywhere:
        ``orchestrate run NAME``), whether built yet or not."""
        return []

    def system(self, name):
        """The SSP of the system ``name`` (one it ``ships``), built first if missing or stale."""
        raise KeyError(name)

    def ships(self, name):
        """Whether ``name`` is a system of the application: one of ``system_names``, or one
        of a family it makes by name on demand (``system_families``)."""
        return name in self.system_names()

    def system_families(self):
        """[(the family's name pattern, what it is and how it is made)] of the systems the
        application makes by name on demand beyond ``system_names`` (e.g. a fleet of N
        vehicles), as ``orchestrate list`` shows them."""
        return []

    def studies(self):
        """{name: path} of the study files the application ships (``orchestrate sweep SYSTEM NAME``)."""
        return {}

    def build(self, report):
        """Build everything the application ships (``orchestrate build``); ``report(line)``
        takes one line per path written or per thing left out. Returns the paths."""
        return []

    def describes(self, models):
        """Whether a system of these components ({component: model identifier}) is one of
        the application's, so its figures, summary and metrics apply."""
        return False

    def figures(self, result, folder):
        """Write the figures of ``result`` (orchestrate.results.table.Result) into ``folder``;
        (paths written, a note on what was not drawn and why, or None)."""
        return [], None

    def summary(self, result):
        """Lines for the end of the run summary."""
        return []

    def metric_names(self):
        """The names ``metrics`` gives (a study's ``metrics`` list chooses among them)."""
        return []

    def metric_units(self):
        """{name: unit} of the metrics ``metrics`` gives, as FMI writes units ("m", "N.m",
        "1" or "" for a dimensionless one); the sweep keeps them in its table and its
        figures label their axes with them."""
        return {}

    def fit_metric_options(self, options, given, stop_time, where, study_stop_time=None):
        """Make ``options`` (the defaults, with the study's values for the keys in ``given``)
        fit runs that stop at ``stop_time``: change a default that does not fit, and a value
        the study gave for its own stop time ``study_stop_time`` when --stop-time replaced it
        (None: it did not); refuse a value the study gave for runs of this stop time that
        cannot work. Returns a line for each value changed."""
        return []

    def metrics(self, result, options):
        """{name: value} of one run's ``result``; ``options``: ``metric_options`` with the
        study's values. Raises OrchestrateError when the run lacks what they need."""
        return {}

    def region_exit(self, model, message):
        """Whether ``message``, the last thing an FMU of model identifier ``model`` logged
        before the run stopped, says that a value left the region where the model holds:
        (variable name, its value, the bound as text), or None. Such a run is reported as
        ``left_region`` instead of ``diverged`` (orchestrate.outcomes)."""
        return None


def register(application):
    """Add an application (before or instead of those installed)."""
    global _loaded
    _registered.append(application)
    _loaded = None


def unregister(application):
    global _loaded
    _registered.remove(application)
    _loaded = None


def applications():
    """The registered applications, then the installed ones (entry points), each once. An
    installed application that fails to load is left out with a warning: the generic
    master works without it."""
    global _loaded
    if _loaded is None:
        installed = []
        for entry in entry_points(group=ENTRY_POINT_GROUP):
            try:
                installed.append(entry.load())
            except Exception as error:  # noqa: BLE001 (a broken plug-in must not break the master)
                print(f"orchestrate: warning: application '{entry.name}' ({entry.value}) is "
                      f"left out, it failed to load: {type(error).__name__}: {one_line(error)}",
                      file=sys.stderr)
        _loaded = list(dict.fromkeys([*_registered, *installed]))
    return _loaded


def application_for(models):
    """The first application that describes a system of these components, or None."""
    return next((app for app in applications() if app.describes(models)), None)


def application_named(name):
    return next((app for app in applications() if app.name == name), None)


def default_system():
    """The first application's default system, or None if no application has one."""
    for app in applications():
        system = app.default_system()
        if system is not None:
            return system
    return None


def shipped_systems():
    """{name: application} of every system an application ships, the first one's where two share a name."""
    found = {}
    for app in applications():
        for name in app.system_names():
            found.setdefault(name, app)
    return found


def shipping(name):
    """The first application that ships the system ``name`` (of its names or of a family it
    makes on demand), or None."""
    return next((app for app in applications() if app.ships(name)), None)


def shipped_studies():
    """{name: path} of every study file an application ships, the first one's where two share a name."""
    found = {}
    for app in applications():
        for name, path in app.studies().items():
            found.setdefault(name, Path(path))
    return found


def named_as_shipped(path, folder):
    """Whether ``path`` names a shipped file by its bare name or as the docs spell it in a
    checkout (``folder``/name): any other folder is the user's, and a file missing there is
    an error, never silently another."""
    return path.parent == Path(".") or path.parent.as_posix().endswith(folder)


def find_system(given):
    """The SSP ``given`` names: an existing archive or folder, else a system an application
    ships (by name: ``auv_sp_native``, also spelled ``auv_sp_native.ssp`` or as the path of
    its archive in the build folder), else the file of that name in the build folder."""
    path = Path(given)
    if path.exists():
        return path
    name = path.stem if path.suffix.lower() == ".ssp" else path.name
    shipped = shipped_systems()
    maker = shipping(name)
    if maker is not None and named_as_shipped(path, "build/ssp"):
        return Path(maker.system(name))
    built = paths.ssp_dir() / f"{name}.ssp"
    if path.parent == Path(".") and built.is_file():
        return built
    known = ", ".join(shipped) or "none"
    raise OrchestrateError(f"{given}: no such SSP archive or folder, nor a system known by name "
                           f"(known: {known}; orchestrate list shows where each is)"
                           + did_you_mean(name, shipped))


def find_study(given):
    """The study file ``given`` names: an existing file, else a study an application ships
    (by name: ``monte_carlo``, also as ``monte_carlo.toml`` or the path it has in a checkout)."""
    path = Path(given)
    if path.exists():
        return path
    studies = shipped_studies()
    if path.stem in studies and path.suffix.lower() in ("", ".toml", ".yaml", ".yml") \
            and named_as_shipped(path, "ssp/studies"):
        return studies[path.stem]
    raise OrchestrateError(f"{given}: no such study file, nor a study known by name (known: "
                           f"{', '.join(studies) or 'none'}; orchestrate list shows where each is)"
                           + did_you_mean(path.stem, studies))
