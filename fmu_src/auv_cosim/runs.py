"""An AUV run's results read by role: which component is the plant, which the controller
(from the model identifiers the registry knows), and each output by its variable name."""

from dataclasses import dataclass

from orchestrate.errors import OrchestrateError

from . import registry


@dataclass
class AuvRun:
    """A Result (orchestrate.results.Result) of a system made of the registry's plant and one
    of its controllers."""
    result: object
    plant: str              # component names
    controller: str
    controller_model: object

    @classmethod
    def of(cls, result):
        """The AUV view of ``result``, or None if it is not a plant-and-controller system."""
        roles = cls.roles(result.models)
        return None if roles is None else cls(result, *roles)

    @staticmethod
    def roles(models):
        """(plant component, controller component, controller model) of a system of these
        components ({component: model identifier}), or None if it is not one plant of the
        registry with one of its controllers."""
        found = {}
        for component, identifier in models.items():
            model = registry.model_of(identifier)
            if model is not None:
                found.setdefault(model.role, []).append((component, model))
        plants, controllers = found.get(registry.PLANT, []), found.get(registry.CONTROLLER, [])
        if len(plants) != 1 or len(controllers) != 1:
            return None
        return plants[0][0], controllers[0][0], controllers[0][1]

    @classmethod
    def of_models(cls, models):
        return cls.roles(models) is not None

    @property
    def time(self):
        return self.result.time

    def column(self, name):
        """The column of output ``name``, of whichever component outputs it; None if absent."""
        for component in (self.plant, self.controller):
            column = f"{component}.{name}"
            if column in self.result.columns and self.result.causalities.get(column, "output") == "output":
                return column
        return None

    def has(self, *names):
        return all(self.column(name) is not None for name in names)

    def missing(self, names):
        return [name for name in names if self.column(name) is None]

    def __getitem__(self, name):
        column = self.column(name)
        if column is None:
            raise OrchestrateError(f"the run recorded no output '{name}' of '{self.plant}' or "
                                   f"'{self.controller}'")
        return self.result[column]

    def unit(self, name):
        """The unit the FMU declares for output ``name`` (None if it declares none)."""
        return self.result.units.get(self.column(name))

    def estimate(self, axis):
        """(values, label) of the controller's estimate of d_``axis``: sign x its output, as
        the registry declares; None if it declares none or the run did not record it."""
        declared = self.controller_model.estimates.get(axis)
        if declared is None or self.column(declared[0]) is None:
            return None
        output, sign = declared
        label = f"{'-' if sign < 0 else ''}{output} ({self.controller_model.name}'s estimate)"
        return sign * self[output], label
