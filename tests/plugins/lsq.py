"""A tiny fast test method: constant Theta by least squares on the projected KKT residual.

Theta(t) = const; the normalised weight is fixed (Problem.normalization), the others solve
min ||A z + C lam - b|| (lam unconstrained in sign here: the test systems have no active constraints).
``sleep`` [s] pads each fit (to have a run to kill mid-way). When IOCBENCH_TEST_MARKERS is set, every
fit writes one marker file there (to count executions per cell).
"""

import json
import os
import time
import uuid

import numpy as np

from iocbench.method import Method


class ConstantLSQ(Method):
    name = "test_lsq"
    parameters = {"sleep": 0.0, "ridge": 0.0}
    extension = "constant in t"

    def _validate(self, p):
        if not p["sleep"] >= 0:
            raise ValueError(f"sleep={p['sleep']!r} must be >= 0")
        if not p["ridge"] >= 0:
            raise ValueError(f"ridge={p['ridge']!r} must be >= 0")

    def fit(self, problem):
        start = time.perf_counter()
        markers = os.environ.get("IOCBENCH_TEST_MARKERS")
        if markers:
            os.makedirs(markers, exist_ok=True)
            name = os.path.join(markers, uuid.uuid4().hex)
            with open(f"{name}.tmp", "w") as f:  # renamed when complete: a killed worker leaves no half marker
                json.dump({"seed": str(problem.train.meta["seed"]), "params": self.params}, f)
            os.replace(f"{name}.tmp", f"{name}.json")
        if self.params["sleep"]:
            time.sleep(self.params["sleep"])
        q, k = problem.system.q, problem.norm_index
        free = [j for j in range(q) if j != k]
        A, b, C = problem.kkt.constant_system(k, problem.normalization.value)
        AC = np.hstack([A, C])
        if self.params["ridge"]:
            AC = np.vstack([AC, np.sqrt(self.params["ridge"]) * np.eye(AC.shape[1])])
            b = np.r_[b, np.zeros(AC.shape[1])]
        sol = np.linalg.lstsq(AC, b, rcond=None)[0]
        z = sol[: len(free)]
        theta = np.zeros(q)
        theta[k] = problem.normalization.value
        theta[free] = z
        self.const_ = theta
        return self._finish(problem, start, iterations=1, objective=float(np.sum((AC @ sol - b) ** 2)))

    def theta(self, t):
        return np.tile(self.const_, (np.asarray(t).size, 1))

    def get_state(self):
        return {"const": self.const_.tolist()}

    def set_state(self, state):
        self.const_ = np.asarray(state["const"], float)
