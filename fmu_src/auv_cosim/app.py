"""The AUV application's hooks into orchestrate (orchestrate.apps.Application), registered as
the entry point ``auv`` of the group ``orchestrate.applications``."""

import math

from orchestrate.apps import Application
from orchestrate.errors import OrchestrateError

from . import fleet, metrics, registry, systems
from .build import build_python_fmus
from .figures import AUV_VARIABLES, auv_figures
from .native_build import (FMI_VERSIONS, SUFFIX, NativeBuildError, build_native_fmus, build_native_ssps, native_models,
                           platform_notes)
from .runs import AuvRun
from .ssp.auv_systems import INTERFACE_VARIANTS
from .validity import law_region_exit


#: The study files the application ships (ssp/studies/ in a checkout).
STUDIES = registry.package_folder("auv_cosim.ssp") / "studies"


def native_systems():
    """{archive name: FMI version} of the native twins of the AUV systems (auv_sp_native,
    auv_sp_fmi3, ...): every system whose models all have a C twin, with their Model
    Exchange variants (auv_sp_native_me, auv_sp_native_me_plant, ...)."""
    return {f"{system}{SUFFIX[version]}{variant}": version for version in FMI_VERSIONS
            for system in registry.systems() for variant in INTERFACE_VARIANTS
            if all(registry.MODELS[model].native is not None for model in systems.needed_models(system))}


class AuvApplication(Application):
    name = "auv"
    metric_options = {
        "transient": (metrics.TRANSIENT, "s, start of the steady state of the metrics"),
        "settling_band": (metrics.SETTLING_BAND, "m, the band of the settling time and of converged"),
    }

    def default_system(self):
        return systems.default_system()

    def system_names(self):
        return [*registry.systems(), *native_systems()]

    def system(self, name):
        if name in registry.systems():
            return systems.build_auv_ssps([name])[name]
        if name not in native_systems() and fleet.parsed_fleet_name(name) is not None:
            return fleet.fleet_by_name(name)
        version = native_systems()[name]
        return build_native_ssps(fmi_versions=(version,))[name]

    def ships(self, name):
        return super().ships(name) or fleet.parsed_fleet_name(name) is not None

    def system_families(self):
        return [("auv_fleet_N_native", f"N = 1 .. {fleet.MAX_VEHICLES} vehicles of {fleet.DEFAULT_SYSTEM}, "
                 "each on its own helix (auv_fleet_N_fmi3: the FMI 3.0 FMUs, auv_fleet_N: the Python FMUs); "
                 "also python -m auv_cosim.fleet N")]

    def studies(self):
        return {path.stem: path for path in sorted(STUDIES.iterdir()) if path.suffix in (".toml", ".yaml", ".yml")}

    def build(self, report):
        written = []
        for path in build_python_fmus().values():
            written.append(path)
            report(str(path))
        for path in systems.build_auv_ssps().values():  # the FMUs just built are newer: rewritten
            written.append(path)
            report(str(path))
        for model in registry.MODELS.values():
            if model.native is None:
                report(f"{model.name}: no native twin declared in the registry, Python FMU only")
        for note in platform_notes():
            report(note)
        for path in build_native_fmus(names=native_models()).values():
            written.append(path)
            report(str(path))
        for path in build_native_ssps(rebuild=False).values():
            written.append(path)
            report(str(path))
        return written

    def describes(self, models):
        return AuvRun.of_models(models)

    def figures(self, result, folder):
        run = AuvRun.of(result)
        missing = run.missing(AUV_VARIABLES)
        if missing:
            return [], f"the paper's figures need the outputs {', '.join(missing)}, which this run did not record"
        return auv_figures(run, folder), None

    def summary(self, result):
        """Final and RMS (over time) e_v, e_h."""
        run = AuvRun.of(result)
        lines = []
        for name in ("e_v", "e_h"):
            if run.has(name) and len(run.time):
                values = run[name]
                lines.append(f"{name:<11} final {values[-1]:+.6g} m, "
                             f"RMS {metrics.rms(run.time, values):.6g} m")
        return lines

    def metric_names(self):
        return metrics.metric_names()

    def metric_units(self):
        return dict(metrics.METRIC_UNITS)

    def fit_metric_options(self, options, given, stop_time, where, study_stop_time=None):
        notes = []
        transient = options["transient"]
        if not (math.isfinite(transient) and transient >= 0):
            raise OrchestrateError(f"study '{where}': transient {transient!r} must be a finite number >= 0 "
                                   "(s, the start of the metrics' steady state)")
        if not transient < stop_time:
            if "transient" not in given:
                # the default suits the paper's 600 s; a shorter run gets half of itself as transient
                options["transient"] = stop_time / 2
                notes.append(f"study '{where}': the default transient of {transient:g} s does not end before "
                             f"the stop time {stop_time:g} s; the metrics take the steady state from "
                             f"{stop_time / 2:g} s (half the run; set transient in the study to choose)")
            elif study_stop_time is not None and transient < study_stop_time:
                # the study's own choice for its own length, kept as the same fraction of the run
                options["transient"] = transient * stop_time / study_stop_time
                notes.append(f"study '{where}': its transient of {transient:g} s, chosen for runs of "
                             f"{study_stop_time:g} s, does not end before --stop-time {stop_time:g} s; the "
                             f"metrics take the steady state from {options['transient']:g} s (the same "
                             "fraction of the run)")
            else:
                raise OrchestrateError(f"study '{where}': the transient ({transient:g} s) must end before the "
                                       f"stop time ({stop_time:g} s): set a shorter transient in the study")
        if not (math.isfinite(options["settling_band"]) and options["settling_band"] > 0):
            raise OrchestrateError(f"study '{where}': settling_band {options['settling_band']!r} "
                                   "must be a finite number > 0 (m)")
        return notes

    def metrics(self, result, options):
        run = AuvRun.of(result)
        missing = run.missing((*metrics.ERRORS, *metrics.TORQUES))
        if missing:
            raise OrchestrateError(f"metrics: the run has no output {', '.join(missing)}")
        return metrics.path_following_metrics(run.time, metrics.metric_columns(run),
                                              options["transient"], options["settling_band"])

    def region_exit(self, model, message):
        return law_region_exit(model, message)


APPLICATION = AuvApplication()
__all__ = ["APPLICATION", "AuvApplication", "NativeBuildError"]
