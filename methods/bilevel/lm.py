"""Constrained Levenberg-Marquardt for F(x) = ||r(x)||^2 with an exact Jacobian.

Each iteration takes the Levenberg-Marquardt step of the Gauss-Newton model (Marquardt scaling;
g = J^T r, M = J^T J, D = diag(M)):

    h = argmin_h  g^T h + 1/2 h^T (M + mu D) h   s.t.  lo <= x + h <= hi,  c(x) + G(x) h >= 0,

with c(x) >= 0 the linearised inequality constraints (here Theta >= 0 at the training instants,
``constraints(x) -> (c, G)``). The unconstrained step is used when it satisfies both; otherwise
the QP is solved by qpOASES (the suite's dense QP builder, iocbench.core.qp.qp_solver). The
step is accepted when the gain ratio

    rho = (F(x) - F(x + h)) / (-(2 g^T h + h^T M h))

is positive (mu *= max(1/3, 1 - (2 rho - 1)^3)), else rejected (mu *= nu, nu *= 2; Nielsen's
update, Madsen, Nielsen and Tingleff, "Methods for non-linear least squares problems", 2004). A
step with c(x + h) < -1e-9 (the constraints are nonlinear in the frequencies) is halved until
c >= -1e-9, at most 12 times, else rejected. A step whose forward solve fails is rejected, so the
iterate is always the best point found; after ``max_fail`` consecutive failures the search stops
there and says so.

Stops when the relative cost decrease of an accepted step is below ``tol``, when a step is below
1e-12 (||x|| + 1e-12), when F <= ``cost_floor`` (exact data fitted to rounding: the caller passes
1e-20 times the mean square of the data), after ``max_iter`` iterations, or once ``time.monotonic()``
passes ``deadline`` (the fit's wall-time budget, :data:`iocbench.core.solvebounds.FIT_WALL_TIME`;
status :data:`~iocbench.core.solvebounds.FIT_BUDGET_STATUS`, checked before each iteration).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from iocbench.core.qp import qp_solver
from iocbench.core.solvebounds import FIT_BUDGET_STATUS

FEAS_TOL = 1e-9
XTOL = 1e-12


@dataclass
class LMResult:
    x: np.ndarray
    cost: float
    status: str
    iterations: int
    evaluations: int
    failed_solves: int
    converged: bool
    qp_steps: int = 0


def constrained_step(M, g, mu, x, lo, hi, constraints=None, qp_cache=None):
    """The damped step h (or None when the QP fails) of the module docstring, and whether a QP ran.
    ``qp_cache``: the search's own dict of QP solvers (:func:`iocbench.core.qp.qp_solver`), so each step's
    QP hot-starts from the previous step's active set (the steps of one search differ little: a cold
    qpOASES solve of a 102-variable, 240-row step took ~350 working-set changes and 45-80 ms)."""
    diag = np.maximum(np.diag(M), 1e-12 * max(np.diag(M).max(), 1e-300))
    H = M + mu * np.diag(diag)
    try:
        h = np.linalg.solve(H, -g)
    except np.linalg.LinAlgError:
        h = None
    c, G = constraints(x) if constraints is not None else (np.zeros(0), np.zeros((0, x.size)))
    inside = h is not None and np.all(x + h >= lo) and np.all(x + h <= hi) and np.all(c + G @ h >= 0)
    if inside:
        return h, False
    solver = qp_solver("qpoases", x.size, c.size, qp_cache)  # built silently (the qpOASES banner)
    res = solver(h=H, g=g, a=G, lba=-c, uba=np.full(c.size, np.inf), lbx=lo - x, ubx=hi - x)
    if not solver.stats().get("success", False):
        return None, True
    return np.asarray(res["x"]).ravel(), True


def levenberg_marquardt(
    evaluate,
    linearize,
    x0,
    lo,
    hi,
    constraints=None,
    max_iter: int = 100,
    tol: float = 1e-10,
    max_fail: int = 8,
    cost_floor: float = 0.0,
    deadline: float | None = None,
) -> LMResult:
    """Minimise F. evaluate(x) -> object with .cost, .ok, .status; linearize(x, ev) -> (g, M);
    constraints(x) -> (c (k,), G (k, size)) or None; deadline a ``time.monotonic()`` instant or None."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    x = np.clip(np.asarray(x0, float), lo, hi)
    ev = evaluate(x)
    if not ev.ok:
        return LMResult(x, np.inf, f"forward solve failed at the initial point ({ev.status})", 0, 1, 1, False)
    g, M = linearize(x, ev)
    F, mu, nu = ev.cost, 1e-3, 2.0
    qp_cache: dict = {}  # this search's QP solvers: hot starts follow its own steps only (reproducible)
    n_eval, n_fail, n_qp, consecutive, status, converged = 1, 0, 0, 0, "maximum iterations reached", False
    it = 0
    while it < max_iter:
        if deadline is not None and time.monotonic() >= deadline:
            status = FIT_BUDGET_STATUS
            break
        it += 1
        if not np.any(g) or F <= cost_floor:
            status, converged = "zero gradient" if F > cost_floor else "cost below the exact-data floor", True
            break
        h, used_qp = constrained_step(M, g, mu, x, lo, hi, constraints, qp_cache)
        n_qp += used_qp
        feasible = h is not None
        if feasible:  # the linearisation can miss the curvature in W: halve back into c >= 0
            for _ in range(12):
                xn = np.clip(x + h, lo, hi)
                feasible = constraints is None or constraints(xn)[0].min(initial=0.0) >= -FEAS_TOL
                if feasible:
                    break
                h = 0.5 * h
        if not feasible:
            mu, nu = mu * nu, nu * 2
            if mu > 1e20:
                status = "stopped: no feasible step (Theta >= 0) at any damping"
                break
            continue
        s = xn - x
        if np.linalg.norm(s) <= XTOL * (np.linalg.norm(x) + XTOL):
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
    return LMResult(x, F, status, it, n_eval, n_fail, converged, n_qp)
