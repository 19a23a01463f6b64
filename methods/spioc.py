"""spIOC (Menner et al. 2019; paper eq. (4)): one constant weight vector theta (q,).

    min_{theta, nu_d, lambda_d}  sum_d || sum_i J_i^T theta + J_N^T nu_d + G_d^T lambda_d ||^2
    s.t. lambda >= 0 on constraints active at the data, lambda = 0 on inactive ones,
         theta >= 0 (parameter ``nonneg``), theta[w] = v for the normalised weight (w, v).

nu_d is projected out by the KKT structure (iocbench.core.kkt), so with Theta_d(t_i) = basis z + offset,
z the q-1 free weights, this is the bounded linear least squares ||A z + C lambda - b||^2 of
``kkt.linear_system``, solved exactly (active-set NNLS after eliminating the unbounded columns).

``uncertainty_``: the regression covariance of that least squares at the estimate
(:func:`iocbench.core.uncertainty.kkt_regression`; bounds not imposed, errors in variables ignored), or
with ``bootstrap`` = B > 0 the scatter over B resamples of the demonstrations.
"""

from __future__ import annotations

import numpy as np

from iocbench.core.lstsq import bounded_lstsq
from iocbench.core.uncertainty import kkt_regression
from iocbench.method import Method
from iocbench.params import Param


class SpIOC(Method):
    """Constant weights by the spIOC least squares (paper eq. (4))."""

    name = "spioc"
    label, color, marker = "spIOC", "tab:orange", "s"
    parameters = {
        "nonneg": Param(True, "bool", doc="keep every weight >= 0 (the convexity the forward problem needs)"),
        "bootstrap": Param(
            0, "int", low=0, doc="resamples of the demonstrations for the standard errors (0: regression covariance)"
        ),
    }
    extension = "constant weights: theta(t) is the same vector at every t"

    def fit(self, problem) -> SpIOC:
        kkt, q, j0 = problem.kkt, problem.system.q, problem.norm_index
        free = [j for j in range(q) if j != j0]
        A, b, C = kkt.constant_system(j0, problem.normalization.value)
        bounded = np.r_[np.full(q - 1, bool(self.params["nonneg"])), np.ones(C.shape[1], bool)]
        sol, obj = bounded_lstsq(np.hstack([A, C]), b, bounded)
        theta = np.empty(q)
        theta[j0] = problem.normalization.value
        theta[free] = sol[: q - 1]
        self.theta_const_ = theta
        self.lam_ = sol[q - 1 :]
        self.uncertainty_ = kkt_regression(problem, self.theta, bootstrap=int(self.params["bootstrap"]))
        self.diagnostics_ = dict(
            objective=obj,
            relative_residual=float(np.sqrt(obj) / max(np.linalg.norm(b), 1e-300)),
            n_active=int(C.shape[1]),
        )
        return self

    def theta(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=float).reshape(-1)
        return np.tile(self.theta_const_, (t.size, 1))

    def get_state(self) -> dict:
        return {"theta_const": self.theta_const_.tolist()}

    def set_state(self, state: dict) -> None:
        self.theta_const_ = np.asarray(state["theta_const"], dtype=float)
