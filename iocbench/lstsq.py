"""Exact bounded linear least squares, shared by the residual methods (spIOC, per-step KKT)."""

from __future__ import annotations

import numpy as np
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
