"""TTD-IOC's inner least squares compressed to a size independent of D (demos sharing one time grid).

When every demo has the stage times t_0..t_{N-1}, Theta at step i is Omega(W, t_i) A, so the projected
residual of all demos is r = sum_d [Mp_d T(W) z + C_d lam] - b, with T(W) (N (q-1), p) the map from the
free entries z of A (:mod:`iocbench.core.trig`) to the per-step free weights y[i*(q-1) + c] =
sum_r Omega(W, t_i)[r] z[c (2E+1) + r]. Its normal equations only need the Gram of the per-step feature
Jacobians summed over demos (:func:`iocbench.core.kkt.feature_gram`, computed once):

    H = [[G_ff, GC_f], [GC_f^T, CC]] = K_y^T K_y,    g = K_y^T b = -value [G_f0 1; GC_0^T 1],
    K_y = [Mp_free, C]  (D Nm, N (q-1) + n_active),  b = -value Mp 1_{norm}

(G_f0: the rows of the free per-step weights, columns of the normalised weight; 1: sum over steps).
A Cholesky factor R (rank x ncols), R^T R = H (pivoted when H is numerically rank deficient: ``_factor``),
and c with R^T c = g rewrite

    ||K_y [T(W) z; lam] - b||^2 = ||R [T(W) z; lam] - c||^2 + const,   const = min_y ||K_y y - b||^2

for every W, z, lam: the inner problem of :mod:`iocbench.methods.ttd_ioc.varpro` keeps its exact form
with rank (<= N (q-1) + n_active) rows instead of D Nm. Per W the cost is one (2E+1 + 2E, N) x
(N, (q-1) rank) product (the rows and their W-derivative) plus the solve, independent of D. The Gram
squares the condition number of the per-step regressor, so the compressed system is used only when the
projection lost few digits (``FeatureGram.digits_lost``) and the factorisation is small
(``MAX_COLUMNS``), and a result is trusted only where cond(K_c(W)) <= ``MAX_COND``
(:meth:`CompressedSystem.trusted`; the relative error of the normal equations grows like PIVOT_RTOL
cond^2): otherwise the caller repeats the search on the full rows (sys2, cond ~ 2e5, is such a case).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack, solve_triangular

from iocbench.core import trig
from iocbench.core.kkt import feature_gram

MAX_COLUMNS = 1200  # N (q-1) + n_active above this: the O(ncols^3) factorisation and O(ncols^2) memory lose
MAX_DIGITS_LOST = 4.0  # the projection G = M^T M - F^T F may cancel at most this many digits
PIVOT_RTOL = 1e-14  # pivoted Cholesky stops at pivots below this times the largest diagonal entry
MAX_COND = 1e3  # trusted at W when cond(K_c(W)) <= this: Gram and truncation errors ~ PIVOT_RTOL cond^2 <= 1e-8


def shared_grid(t) -> bool:
    """True when every demo (row of t (D, N) [s]) has the same stage times."""
    t = np.asarray(t, dtype=float)
    return bool(np.all(t == t[:1]))


@dataclass(eq=False)
class CompressedSystem:
    """R_t (N, (q-1) rank) and R_C (rank, n_active): R split into the per-step-weight and multiplier
    columns (R_t[i, c*rank + k] = R[k, i*(q-1) + c], time-major so that one product per W reads it
    once); c (rank,); const = ||K_y y - b||^2 at R y = c (>= 0, the unreachable residual); t (N,) [s]."""

    Rt: np.ndarray
    RC: np.ndarray
    c: np.ndarray
    const: float
    t: np.ndarray
    exact: bool = False  # True: from a QR of the rows themselves (:meth:`from_rows`), always trusted

    @classmethod
    def build(cls, kkt, norm_index: int, value: float) -> CompressedSystem | None:
        """The compressed system, or None when it does not apply (different time grids, too many columns,
        digits lost in the projection)."""
        N, q, na = kkt.N, kkt.q, kkt.n_active
        ncols = N * (q - 1) + na
        if not shared_grid(kkt.t) or ncols > MAX_COLUMNS or ncols >= kkt.D * kkt.Nm:
            return None
        fg = feature_gram(kkt)
        if not fg.digits_lost <= MAX_DIGITS_LOST:
            return None
        free = trig.free_columns(q, norm_index)
        steps = np.arange(N)[:, None] * q
        fi = (steps + np.asarray(free)[None, :]).ravel()  # (i, c) order
        ni = steps.ravel() + norm_index
        H = np.empty((ncols, ncols))
        ny = fi.size
        _drop_weight(H[:ny, :ny].reshape(N, q - 1, N, q - 1), fg.G.reshape(N, q, N, q), norm_index)  # G[fi][:, fi]
        H[:ny, ny:] = fg.GC[fi]
        H[ny:, :ny] = fg.GC[fi].T
        H[ny:, ny:] = fg.CC
        g = -value * np.concatenate([fg.G[np.ix_(fi, ni)].sum(axis=1), fg.GC[ni].sum(axis=0)])
        RT, c, y = _factor(H, g)
        if not c.size:  # no direction carries data: nothing to compress
            return None
        Rt = RT[:ny].reshape(N, -1)  # rows i, entries (c, k): RT[i*(q-1) + c, k] = R[k, i*(q-1) + c]
        const = _residual2(kkt, y, free, norm_index, value)
        return cls(Rt, np.ascontiguousarray(RT[ny:].T), c, const, np.asarray(kkt.t[0], dtype=float).copy())

    @classmethod
    def from_rows(cls, X: np.ndarray, C: np.ndarray, b: np.ndarray, t: np.ndarray) -> CompressedSystem | None:
        """The same least squares from a thin Householder QR of the rows themselves, [X, C] = Q R: X
        (rows, N (q-1)) the projected per-step free-weight Jacobians stacked over the demos (columns in
        (i, c) order), C (rows, n_active), b (rows,), t (N,) [s] the shared stage times. Then
        ||[X T(W) z + C lam] - b||^2 = ||R [T(W) z; lam] - Q^T b||^2 + ||b - Q Q^T b||^2 exactly for every
        W (Q has orthonormal columns), and QR does not square cond(K) as the Gram does: the result is
        the full rows' least squares with min(rows, columns) rows, trusted everywhere (``exact``).
        None when there are no more rows than columns (nothing to gain)."""
        K = np.hstack([X, C]) if C.shape[1] else X
        if K.shape[0] <= K.shape[1]:
            return None
        Q, R = np.linalg.qr(K, mode="reduced")
        c = Q.T @ b
        res = b - Q @ c
        N = t.size
        ny = X.shape[1]
        RT = np.ascontiguousarray(R.T)  # (ncols, k): row j is column j of R
        return cls(RT[:ny].reshape(N, -1), np.ascontiguousarray(R[:, ny:]), c, float(res @ res), t.copy(), True)

    @property
    def rank(self) -> int:
        return self.c.size

    def system(self, W, Om: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(K_c(W), dK) at W (E,) [rad/s]: K_c(W) = [R_y T(W), R_C] (rank, p + n_active; R_y: R's
        per-step-weight columns; a transposed view), columns of z in trig's order (c*(2E+1) + r); dK
        (E, 2 (q-1), rank) the nonzero part of dK_c/dw_e (the columns of cos(w_e t), sin(w_e t): row
        j*(q-1) + c for column c*(2E+1) + 2e+1+j), for :meth:`d_system_z`. One product Omega_ext^T R_t
        with Omega_ext = [Omega, d Omega/dw] (N, 2E+1 + 2E): R_t is read once per W."""
        W = np.asarray(W, dtype=float).reshape(-1)
        E = W.size
        Om = trig.omega(W, self.t) if Om is None else Om  # (N, R); Om: Omega(W, t) when at hand
        R = Om.shape[1]
        ext = np.empty((R + 2 * E, self.t.size))
        ext[:R] = Om.T
        ext[R::2] = -self.t * Om[:, 2::2].T  # d cos(w_e t)/dw_e
        ext[R + 1 :: 2] = self.t * Om[:, 1::2].T  # d sin(w_e t)/dw_e
        out = ext @ self.Rt  # (R + 2E, (q-1) rank)
        k = self.rank
        qf = self.Rt.shape[1] // k
        KT = out[:R].reshape(R, qf, k).transpose(1, 0, 2).reshape(qf * R, k)  # K_z^T, rows c*R + r
        if self.RC.shape[1]:
            KT = np.vstack([KT, self.RC.T])
        return KT.T, out[R:].reshape(E, 2 * qf, k)

    def trusted(self, W, gram: np.ndarray | None = None) -> bool:
        """cond(K_c(W)) <= MAX_COND: the compressed normal equations are accurate at W (module docstring).
        Always True for an ``exact`` system (:meth:`from_rows`). From the eigenvalues of K_c^T K_c
        (``gram`` when at hand; squared singular values; their rounding, ~eps max, is far below the
        1/MAX_COND^2 = 1e-6 relative level tested)."""
        if self.exact:
            return True
        if gram is None:
            K = self.system(W)[0]
            gram = K.T @ K
        ev = np.linalg.eigvalsh(gram)
        return bool(ev.size and ev[0] > 0 and ev[-1] / ev[0] <= MAX_COND**2)

    @staticmethod
    def d_system_z(dK: np.ndarray, A, free) -> np.ndarray:
        """d(K_c(W) [z; lam]) / d w_e at fixed A (2E+1, q), from dK of :meth:`system`: (E, rank)."""
        E = dK.shape[0]
        coef = np.asarray(A)[1:, free].reshape(E, 1, -1)  # rows 2e+1+j, columns c: (E, 1, 2 (q-1))
        return (coef @ dK)[:, 0, :]


def _drop_weight(out: np.ndarray, G4: np.ndarray, j0: int) -> None:
    """out (N, q-1, N, q-1) = G4 (N, q, N, q) without weight j0 on axes 1 and 3 (basic slices: no gather)."""
    parts = ((slice(0, j0), slice(0, j0)), (slice(j0, None), slice(j0 + 1, None)))
    for ro, ri in parts:
        for co, ci in parts:
            out[:, ro, :, co] = G4[:, ri, :, ci]


def _residual2(kkt, y, free, norm_index: int, value: float) -> float:
    """||K_y y - b||^2 for per-step free weights and multipliers y (N (q-1) + n_active,): the residual no
    choice of z, lam can remove (const), from the D*Nm rows once (one adjoint sweep), so that it has
    relative accuracy (||b||^2 - ||c||^2 would cancel to ~eps ||b||^2)."""
    D, N, q = kkt.D, kkt.N, kkt.q
    ny = N * (q - 1)
    theta = np.empty((D, N, q))
    theta[:, :, free] = y[:ny].reshape(N, q - 1)
    theta[:, :, norm_index] = value
    r = kkt.project(kkt.cost_gradient(theta)[:, :, None])[:, :, 0].reshape(-1)
    if y.size > ny:
        r = r + kkt.constraint_matrix() @ y[ny:]
    return float(r @ r)


def _factor(H: np.ndarray, g: np.ndarray):
    """R^T (n, rank) with R^T R = H, c (rank,) with R^T c = g and y (n,) with R y = c, for H (n, n)
    symmetric positive semidefinite and g (n,) in its range (g = K^T b). R^T is returned C-ordered:
    row j of it is column j of R, so the callers' per-column layouts are row gathers.

    Directions that carry no data end the factorisation: a zero column of H (a feature no demo moves,
    e.g. the state features of step 0) is dropped exactly; then unpivoted Cholesky (LAPACK dpotrf),
    accepted when every pivot U_jj^2 >= PIVOT_RTOL * max diag(H); otherwise pivoted Cholesky
    P^T H P = U^T U (dpstrf, stopped at pivots below that level). y is zero on the dropped directions.
    """
    n = H.shape[0]
    diag = np.diag(H)
    dmax = float(np.max(diag, initial=0.0))
    if n == 0 or dmax <= 0:
        return np.zeros((n, 0)), np.zeros(0), np.zeros(n)
    tol = PIVOT_RTOL * dmax
    zero = diag <= 0
    zero[zero] = ~H[zero].any(axis=1)  # rows that are exactly zero (else dpotrf fails there: dpstrf)
    Hz = H.T.copy(order="F")  # H^T (= H up to rounding) in LAPACK's layout by a straight copy
    Hz[zero, zero] = 1.0  # decoupled unit pivots: U is the identity there and zero beside it
    U, info = lapack.dpotrf(Hz, lower=0, clean=1, overwrite_a=1)
    if info == 0 and np.all(np.diag(U)[~zero] ** 2 >= tol):
        keep = np.flatnonzero(~zero)
        c = solve_triangular(U, g, trans="T", check_finite=False)  # c = g = 0 on the zero columns
        y = solve_triangular(U, c, check_finite=False)
        RT = np.ascontiguousarray(U.T) if keep.size == n else np.take(U.T, keep, axis=1)  # C-ordered
        return RT, c[keep], y
    Uf, piv, rank, info = lapack.dpstrf(H, lower=0, tol=tol)
    if info < 0:
        raise RuntimeError(f"dpstrf failed (info={info})")
    piv = piv - 1  # LAPACK is 1-based
    UT = Uf.T[:, :rank]  # (n, rank) C-ordered view of U's first rank rows, transposed
    for j in range(min(n, rank) - 1):  # the strictly lower part of U (upper of U^T) holds H: clear it
        UT[j, j + 1 :] = 0.0
    RT = np.empty((n, rank))
    RT[piv] = UT
    L = np.ascontiguousarray(UT[:rank])  # (rank, rank) lower triangular, L L^T = (P^T H P)[:rank, :rank]
    c = solve_triangular(L, g[piv[:rank]], lower=True, check_finite=False)
    y = np.zeros(n)
    y[piv[:rank]] = solve_triangular(L, c, lower=True, trans="T", check_finite=False)
    return RT, c, y
