"""Check fixture: values are taken unchecked, so a NaN input flows silently into x and y."""

from lag_fixture import LagFixture


class AcceptsNaN(LagFixture):
    def _checked_setter(self, variable):
        def set_value(value):
            setattr(self, variable.name, value)
            self._outputs_stale = True
        return set_value
