"""A third-party plugin distribution in miniature: a method, a system and a profile that iocbench
finds only through entry points (``ep_plugins-0.1.dist-info/entry_points.txt`` beside this file)."""

import time

import numpy as np

from iocbench.method import Method
from iocbench.profile import profile
from iocbench.system import System


class EPConstant(Method):
    """Constant weights equal to the normalisation value (a deliberately trivial estimator)."""

    name = "ep-constant"
    parameters = {"scale": 1.0}
    extension = "constant in t"
    invalid_parameters = [{"scale": -1.0}]

    def _validate(self, p):
        if not p["scale"] > 0:
            raise ValueError(f"ep-constant: parameter scale={p['scale']!r} must be > 0")

    def fit(self, problem):
        start = time.perf_counter()
        self.c_ = np.full(problem.system.q, problem.normalization.value)
        return self._finish(problem, start)

    def theta(self, t):
        return np.tile(self.c_, (np.asarray(t).size, 1))

    def get_state(self):
        return {"c": self.c_.tolist()}

    def set_state(self, state):
        self.c_ = np.asarray(state["c"], float)


class EPMass(System):
    """A single mass on a spring, states position [m] and velocity [m/s], force input [N]."""

    name = "ep-mass"
    state_names, state_units = ("p", "v"), ("m", "m/s")
    input_names, input_units = ("f",), ("N",)
    parameters = {"k": 1.0}
    weights = {"p": 2.0, "v": 1.0, "f": 1.0}
    varying = "f"
    x0_low, x0_high = (-1.0, -0.5), (1.0, 0.5)

    def dynamics(self, x, u):
        import casadi as ca

        return ca.vertcat(x[1], -self.params["k"] * x[0] + u[0])


@profile("2 + 0.5 cos(t)")
def ep_wave(t):
    """2 + 0.5 cos(t)."""
    return 2.0 + 0.5 * np.cos(t)
