"""Check fixture: each step adds a little noise from an unseeded generator."""

import random

from lag_fixture import LagFixture


class Nondeterministic(LagFixture):
    def advance(self, time, step):
        super().advance(time, step)
        self._x += 1e-9 * random.random()
