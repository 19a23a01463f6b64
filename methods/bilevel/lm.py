"""Projected Levenberg-Marquardt for F(x) = ||r(x)||^2 with an exact Jacobian.

Each iteration solves (M + mu diag(M)) h = -g (Marquardt scaling; g = J^T r, M = J^T J), projects
x + h onto the box [lo, hi]; a step that leaves ``feasible`` (e.g. Theta >= 0) is rejected like a
step that increases F, so the damping grows and the step shortens until it stays feasible. The
step is accepted when the gain ratio

    rho = (F(x) - F(x + s)) / (-(2 g^T s + s^T M s))

is positive (mu *= max(1/3, 1 - (2 rho - 1)^3)), else rejected (mu *= nu, nu *= 2; Nielsen's
update, Madsen, Nielsen and Tingleff, "Methods for non-linear least squares problems", 2004). A
step whose forward solve fails is rejected the same way, so the iterate is always the best point
found; after ``max_fail`` consecutive failures the search stops there and says so.

Stops when the relative cost decrease of an accepted step is below ``tol``, when a step is below
tol * (||x|| + tol), when F <= ``cost_floor`` (exact data fitted to rounding: the caller passes
tol^2 times the mean square of the data), or after ``max_iter`` iterations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class LMResult:
    x: np.ndarray
    cost: float
    status: str
    iterations: int
    evaluations: int
    failed_solves: int
    converged: bool


def levenberg_marquardt(
    evaluate,
    linearize,
    x0,
    lo,
    hi,
    feasible=None,
    max_iter: int = 100,
    tol: float = 1e-10,
    max_fail: int = 8,
    cost_floor: float = 0.0,
) -> LMResult:
    """Minimise F. evaluate(x) -> object with .cost, .ok, .status; linearize(x, ev) -> (g, M)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    x = np.clip(np.asarray(x0, float), lo, hi)
    ev = evaluate(x)
    if not ev.ok:
        return LMResult(x, np.inf, f"forward solve failed at the initial point ({ev.status})", 0, 1, 1, False)
    g, M = linearize(x, ev)
    F, mu, nu = ev.cost, 1e-3, 2.0
    n_eval, n_fail, consecutive, status, converged = 1, 0, 0, "maximum iterations reached", False
    n_infeasible = 0
    it = 0
    while it < max_iter:
        it += 1
        if not np.any(g) or F <= cost_floor:
            status, converged = "zero gradient" if F > cost_floor else "cost below the exact-data floor", True
            break
        diag = np.maximum(np.diag(M), 1e-12 * max(np.diag(M).max(), 1e-300))
        try:
            h = np.linalg.solve(M + mu * np.diag(diag), -g)
        except np.linalg.LinAlgError:
            mu, nu = mu * nu, nu * 2
            continue
        xn = np.clip(x + h, lo, hi)
        if feasible is not None and not feasible(xn):  # leaves Theta >= 0: reject, shorter step
            n_infeasible += 1
            mu, nu = mu * nu, nu * 2
            if mu > 1e20:
                status = "stopped at the Theta >= 0 boundary (every shorter step leaves it)"
                break
            continue
        s = xn - x
        if np.linalg.norm(s) <= tol * (np.linalg.norm(x) + tol):
            status, converged = "step below tol", True
            break
        evn = evaluate(xn)
        n_eval += 1
        pred = -(2 * g @ s + s @ M @ s)
        if evn.ok and evn.cost < F and pred > 0:
            rho = (F - evn.cost) / pred
            small = F - evn.cost <= tol * F
            x, F, ev = xn, evn.cost, evn
            g, M = linearize(x, ev)
            mu *= max(1 / 3, 1 - (2 * rho - 1) ** 3)
            nu, consecutive = 2.0, 0
            if small:
                status, converged = "cost decrease below tol", True
                break
        else:
            if not evn.ok:
                n_fail += 1
                consecutive += 1
                if consecutive >= max_fail:
                    status = (
                        f"stopped: {consecutive} consecutive forward solves failed ({evn.status}); "
                        "returned the best point so far"
                    )
                    break
            mu, nu = mu * nu, nu * 2
            if mu > 1e20:
                status, converged = "no further decrease (damping limit)", True
                break
    return LMResult(x, F, status, it, n_eval, n_fail, converged)
