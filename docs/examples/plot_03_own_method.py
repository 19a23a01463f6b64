"""
Your own method
===============

A method is a class with a ``name``, a ``parameters`` dict of :class:`iocbench.params.Param` specs (the
constructor checks every value), ``fit(problem)`` setting fitted state ending in ``_`` and ``theta(t)``
returning Theta_hat of shape (len(t), q). ``problem.kkt`` is the KKT structure every residual method shares:
``constant_system`` gives the residual ``A z + C lambda - b`` of constant weights, ``linear_system(basis,
offset)`` that of any model linear in its coefficients.
"""

import time

import numpy as np

import iocbench
from iocbench.checks import check_method
from iocbench.method import Method
from iocbench.params import Param


class RidgeConstant(Method):
    """Constant weights by ridge-regularised least squares on the KKT residual."""

    name = "ridge-constant"
    label, color, marker = "ridge (constant)", "tab:purple", "v"
    parameters = {"ridge": Param(0.0, "float", low=0, unit="residual units^2", doc="ridge weight")}
    extension = "constant in t"

    def fit(self, problem):
        start = time.perf_counter()
        k, v = problem.norm_index, problem.normalization.value
        A, b, C = problem.kkt.constant_system(k, v)  # rows: D * N * m residuals
        K = np.hstack([A, C])
        reg = np.sqrt(self.params["ridge"]) * np.eye(K.shape[1])
        sol = np.linalg.lstsq(np.vstack([K, reg]), np.r_[b, np.zeros(K.shape[1])], rcond=None)[0]
        self.const_ = np.insert(sol[: A.shape[1]], k, v)  # the fixed weight back in place
        return self._finish(problem, start, objective=float(np.sum((K @ sol - b) ** 2)))

    def theta(self, t):
        return np.tile(self.const_, (np.asarray(t).size, 1))

    def get_state(self):
        return {"const": self.const_.tolist()}

    def set_state(self, state):
        self.const_ = np.asarray(state["const"], float)


# %%
# The contract check (a tiny fit, data untouched, shapes, JSON round trip, every value a spec must
# reject) raises an AssertionError naming the broken rule, if any.
check_method(RidgeConstant)

# %%
# A bad hyperparameter is refused in one line naming it and its value.
try:
    RidgeConstant(ridge=-1.0)
except ValueError as exc:
    print(exc)

# %%
# Fit it like any shipped method: the class itself stands for the name.
train = iocbench.generate_demos("sys1", "constant", Ts=0.1, N=30, count=4, seed=0)
est = iocbench.fit(RidgeConstant, "sys1", train, ridge=1e-8)
print({w: round(float(v), 4) for w, v in zip(est.weight_names_, est.theta([0.0])[0])})
