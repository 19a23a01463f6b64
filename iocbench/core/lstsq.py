"""Exact linear least squares with bounds or linear inequalities, shared by the residual methods (spIOC,
per-step KKT, TTD-IOC's inner solve with Theta >= 0)."""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack, solve_triangular
from scipy.optimize import nnls


def bounded_lstsq(A: np.ndarray, b: np.ndarray, nonneg: np.ndarray) -> tuple[np.ndarray, float]:
    """Exact min ||A x - b||^2 s.t. x[j] >= 0 where ``nonneg[j]``; A (r, p), b (r,) -> (x (p,), ||r||^2).

    Columns are scaled to unit norm (all-zero columns get x = 0); the free columns are eliminated
    by an orthogonal projection, NNLS solves for the bounded ones, then the free ones follow by
    (minimum-norm) least squares. No iteration tolerance is involved.
    """
    A, b = np.asarray(A, float), np.asarray(b, float)
    nonneg = np.asarray(nonneg, bool)
    p = A.shape[1]
    x = np.zeros(p)
    norms = np.linalg.norm(A, axis=0)
    live = norms > 1e-300 * max(1.0, norms.max(initial=0.0))
    if not live.any():
        return x, float(b @ b)
    As = A[:, live] / norms[live]
    bnd = nonneg[live]
    z = np.zeros(As.shape[1])
    Af, Ab = As[:, ~bnd], As[:, bnd]
    if Af.shape[1]:
        U, s, _ = np.linalg.svd(Af, full_matrices=False)
        Uf = U[:, s > s.max() * max(Af.shape) * np.finfo(float).eps]
    else:
        Uf = np.zeros((A.shape[0], 0))
    if Ab.shape[1]:
        Pb = Ab - Uf @ (Uf.T @ Ab)
        Pr = b - Uf @ (Uf.T @ b)
        z[bnd] = nnls(Pb, Pr, maxiter=50 * Ab.shape[1])[0]
    if Af.shape[1]:
        z[~bnd] = np.linalg.lstsq(Af, b - Ab @ z[bnd], rcond=None)[0]
    x[live] = z / norms[live]
    r = A @ x - b
    return x, float(r @ r)


def triangular_reduce(K: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """(R, c) with ||K w - b||^2 = ||R w - c||^2 + (||b||^2 - ||c||^2) for every w: K = Q R (reduced QR),
    c = Q^T b, by Householder reflectors applied to b (LAPACK dgeqrf, dormqr; Q is never formed);
    R (k, k) upper triangular. None when K (r, k) is not of full column rank (r < k or a pivot below
    1e3 k eps max|R_ii|)."""
    K, b = np.asarray(K, float), np.asarray(b, float)
    k = K.shape[1]
    if k == 0 or K.shape[0] < k:
        return None
    qr, tau, _, info = lapack.dgeqrf(K)
    if info != 0:
        return None
    R = np.triu(qr[:k])
    dR = np.abs(np.diag(R))
    if not dR.min() > 1e3 * k * np.finfo(float).eps * dR.max():
        return None
    cq, _, info = lapack.dormqr("L", "T", qr, tau, b[:, None], lwork=max(1, 64 * k))
    return (R, cq[:k, 0]) if info == 0 else None


def inequality_lstsq(
    R: np.ndarray, c: np.ndarray, G: np.ndarray, tol: float = 1e-10
) -> tuple[np.ndarray, np.ndarray] | None:
    """Exact min ||R w - c||^2 s.t. G w >= 0 for a nonsingular upper-triangular R (k, k), G (m, k)
    (any full-rank least squares reduces to this form: :func:`triangular_reduce`).

    Lawson & Hanson, *Solving Least Squares Problems* (1974), ch. 23: with u = R w - c the problem is
    the least-distance program min ||u|| s.t. (G R^-1) u >= -G w_ls (w_ls = R^-1 c, the unconstrained
    solution), whose solution is the normalised residual of one NNLS (scipy). The active set it finds
    (positive NNLS duals) is then solved exactly as an equality-constrained least squares (null-space
    method) and its multipliers lambda >= 0 (grad ||R w - c||^2 = G_a^T lambda_a) are computed.

    Returns (w (k,), lambda (m,)) or None when an input is not finite or the result fails its check
    (G w >= -tol scale, lambda >= -1e-8 scale): the caller then uses a QP solver. Deterministic: no
    iteration tolerance, no state between calls.
    """
    R, c, G = np.asarray(R, float), np.asarray(c, float), np.asarray(G, float)
    if not (np.isfinite(R).all() and np.isfinite(c).all() and np.isfinite(G).all()):
        return None
    k, m = R.shape[1], G.shape[0]
    w = solve_triangular(R, c, check_finite=False)
    lam = np.zeros(m)
    gmax = max(np.abs(G).max(initial=0.0), 1e-300)
    scale = max(np.abs(w).max(initial=0.0), 1e-300) * gmax
    if m == 0 or np.all(G @ w >= -tol * scale):
        return w, lam
    E = solve_triangular(R, G.T, trans="T", check_finite=False).T  # G R^-1 (m, k)
    M = np.vstack([E.T, -(G @ w)[None, :]])  # (k+1, m)
    d = np.zeros(k + 1)
    d[k] = 1.0
    y = nnls(M, d, maxiter=50 * max(m, k + 1))[0]
    r = M @ y - d
    if not abs(r[k]) > 1e-300:
        return None  # infeasible (not with G w >= 0: w = 0 is feasible) or a breakdown
    active = np.flatnonzero(y > 0)
    w = _equality_lstsq(R, c, G[active])
    grad = 2.0 * R.T @ (R @ w - c)
    if active.size:
        lam[active] = np.linalg.lstsq(G[active].T, grad, rcond=None)[0]
    gscale = max(np.abs(grad).max(initial=0.0), np.abs(R.T @ c).max(initial=0.0), 1e-300) / gmax
    if np.any(G @ w < -tol * scale) or np.any(lam < -1e-8 * gscale):
        return None
    return w, np.maximum(lam, 0.0)


def _equality_lstsq(R: np.ndarray, c: np.ndarray, Ga: np.ndarray) -> np.ndarray:
    """min ||R w - c|| s.t. Ga w = 0: w = N v with N an orthonormal basis of null(Ga) (QR of Ga^T)."""
    k = R.shape[1]
    if Ga.shape[0] == 0:
        return solve_triangular(R, c, check_finite=False)
    Qa, Ra = np.linalg.qr(Ga.T, mode="complete")
    dRa = np.abs(np.diag(Ra))
    rank = int(np.sum(dRa > max(Ga.shape) * np.finfo(float).eps * max(dRa.max(initial=0.0), 1e-300)))
    N = Qa[:, rank:]
    if N.shape[1] == 0:
        return np.zeros(k)
    RN = R @ N  # full column rank (R nonsingular, N orthonormal): LAPACK dgels, QR-based
    _, v, info = lapack.dgels(RN, c)
    if info != 0:
        v = np.linalg.lstsq(RN, c, rcond=None)[0]
    return N @ v[: N.shape[1]]


def lasso_inequality_lstsq(
    R: np.ndarray,
    c: np.ndarray,
    G: np.ndarray,
    lasso: np.ndarray,
    lw: np.ndarray,
    signs: np.ndarray | None = None,
    rows: np.ndarray | None = None,
    max_rounds: int = 60,
    tol: float = 1e-10,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """Exact min ||R w - c||^2 + sum_i lw_i |w_i| (i in ``lasso``, lw_i > 0) s.t. G w >= 0, for a
    nonsingular upper-triangular R (k, k) and G (m, k): (w (k,), lambda (m,) the multipliers of G w >= 0,
    signs (len(lasso),) the orthant, rows: the rows of G in the last working set).

    Orthants: on s (s_i w_i >= 0 on the lasso coordinates) the L1 term is the linear term
    sum_i lw_i s_i w_i, absorbed into the least squares (||R w - c||^2 + (lw s)^T w = ||R w - c_s||^2 +
    const, R^T c_s = R^T c - lw s / 2), so an orthant is one :func:`inequality_lstsq` with the rows of G
    and s_i e_i. Its solution is the global optimum exactly when every lasso coordinate at 0 has a
    subgradient in [-lw_i, lw_i], i.e. the multiplier mu_i of s_i w_i >= 0 is <= 2 lw_i (the objective is
    strictly convex: the optimum is unique and lies in the orthant of its signs). Otherwise the coordinates
    with mu_i > 2 lw_i (1 + tol) flip sign: the previous point is feasible in the new orthant and not
    optimal there, so the objective falls every round.

    Rows: only a working subset of G enters each solve (``rows``, e.g. the active rows of a previous,
    nearby solve; default none); rows the solution violates are added and the orthant solved again. A
    relaxation whose optimum satisfies every row is the optimum with every row, so the result is exact.
    ``signs``: the start orthant (default the signs of the unconstrained least squares). None when
    :func:`inequality_lstsq` declines or ``max_rounds`` is reached (the caller then uses a QP solver).
    """
    R, c, G = np.asarray(R, float), np.asarray(c, float), np.asarray(G, float)
    lasso, lw = np.asarray(lasso, dtype=int), np.asarray(lw, dtype=float)
    k, m, nl = R.shape[1], G.shape[0], lasso.size
    if signs is None or np.shape(signs) != (nl,):
        w_ls = solve_triangular(R, c, check_finite=False)
        signs = np.where(w_ls[lasso] < 0, -1.0, 1.0)
    s = np.where(np.asarray(signs, float) < 0, -1.0, 1.0)
    work = np.zeros(m, dtype=bool)
    if rows is not None:
        work[np.asarray(rows, dtype=int)] = True
    gabs = np.abs(G).sum(axis=1)
    S = np.zeros((nl, k))
    S[np.arange(nl), lasso] = 1.0
    for _ in range(max_rounds):
        idx = np.flatnonzero(work)
        Gx = np.vstack([G[idx], S * s[:, None]])
        lin = np.zeros(k)
        lin[lasso] = lw * s
        cs = c - 0.5 * solve_triangular(R, lin, trans="T", check_finite=False)
        out = inequality_lstsq(R, cs, Gx, tol)
        if out is None:
            return None
        w, lam = out
        viol = ~work & (G @ w < -1e-14 * gabs * max(1.0, float(np.abs(w).max(initial=0.0))))
        if viol.any():  # a row outside the working set is violated: add every such row
            work |= viol
            continue
        mu = lam[idx.size :]
        flip = mu > 2.0 * lw * (1.0 + tol)  # mu > 0 only on active sign rows (w_i = 0 to rounding)
        if not flip.any():
            lam_g = np.zeros(m)
            lam_g[idx] = lam[: idx.size]
            return w, lam_g, s, idx
        s = np.where(flip, -s, s)
    return None
