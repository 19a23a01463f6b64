"""A test method that takes E (so studies pass their E axis to it) and a validated parameter alpha."""

import numpy as np

from iocbench.method import Method


class WithE(Method):
    name = "test_withe"
    parameters = {"E": 2, "alpha": 1.0, "omega": [0.5, 2.5]}

    def _validate(self, p):
        if not p["alpha"] > 0:
            raise ValueError(f"alpha={p['alpha']!r} must be > 0")

    def skip(self, problem):
        if self.params["E"] > problem.train.N // 4:
            return True, f"E={self.params['E']} is too large for N={problem.train.N}"
        return False, ""

    def theta(self, t):
        return np.ones((np.asarray(t).size, 3))
