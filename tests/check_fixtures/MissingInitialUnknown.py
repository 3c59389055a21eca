"""Check fixture: the output y is left out of ModelStructure/InitialUnknowns."""

from lag_fixture import LagFixture


class MissingInitialUnknown(LagFixture):
    def to_xml(self, model_options=None):
        root = super().to_xml(model_options)
        initial_unknowns = root.find("ModelStructure/InitialUnknowns")
        initial_unknowns.remove(initial_unknowns[-1])  # y's, the last
        return root
