"""Check fixture: y = x + k u declares no dependency on the input u (a wrong feedthrough)."""

from dataclasses import replace

from lag_fixture import LagFixture


class WrongDependency(LagFixture):
    variables = tuple(replace(v, depends_on=()) if v.name == "y" else v for v in LagFixture.variables)

    # Defined here, not only inherited, for a reason beyond this fixture: pythonfmu 0.7 frees
    # the module of a script whose functions do not keep it alive when the last instance is
    # freed, and a second instantiation in the same process then fails (findClass).
    def compute_outputs(self):
        self.x = self._x
        self.y = self._x + self.k * self.u  # depends on u, whatever the declaration says
