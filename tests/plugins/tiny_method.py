"""A user IOC method defined outside ``methods/`` (loaded as tests/plugins/tiny_method.py:TinyLSQ).

Constant weights by plain (ridge-regularised) least squares over the projected KKT residual
(paper eq. (4) without bounds): the active-constraint multipliers are free of sign.
"""

import time

import numpy as np

from iocbench.method import Method


class TinyLSQ(Method):
    name = "tiny-lsq"
    parameters = {"ridge": 0.0}
    extension = "constant weights at every t"
    invalid_parameters = [{"ridge": -1.0}]

    def _validate(self, p):
        if not isinstance(p["ridge"], (int, float)) or p["ridge"] < 0:
            raise ValueError(f"method {self.name!r}: parameter ridge={p['ridge']!r} must be >= 0")

    def fit(self, problem):
        start = time.perf_counter()
        q, j0 = problem.system.q, problem.norm_index
        A, b, C = problem.kkt.constant_system(j0, problem.normalization.value)
        AC = np.hstack([A, C])
        r = np.sqrt(self.params["ridge"]) * np.eye(AC.shape[1])
        z = np.linalg.lstsq(np.vstack([AC, r]), np.r_[b, np.zeros(AC.shape[1])], rcond=None)[0]
        self.w_ = np.insert(z[: q - 1], j0, problem.normalization.value)
        return self._finish(problem, start)

    def theta(self, t):
        return np.tile(self.w_, (np.asarray(t, float).reshape(-1).size, 1))

    def get_state(self):
        return {"w": self.w_.tolist()}

    def set_state(self, state):
        self.w_ = np.asarray(state["w"], float)
