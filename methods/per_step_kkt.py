"""Per-step KKT IOC (Englert et al. 2017): a free weight vector theta_i (q,) for every step index i.

theta_i is shared by all demonstrations at step index i (they must share one time grid). With nu_d
projected out by the KKT structure (iocbench.core.kkt), this is the bounded least squares over
z = [theta_0; ...; theta_{N-1}] (free weights only, the normalised one fixed) and lambda >= 0:

    min  ||A z + C lambda - b||^2 + s * sum_i ||theta_{i+1} - theta_i||^2,
    s = smooth * trace(A^T A) / p   (p = number of free weights in z),

so ``smooth`` is dimensionless: the smoothing relative to the mean squared column norm of A.
``nonneg`` adds theta >= 0. Unidentifiable entries are not estimated (without smoothing): the
state weights at step 0 (their features depend on the fixed x_0 only) and the weights whose column
of A lies in the span of the active-constraint Jacobians (e.g. the weight of an input that sits on
its bound at that step in every demo, which the multiplier absorbs). They copy the nearest
identifiable step of the same weight.

The regressor A (D*Nm, N (q-1)) is dense by nature (one column per step and weight); it is built
for the free weights only by one adjoint sweep (``kkt.backprop``, own-step seeds) and projected,
without caching the all-weights M / Mp on the KKT structure. The rows are compressed by a column-pivoted
thin QR, K = [A C; smoothing] = Q R P^T, so the bounded problem is solved on R (<= N (q-1) + n_active
rows) with c = Q^T rhs: ||K x - rhs||^2 = ||R P^T x - c||^2 + (||rhs||^2 - ||c||^2) for every x (the
same minimisers). When the unconstrained least-squares solution already satisfies the bounds it is the
optimum; otherwise the exact bounded solver (:func:`iocbench.core.lstsq.bounded_lstsq`) runs on the
compressed rows.

Extension: linear interpolation between training instants, the end values held outside them.

``uncertainty_``: the regression covariance of the unsmoothed least squares at the estimate
(:func:`iocbench.core.uncertainty.kkt_regression`; smoothing and bounds not part of it): per step and
weight, the entries the data do not determine (step 0's state weights) named undetermined; with
``bootstrap`` = B > 0 the scatter over B resamples of the demonstrations instead.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import cho_solve, cholesky, qr_multiply, solve_triangular

from iocbench.core.data import step_times
from iocbench.core.identifiability import without_multipliers
from iocbench.core.kkt import backprop, feature_gram
from iocbench.core.lstsq import bounded_lstsq
from iocbench.core.threads import limit_blas
from iocbench.core.uncertainty import kkt_regression
from iocbench.core.windows import fill_unidentified
from iocbench.method import Method
from iocbench.params import Param


def identifiable(A: np.ndarray, Ap: np.ndarray, rtol: float = 1e-9) -> np.ndarray:
    """Columns of A that keep a share (> rtol of their norm) in Ap = without_multipliers(A); the
    others (a feature of the fixed x_0, or the weight of an input on its bound at that step in
    every demo, which the multiplier absorbs) are not determined by the data."""
    full, perp = np.linalg.norm(A, axis=0), np.linalg.norm(Ap, axis=0)
    return (full > 0) & (perp > rtol * full)


def rank_deficit(Ap: np.ndarray, rtol: float = 1e-10) -> int:
    """Number of columns of Ap (identifiable ones) minus its numerical rank."""
    if Ap.shape[1] == 0:
        return 0
    sv = np.linalg.svd(Ap, compute_uv=False)
    return int(Ap.shape[1] - np.sum(sv > rtol * sv[0])) if sv[0] > 0 else Ap.shape[1]


def per_step_regressor(kkt, free) -> np.ndarray:
    """A (D*Nm, N len(free)) = projected per-step Jacobians of the free weights, column i*len(free) + c
    = (I - Q Q^T) J_i[free[c], :]^T (one own-step adjoint sweep, O(D N^2 n len(free)))."""
    cx = kkt.px[:, :, free, :].transpose(0, 1, 3, 2)
    cu = kkt.pu[:, :, free, :].transpose(0, 1, 3, 2)
    M = backprop(kkt.fx, kkt.fu, cx, cu, own_step=True)  # (D, N, m, N*len(free))
    return kkt.project(M.reshape(kkt.D, kkt.Nm, -1)).reshape(kkt.D * kkt.Nm, -1)


CLEAR_RANK = 1e-7  # pivoted-QR diagonal ratio above which the columns are full rank beyond doubt


@dataclass
class Compressed:
    """K P = Q R (column-pivoted thin QR), c = Q^T rhs, const = ||rhs||^2 - ||c||^2: for every x,
    ||K x - rhs||^2 = ||R P^T x - c||^2 + const. ``full_rank``: |R_kk| > CLEAR_RANK |R_00| for all k
    (then the least-squares solution is unique and rank_deficit(K) = 0)."""

    R: np.ndarray  # (k, p), k = min(rows, p), columns in pivot order
    perm: np.ndarray  # (p,) the pivot order
    c: np.ndarray
    const: float

    @classmethod
    def of(cls, K: np.ndarray, rhs: np.ndarray) -> Compressed:
        cT, R, perm = qr_multiply(K, rhs[None, :], mode="right", pivoting=True)
        c = cT.ravel()
        return cls(R, perm, c, max(float(rhs @ rhs - c @ c), 0.0))

    @property
    def full_rank(self) -> bool:
        d = np.abs(np.diag(self.R))
        return bool(self.R.shape[0] >= self.R.shape[1] and d.size and d[-1] > CLEAR_RANK * d[0])

    def unpivoted(self) -> np.ndarray:
        """R with the columns back in K's order (R_u x = R P^T x)."""
        Ru = np.empty_like(self.R)
        Ru[:, self.perm] = self.R
        return Ru

    def solve(self, bounded: np.ndarray) -> np.ndarray:
        """min ||K x - rhs||^2 s.t. x[bounded] >= 0: the least-squares solution when it is feasible (then
        it is optimal; unique when ``full_rank``), else :func:`bounded_lstsq` on the compressed rows."""
        p = self.R.shape[1]
        x = np.zeros(p)
        if self.full_rank:
            x[self.perm] = solve_triangular(self.R[:p], self.c[:p])
        else:
            x = np.linalg.lstsq(self.unpivoted(), self.c, rcond=None)[0]
        if np.all(x[bounded] >= 0):
            return x
        return bounded_lstsq(self.unpivoted(), self.c, bounded)[0]

    def objective(self, x: np.ndarray) -> float:
        r = self.R @ x[self.perm] - self.c
        return float(r @ r + self.const)


STALL = 1e-10  # a correction below this share of |y| ends the refinement (its floor is ~eps cond(A))


def gram_lstsq(kkt, free, A: np.ndarray, b: np.ndarray, max_iter: int = 12):
    """Unconstrained per-step least squares min_y ||A y - b||^2 (no active constraints) without
    factorising A (D*Nm, N len(free)).

    The normal matrix A^T A is the KKT structure's feature Gram (``kkt.feature_gram``, D-independent,
    cached on the structure, never formed from A); its Cholesky factor R preconditions the corrected
    semi-normal equations

        y_0 = (R^T R)^{-1} A^T b,   y_{j+1} = y_j + (R^T R)^{-1} A^T (b - A y_j),

    whose residuals come from A itself, so the iteration converges to the least-squares solution of A
    (contraction ~ eps cond(A)^2 < 1) until the corrections reach their rounding floor (~eps cond(A) |y|;
    on sys1, N = 60, cond(A) ~ 8e6 and the second correction is ~3e-12 |y|). The products with A could
    be adjoint/forward sweeps instead (O(D N) each), but their rounding floor is ~3e-8 |y| there: above
    the accuracy the estimate must keep, so A is formed (one sweep) but not factorised.

    Returns (y (N len(free),), known (same, bool: columns with a nonzero Jacobian), ||b - A y||^2), or
    None when this does not apply: an ambiguous (tiny but nonzero) column, digits lost in the Gram,
    Cholesky failure or no convergence within ``max_iter`` steps; then the caller factorises A.
    Converging at all means cond(A) < ~1e8, i.e. no rank deficit.
    """
    N, q = kkt.N, kkt.q
    fg = feature_gram(kkt)
    idx = (np.arange(N)[:, None] * q + np.asarray(free)[None, :]).ravel()
    Gf = fg.G[np.ix_(idx, idx)]
    dg = np.diag(Gf)
    top = float(dg.max(initial=0.0))
    if top <= 0 or fg.digits_lost > 2 or np.any((dg > 0) & (dg < 1e-12 * top)):
        return None
    known = dg > 0
    try:
        R = cholesky(Gf[np.ix_(known, known)], lower=False, check_finite=False)
    except np.linalg.LinAlgError:
        return None
    Ak = A[:, known]
    y = cho_solve((R, False), Ak.T @ b, check_finite=False)
    for _ in range(max_iter):
        dy = cho_solve((R, False), Ak.T @ (b - Ak @ y), check_finite=False)
        y = y + dy
        if np.linalg.norm(dy) <= STALL * np.linalg.norm(y):
            res = b - Ak @ y
            out = np.zeros(idx.size)
            out[known] = y
            return out, known, float(res @ res)
    return None


class PerStepKKT(Method):
    """Free weights per step index, optionally smoothed (Englert et al. 2017)."""

    name = "per-step-kkt"
    label, color, marker = "per-step KKT", "tab:green", "^"
    parameters = {
        "smooth": Param(
            0.0,
            "float",
            low=0,
            unit="residual units^2 per (weight step)^2",
            doc="penalty on differences of consecutive per-step weights (0: independent steps)",
        ),
        "nonneg": Param(True, "bool", doc="keep every weight >= 0 (the convexity the forward problem needs)"),
        "bootstrap": Param(
            0, "int", low=0, doc="resamples of the demonstrations for the standard errors (0: regression covariance)"
        ),
    }
    extension = "linear interpolation between the training instants; the first/last values are held before/after them"

    def skip(self, problem):
        try:
            step_times(problem.train)
        except ValueError as exc:
            return True, str(exc)
        return False, ""

    def fit(self, problem) -> PerStepKKT:
        """Fit on ``problem`` with BLAS limited to one thread (:func:`iocbench.core.threads.limit_blas`)."""
        with limit_blas():
            return self._fit(problem)

    def _fit(self, problem) -> PerStepKKT:
        t_steps = step_times(problem.train)
        kkt, q, j0, v = problem.kkt, problem.system.q, problem.norm_index, problem.normalization.value
        D, N = kkt.D, kkt.N
        free = np.array([j for j in range(q) if j != j0])
        offset = np.zeros((D, N, q))
        offset[:, :, j0] = v
        _, b, C = kkt.linear_system(np.zeros((D, N, q, 0)), offset)
        # linear_system with the identity basis over (step, free weight)
        A = per_step_regressor(kkt, free)
        if C.shape[1] == 0 and float(self.params["smooth"]) == 0:
            fast = gram_lstsq(kkt, free, A, b)
            if fast is not None and (not self.params["nonneg"] or np.all(fast[0][fast[1]] >= 0)):
                return self._store(problem, t_steps, fast[0], fast[1], fast[2], 0.0, 0, 0, "gram")
        Ap = without_multipliers(A, kkt.Gp)
        known = identifiable(A, Ap)
        p = A.shape[1]
        s = float(self.params["smooth"]) * float(np.sum(A * A)) / p
        rows = [np.hstack([A, C])]
        rhs = [b]
        if s > 0 and N > 1:
            Dm = np.zeros(((N - 1) * free.size, p + C.shape[1]))
            r = np.arange((N - 1) * free.size)
            Dm[r, r] = -np.sqrt(s)
            Dm[r, r + free.size] = np.sqrt(s)
            rows.append(Dm)
            rhs.append(np.zeros(Dm.shape[0]))
        bounded = np.r_[np.full(p, bool(self.params["nonneg"])), np.ones(C.shape[1], bool)]
        use = np.r_[known | (s > 0), np.ones(C.shape[1], bool)]
        sol = np.zeros(use.size)
        comp = Compressed.of(np.vstack(rows)[:, use], np.concatenate(rhs))
        sol[use] = comp.solve(bounded[use])
        obj = comp.objective(sol[use])
        deficit = self._rank_deficit(comp, Ap, A, known) if s == 0 else None
        return self._store(problem, t_steps, sol[:p], known | (s > 0), obj, s, int(C.shape[1]), deficit, "qr")

    def _store(self, problem, t_steps, y, known, obj, s, n_active, deficit, solver) -> PerStepKKT:
        """Keep theta per step (free weights y (N (q-1),), the normalised one fixed, unknown entries
        copied from the nearest known step) and finish with the diagnostics (``solver``: "gram", the
        Gram-preconditioned least squares, or "qr", the factorised rows)."""
        q, j0, v = problem.system.q, problem.norm_index, problem.normalization.value
        free = np.array([j for j in range(q) if j != j0])
        N = problem.kkt.N
        theta = np.full((N, q), v, dtype=float)
        theta[:, free] = y.reshape(N, free.size)
        known_full = np.ones((N, q), bool)
        known_full[:, free] = known.reshape(N, free.size)
        self.t_steps_ = t_steps
        self.theta_steps_ = fill_unidentified(theta, known_full)
        basis, offset, names = self.linear_basis({}, problem.train.t[:, :-1], q, j0, v, problem.system.weight_names)
        boot = int(self.params["bootstrap"])
        self.uncertainty_ = kkt_regression(problem, self.theta, basis, names, offset, boot)
        self.diagnostics_ = dict(
            objective=obj,
            smoothing_weight=s,
            unidentified=int((~known_full).sum()),
            n_active=n_active,
            rank_deficit=deficit,
            solver=solver,
        )
        return self

    @staticmethod
    def _rank_deficit(comp: Compressed, Ap, A, known) -> int:
        """rank_deficit(Ap[:, known]); without multipliers (Ap is A) from the compressed rows (0 when the
        pivoted QR is clearly full rank, else the SVD of R, which has the singular values of A[:, known])."""
        if Ap is not A:
            return rank_deficit(Ap[:, known])
        if comp.full_rank:
            return 0
        return rank_deficit(comp.unpivoted()[:, : int(known.sum())])

    def theta(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=float).reshape(-1)
        return np.stack(
            [np.interp(t, self.t_steps_, self.theta_steps_[:, j]) for j in range(self.theta_steps_.shape[1])], axis=1
        )

    @classmethod
    def linear_basis(cls, model: dict, t, q: int, norm_index: int, value: float, weight_names):
        """The model as a linear basis at the training instants t (D, N): one free weight vector per
        step index (coefficient names ``weight@step``); for :mod:`iocbench.core.identifiability`."""
        D, N = np.asarray(t).shape
        free = [j for j in range(q) if j != norm_index]
        basis = np.zeros((D, N, q, N * len(free)))
        for k in range(N):
            basis[:, k, free, k * len(free) + np.arange(len(free))] = 1.0
        offset = np.zeros((D, N, q))
        offset[:, :, norm_index] = value
        return basis, offset, [f"{weight_names[j]}@{k}" for k in range(N) for j in free]

    def get_state(self) -> dict:
        return {"t_steps": self.t_steps_.tolist(), "theta_steps": self.theta_steps_.tolist()}

    def set_state(self, state: dict) -> None:
        self.t_steps_ = np.asarray(state["t_steps"], dtype=float)
        self.theta_steps_ = np.asarray(state["theta_steps"], dtype=float)
