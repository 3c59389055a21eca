"""A run's results in memory: the rows, and what is known of the columns (the component's
model, each variable's unit and causality), with one rule for naming a column."""

from dataclasses import dataclass, field

import numpy as np

from ..errors import OrchestrateError, listed

#: How many names an error lists at most (a table may have a million columns).
LISTED_NAMES = 20


@dataclass
class Result:
    """``columns``: "time", then "component.variable"; ``data``: a row per recorded point;
    ``models``: {component: its FMU's model identifier}; ``units`` and ``causalities``:
    {column: the FMU variable's unit / causality} where known; ``types``: {column: "Integer",
    "Boolean" or "String"} for the columns that are not Real (``data`` holds Integer and
    Boolean as exact doubles and a String as NaN; a column read by name comes back as int64,
    bool or an object array of str); ``texts``: {column: object array of str} of the String
    columns; ``parameter_sets``: the names of the parameter sets the run applied, in order."""
    columns: list
    data: np.ndarray
    models: dict = field(default_factory=dict)
    units: dict = field(default_factory=dict)
    causalities: dict = field(default_factory=dict)
    types: dict = field(default_factory=dict)
    texts: dict = field(default_factory=dict)
    parameter_sets: list = field(default_factory=list)

    @classmethod
    def of_plan(cls, plan, columns, data, types=None, texts=None):
        """The result of a run of ``plan`` (orchestrate.master.plan) with these rows (a String
        cell of ``data`` is set to NaN: its text is in ``texts``)."""
        units, causalities = {}, {}
        # by what was recorded, not by splitting the name: a component's name may hold dots
        recorded = {f"{name}.{variable.name}": (component, variable)
                    for name, component in plan.components.items() for variable in component.recorded}
        for column in columns[1:]:
            component, variable = recorded[column]
            units[column] = component.unit_of(variable.name)
            causalities[column] = variable.causality
        types = {column: kind for column, kind in zip(columns, types or ()) if kind != "Real"}
        data, texts = np.asarray(data), dict(texts or {})
        string_columns = [i for i, column in enumerate(columns) if types.get(column) == "String"]
        if string_columns and len(data):
            data = data.copy()
            data[:, string_columns] = np.nan
        return cls(list(columns), data, plan.models, units, causalities, types, texts, list(plan.applied_sets))

    @property
    def time(self):
        return self.data[:, 0]

    def __contains__(self, name):
        return name in self.columns

    def __getitem__(self, name):
        """The column ``name`` exactly ("component.variable" or "time")."""
        if name not in self.columns:
            raise OrchestrateError(f"results have no column '{name}'")
        values = self.data[:, self.columns.index(name)]
        kind = self.types.get(name)
        if kind == "String":
            return self.texts[name]
        if kind == "Integer":
            return values.astype(np.int64)
        if kind == "Boolean":
            return values != 0.0
        return values

    def resolve(self, name):
        """The column meant by ``name``: itself if it is one; a bare variable name only where
        exactly one column has it, else an error listing the candidates."""
        return resolve_column(self.columns, name, self.models)

    def series(self, name):
        return self[self.resolve(name)]

    def outputs(self):
        """{variable: array} of the output columns (an output exists even when unconnected,
        and a connected input repeats it)."""
        return {variable_part(column, self.models): self[column] for column in self.columns[1:]
                if self.causalities.get(column) == "output"}


def variable_part(column, components=()):
    """The variable of the "component.variable" ``column``: after the longest of
    ``components`` (names, which may hold dots) it begins with, else after the first dot."""
    owner = owner_of(column, components)
    return column[len(owner) + 1:] if owner is not None else column.partition(".")[2]


def owner_of(name, components):
    """The longest of ``components`` that ``name`` begins with, followed by a dot; None if
    none does. Only the prefixes of ``name`` that end before one of its dots are looked up,
    so a name costs its length, not the number of components (pass a set for many names)."""
    names = components if isinstance(components, (set, frozenset, dict)) else set(components)
    position = name.rfind(".")
    while position >= 0:
        if name[:position] in names:
            return name[:position]
        position = name.rfind(".", 0, position)
    return None


def resolve_column(columns, name, components=()):
    """``name`` if it is one of ``columns``; for a bare variable name, the one column whose
    variable part it is (the rule of ``resolve_name``). ``components``: the component names
    (default: what precedes each column's first dot)."""
    components = set(components) or {column.partition(".")[0] for column in columns[1:]}
    found = resolve_name(name, columns[1:], components)
    if found is None:
        if name in columns:
            return name
        raise OrchestrateError(f"results have no variable '{name}' "
                               f"(columns: {listed(columns[1:], LISTED_NAMES, ', ')})")
    return found


def resolve_name(name, qualified, components):
    """The one rule for naming a variable in every command: ``name`` is one of the
    "component.variable" names ``qualified``, or a bare variable name that exactly one of
    them has. A name that begins with a component ("component.") means that component's
    variable and nothing else. None if nothing has the name; several is an error naming
    them."""
    if name in qualified:
        return name
    components = components if isinstance(components, (set, frozenset, dict)) else set(components)
    candidates = [] if owner_of(name, components) is not None else \
        [full for full in qualified if full.endswith(name) and variable_part(full, components) == name]
    if len(candidates) == 1:
        return candidates[0]
    if candidates:
        raise OrchestrateError(f"'{name}' is ambiguous: {listed(candidates, LISTED_NAMES, ', ')} "
                               "(give component.variable)")
    return None
