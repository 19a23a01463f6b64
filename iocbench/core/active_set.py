"""Exact primal active-set solver for small dense lasso QPs with sign and linear inequality constraints.

    min_x  x^T H x - 2 f^T x + sum_{i in L} l_i |x_i|    s.t.  x_j >= 0 (j in B),  G x >= 0

with H (n, n) symmetric positive definite, l_i > 0 the lasso weights of the coordinates L, B the sign-
constrained coordinates (disjoint from L) and G (m, n) general rows. The L1 term is handled on its
orthants (Nocedal & Wright, "Numerical Optimization", 2nd ed., Algorithm 16.3, with each lasso coordinate
either fixed at 0 or free with a fixed sign s_i, the linear term s_i l_i x_i and the blocking constraint
s_i x_i >= 0): the same iterates as the primal active-set method on the split z = z+ - z-, without the
singular Hessian of the split. Each iteration solves one equality-constrained QP on the free coordinates
and the working rows of G by its KKT system (dense LU, one step of iterative refinement).

Exactness: H positive definite makes the optimum unique, so the solution does not depend on the start or
the working set a caller passes (``warm``: the coordinates fixed at 0, the signs and the rows of G of a
previous, nearby solve; the start point is x = 0, which is feasible for every working set, so a warm
working set only changes the number of iterations). Returns None (the caller falls back to a general
solver) when a KKT system is singular or the iteration limit is reached. :func:`verify` tests a guessed
working set alone (one KKT solve): the optimum when that set is optimal, else None.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: iterations of the active-set loop before the solver declines (each adds or drops one constraint)
MAX_ITER = 500


@dataclass
class ActiveSet:
    """A working set: ``fixed`` (n,) bool (coordinate held at 0: a lasso coordinate at zero or an active
    sign constraint), ``sign`` (n,) in {-1, 0, 1} (the orthant of a free lasso coordinate), ``rows``
    (indices of the active rows of G, in the caller's G)."""

    fixed: np.ndarray
    sign: np.ndarray
    rows: list


@dataclass
class Solution:
    """x (n,), nu (m,) >= 0 the multipliers of G x >= 0 (Lagrangian f - nu^T G x), the final working set
    and the number of iterations."""

    x: np.ndarray
    nu: np.ndarray
    active: ActiveSet
    iterations: int


def lasso_qp(
    H: np.ndarray,
    f: np.ndarray,
    lasso: np.ndarray,
    lw: np.ndarray,
    nonneg: np.ndarray,
    G: np.ndarray,
    warm: ActiveSet | None = None,
    tol: float = 1e-13,
    x0: np.ndarray | None = None,
) -> Solution | None:
    """Solve the QP of the module docstring. ``lasso`` (k,) indices L with weights ``lw`` (k,) > 0,
    ``nonneg`` indices B, G (m, n). ``tol``: relative tolerance of the optimality and blocking tests.
    ``x0``: a feasible start (e.g. a previous solution moved into the feasible set); its zeros and
    signs make the working set (with the rows of ``warm`` that are active there); ignored when
    infeasible. Returns None when the solver declines (module docstring)."""
    n, m = H.shape[0], G.shape[0]
    lasso, nonneg = np.asarray(lasso, dtype=int), np.asarray(nonneg, dtype=int)
    lwf = np.zeros(n)
    lwf[lasso] = lw
    is_lasso = np.zeros(n, dtype=bool)
    is_lasso[lasso] = True
    is_nonneg = np.zeros(n, dtype=bool)
    is_nonneg[nonneg] = True
    gscale = max(float(np.max(np.abs(f), initial=0.0)), float(np.max(lwf, initial=0.0)), 1e-300)
    if warm is not None and warm.fixed.shape == (n,):
        fixed, sign = warm.fixed.copy(), warm.sign.copy()
        sign[~is_lasso] = 0
        fixed[~(is_lasso | is_nonneg)] = False
        fixed[is_lasso & (sign == 0)] = True
        rows = [r for r in warm.rows if r < m]
    else:
        fixed, sign, rows = is_lasso | is_nonneg, np.zeros(n, dtype=int), []
    x = np.zeros(n)
    if x0 is not None and _feasible(x0, is_nonneg, G):
        x = np.asarray(x0, dtype=float).copy()
        sign = np.where(is_lasso, np.sign(x), 0).astype(int)
        fixed = (is_lasso | is_nonneg) & (x == 0)
        act = np.abs(G @ x) <= 1e-14 * np.abs(G).sum(axis=1) * max(1.0, float(np.abs(x).max(initial=0.0)))
        rows = [r for r in (warm.rows if warm is not None else []) if r < m and act[r]]
    for it in range(1, MAX_ITER + 1):
        free = np.flatnonzero(~fixed)
        eqp = _equality_qp(H, f, lwf * sign, G, free, rows)  # lwf * sign: the orthants' linear term
        if eqp is None and (warm is not None or x0 is not None):  # a warm working set may turn dependent
            return lasso_qp(H, f, lasso, lw, nonneg, G, None, tol)
        if eqp is None:
            return None
        xs, nu_w = eqp
        step = xs - x
        alpha, block = _blocking(x, step, fixed, sign, is_lasso, is_nonneg, G, rows)
        if block is not None:  # step towards xs until a constraint outside the working set blocks
            x = x + alpha * step
            if block[0] == "coord":
                j = block[1]
                x[j], fixed[j], sign[j] = 0.0, True, 0
            else:
                rows = rows + [block[1]]
            continue
        x = xs  # the working set's optimum is feasible: test its multipliers
        x[~fixed & ((is_lasso & (sign * x < 0)) | (is_nonneg & (x < 0)))] = 0.0  # rounding below the blocking tolerance
        g = 2.0 * (H @ x) - 2.0 * f - (G[rows].T @ nu_w if rows else 0.0)  # gradient of the Lagrangian
        worst, what = tol * gscale, None
        if rows:
            k = int(np.argmin(nu_w))
            if -nu_w[k] > worst:
                worst, what = -nu_w[k], ("row", k)
        fx = np.flatnonzero(fixed)
        if fx.size:
            v = np.where(is_lasso[fx], np.abs(g[fx]) - lwf[fx], -g[fx])  # > 0: leaving 0 descends
            k = int(np.argmax(v))
            if v[k] > worst:
                worst, what = v[k], ("coord", int(fx[k]))
        if what is None:
            nu = np.zeros(m)
            nu[rows] = nu_w
            return Solution(x, nu, ActiveSet(fixed, sign, list(rows)), it)
        if what[0] == "row":
            rows = rows[: what[1]] + rows[what[1] + 1 :]
        else:
            j = what[1]
            fixed[j] = False
            if is_lasso[j]:
                sign[j] = -1 if g[j] > 0 else 1
    return None


def verify(
    H: np.ndarray,
    f: np.ndarray,
    lasso: np.ndarray,
    lw: np.ndarray,
    nonneg: np.ndarray,
    G: np.ndarray,
    warm: ActiveSet,
    tol: float = 1e-13,
    max_changes: int = 0,
) -> Solution | None:
    """The QP's optimum (arguments as in :func:`lasso_qp`) from a guessed working set ``warm`` (e.g. a
    previous, nearby solve's), else None. Each round is one equality-constrained solve on the working set,
    then every optimality condition is tested (the sign constraints of the free coordinates and every row
    of G, nonnegative row multipliers, |gradient| <= l on the lasso coordinates held at 0, no descent on
    the sign-constrained ones held at 0). When all hold the point is the optimum (unique: the same x as
    :func:`lasso_qp`); otherwise the most violated condition (primal ones first) changes the working set,
    for at most ``max_changes`` rounds (0: the guess alone is tested), then None."""
    n, m = H.shape[0], G.shape[0]
    lasso, nonneg = np.asarray(lasso, dtype=int), np.asarray(nonneg, dtype=int)
    if warm.fixed.shape != (n,) or any(r >= m for r in warm.rows):
        return None
    lwf = np.zeros(n)
    lwf[lasso] = lw
    is_lasso = np.zeros(n, dtype=bool)
    is_lasso[lasso] = True
    is_nonneg = np.zeros(n, dtype=bool)
    is_nonneg[nonneg] = True
    fixed, sign, rows = warm.fixed.copy(), warm.sign.copy(), list(warm.rows)
    sign[~is_lasso] = 0
    fixed[~(is_lasso | is_nonneg)] = False
    fixed[is_lasso & (sign == 0)] = True
    gscale = max(float(np.max(np.abs(f), initial=0.0)), float(np.max(lwf, initial=0.0)), 1e-300)
    gabs = np.abs(G).sum(axis=1)
    for it in range(1, max_changes + 2):
        eqp = _equality_qp(H, f, lwf * sign, G, np.flatnonzero(~fixed), rows)
        if eqp is None:
            return None
        x, nu_w = eqp
        scale = max(1.0, float(np.abs(x).max(initial=0.0)))
        s = np.where(is_lasso, sign, 1)
        signed = ~fixed & (is_lasso | is_nonneg)
        worst, what = 1e-14, None  # primal: relative violations of the sign constraints and rows
        v = np.where(signed, -s * x / scale, -np.inf)
        k = int(np.argmax(v))
        if v[k] > worst:
            worst, what = float(v[k]), ("fix", k)
        if m:
            v = -(G @ x) / (gabs * scale + 1e-300)
            v[rows] = -np.inf
            k = int(np.argmax(v))
            if v[k] > worst:
                worst, what = float(v[k]), ("add", k)
        if what is None:  # primal feasible: the dual conditions, relative to the gradient's scale
            x[signed & (s * x < 0)] = 0.0  # rounding below the tolerance, as in the iterations
            g = 2.0 * (H @ x) - 2.0 * f - (G[rows].T @ nu_w if rows else 0.0)
            worst = tol * gscale
            if rows and -float(nu_w.min()) > worst:
                worst, what = -float(nu_w.min()), ("drop", int(np.argmin(nu_w)))
            fx = np.flatnonzero(fixed)
            if fx.size:
                v = np.where(is_lasso[fx], np.abs(g[fx]) - lwf[fx], -g[fx])
                k = int(np.argmax(v))
                if v[k] > worst:
                    what = ("free", int(fx[k]))
            if what is None:
                nu = np.zeros(m)
                nu[rows] = nu_w
                return Solution(x, nu, ActiveSet(fixed, sign, rows), it)
        if it > max_changes:
            return None
        kind, j = what
        if kind == "fix":
            fixed[j], sign[j] = True, 0
        elif kind == "add":
            rows = rows + [j]
        elif kind == "drop":
            rows = rows[:j] + rows[j + 1 :]
        else:
            fixed[j] = False
            if is_lasso[j]:
                sign[j] = -1 if g[j] > 0 else 1
    return None


def _feasible(x, is_nonneg, G) -> bool:
    """x >= 0 on the sign-constrained coordinates and G x >= 0 (exactly: the start of the iterations)."""
    return bool(np.all(x[is_nonneg] >= 0) and np.all(G @ x >= 0))


def _blocking(x, step, fixed, sign, is_lasso, is_nonneg, G, rows):
    """(alpha, block): the longest step x + alpha step, alpha <= 1, that keeps the sign constraints of the
    free coordinates and the rows of G outside the working set; block names the constraint that stops
    it (("coord", j) or ("row", r)), None when the full step is feasible."""
    alpha, block = 1.0, None
    s = np.where(is_lasso, sign, 1)
    pv = s * step
    hit = ~fixed & (is_nonneg | is_lasso) & (pv < -1e-14 * max(1.0, float(np.abs(step).max(initial=0.0))))
    if hit.any():
        cand = np.flatnonzero(hit)
        ratios = np.maximum(s[cand] * x[cand], 0.0) / -pv[cand]
        k = int(np.argmin(ratios))
        if ratios[k] < alpha:
            alpha, block = float(ratios[k]), ("coord", int(cand[k]))
    if G.shape[0] > len(rows):
        gp = G @ step
        hit = gp < -1e-14 * np.abs(G).sum(axis=1) * max(1.0, float(np.abs(step).max(initial=0.0)))
        hit[rows] = False
        if hit.any():
            idx = np.flatnonzero(hit)
            ratios = np.maximum(G[idx] @ x, 0.0) / -gp[idx]
            k = int(np.argmin(ratios))
            if ratios[k] < alpha:
                alpha, block = float(ratios[k]), ("row", int(idx[k]))
    return alpha, block


def _equality_qp(H, f, c, G, free, rows):
    """(x (n,), nu (len(rows),)) minimising x^T H x - 2 f^T x + c^T x with x = 0 off ``free`` and
    G[rows] x = 0, from its KKT system [[2 H_FF, -G_WF^T], [G_WF, 0]] [x_F; nu] = [2 f_F - c_F; 0];
    None when that system is singular or not solved to a small residual."""
    n = H.shape[0]
    nf, nw = free.size, len(rows)
    K = np.zeros((nf + nw, nf + nw))
    K[:nf, :nf] = 2.0 * H[np.ix_(free, free)]
    rhs = np.zeros(nf + nw)
    rhs[:nf] = 2.0 * f[free] - c[free]
    if nw:
        GW = G[np.ix_(rows, free)]
        K[:nf, nf:] = -GW.T
        K[nf:, :nf] = GW
    try:
        sol = np.linalg.solve(K, rhs)
        sol = sol + np.linalg.solve(K, rhs - K @ sol)  # one step of iterative refinement
    except np.linalg.LinAlgError:
        return None
    if not np.all(np.isfinite(sol)):
        return None
    res = np.abs(K @ sol - rhs).max(initial=0.0)
    if res > 1e-8 * max(1.0, float(np.abs(rhs).max(initial=0.0)), float(np.abs(K).max() * np.abs(sol).max())):
        return None
    x = np.zeros(n)
    x[free] = sol[:nf]
    return x, sol[nf:]
