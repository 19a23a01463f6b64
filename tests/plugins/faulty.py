"""Test methods for the fault suite: fits returning non-finite results, a ValueError inside fit, a
parameter of any type (a grid mixing strings and numbers), and a plugin whose import leaves a marker
file (to prove which commands import path plugins)."""

import os
import time

import numpy as np

from iocbench.method import Method

if os.environ.get("IOCBENCH_TEST_IMPORT_MARKER"):
    with open(os.environ["IOCBENCH_TEST_IMPORT_MARKER"], "a") as fh:
        fh.write(f"{os.getpid()}\n")


class _Constant(Method):
    parameters = {}

    def fit(self, problem):
        start = time.perf_counter()
        self.const_ = np.full(problem.system.q, problem.normalization.value)
        return self._finish(problem, start, objective=self._objective())

    def _objective(self):
        return 0.0

    def theta(self, t):
        return np.tile(self.const_, (np.asarray(t).size, 1))

    def get_state(self):
        return {"const": self.const_.tolist()}

    def set_state(self, state):
        self.const_ = np.asarray(state["const"], float)


class NaNTheta(_Constant):
    name = "test_nan_theta"

    def theta(self, t):
        return np.full((np.asarray(t).size, self.const_.size), np.nan)


class InfObjective(_Constant):
    name = "test_inf_objective"

    def _objective(self):
        return float("inf")


class RaisesValueError(_Constant):
    name = "test_value_error"

    def fit(self, problem):
        raise ValueError("matrices are not aligned inside the solver")


class RaisesLinAlgError(_Constant):
    name = "test_linalg_error"

    def fit(self, problem):
        raise np.linalg.LinAlgError("SVD did not converge")


class AnyTag(_Constant):
    name = "test_any_tag"
    parameters = {"tag": 0}


class NaNAway(_Constant):
    """Finite at the training instants, NaN anywhere else (so only scoring on new times finds it)."""

    name = "test_nan_away"

    def fit(self, problem):
        self.train_t_ = np.unique(problem.train.t[:, :-1].ravel())
        return super().fit(problem)

    def theta(self, t):
        t = np.asarray(t, float).reshape(-1)
        out = np.tile(self.const_, (t.size, 1))
        out[~np.isin(np.round(t, 9), np.round(self.train_t_, 9))] = np.nan
        return out

    def get_state(self):
        return {"const": self.const_.tolist(), "train_t": self.train_t_.tolist()}

    def set_state(self, state):
        self.const_ = np.asarray(state["const"], float)
        self.train_t_ = np.asarray(state["train_t"], float)
