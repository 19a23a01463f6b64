"""The bilevel method's constrained Levenberg-Marquardt search (methods/bilevel/lm.py) on a linear least
squares with binding bounds and a binding inequality: its QP steps reach the constrained optimum, and a
search gives the same bits whatever was solved before it (each search hot-starts only its own QPs)."""

from types import SimpleNamespace

import numpy as np
from scipy.optimize import minimize

from iocbench.methods.bilevel.lm import levenberg_marquardt


def _problem(seed: int, n: int = 12):
    rng = np.random.default_rng(seed)
    A, b = rng.normal(size=(40, n)), rng.normal(size=40) * 3
    lo, hi = np.full(n, -0.5), np.full(n, 0.5)
    G = np.eye(n)[:-1] - np.eye(n, k=1)[:-1]  # x_i - x_{i+1} >= 0: a decreasing x

    def evaluate(x):
        r = A @ x - b
        return SimpleNamespace(cost=float(r @ r), ok=True, status="ok", r=r)

    def linearize(x, ev):
        return A.T @ ev.r, A.T @ A

    return A, b, lo, hi, G, evaluate, linearize, (lambda x: (G @ x, G))


def test_qp_steps_reach_the_constrained_optimum_and_do_not_depend_on_earlier_searches():
    A, b, lo, hi, G, evaluate, linearize, cons = _problem(0)
    first = levenberg_marquardt(evaluate, linearize, np.zeros(A.shape[1]), lo, hi, cons, max_iter=200)
    assert first.qp_steps > 0 and first.converged, first
    ref = minimize(lambda x: np.sum((A @ x - b) ** 2), np.zeros(A.shape[1]), jac=lambda x: 2 * A.T @ (A @ x - b),
                   bounds=list(zip(lo, hi)), constraints=[{"type": "ineq", "fun": lambda x: G @ x, "jac": lambda x: G}],
                   method="SLSQP", options={"ftol": 1e-14, "maxiter": 500})  # fmt: skip
    assert abs(first.cost - ref.fun) <= 1e-6 * ref.fun, (first.cost, ref.fun)
    other = _problem(1)  # QPs of the same sizes in between
    levenberg_marquardt(other[5], other[6], np.zeros(A.shape[1]), other[2], other[3], other[7], max_iter=200)
    again = levenberg_marquardt(evaluate, linearize, np.zeros(A.shape[1]), lo, hi, cons, max_iter=200)
    assert np.array_equal(again.x, first.x) and again.cost == first.cost and again.iterations == first.iterations
