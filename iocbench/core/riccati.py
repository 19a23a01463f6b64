"""Stage-wise equality-constrained LQ problems with a fixed end, solved by one Riccati sweep.

The problem (``c`` right-hand sides at once; z_k = (x_k, u_k), x_k (n,), u_k (m,)):

    min_{x, u}  sum_{k=0}^{N-1} 1/2 z_k^T H_k z_k + r_k^T z_k
    s.t.        x_{k+1} = A_k x_k + B_k u_k + e_k   (k = 0..N-1),   x_0 = D0,   x_N = DN.

Linearising the KKT conditions of a discrete optimal-control problem at its solution gives this
problem (the auxiliary control system of Jin, Wang, Yang, Mou, "Pontryagin Differentiable
Programming: an End-to-End Learning and Control Framework", NeurIPS 2020, here with a fixed end):
its solutions are the derivatives of the optimal trajectory (one column per parameter), and with one
right-hand side and the residuals as r_k, e_k it is a Newton step on the KKT system.

Backward pass (the value function V_k(x) = 1/2 x^T P_k x + x^T (p_k + S_k nu) + terms without x,
with the terminal multiplier nu carried through the affine term S_k nu, and the terminal state as
x_N = S_k^T x_k - W_k nu + w_k under the optimal inputs from stage k on):

    P_N = 0, p_N = 0, S_N = I, W_N = 0, w_N = 0;   for k = N-1, ..., 0 (P, p, S, W, w at k+1):
    Q_uu = H_uu + B^T P B   (Cholesky; must be positive definite),   Q_ux = H_ux + B^T P A,
    Q_xx = H_xx + A^T P A,   h = P e + p,   q_u = r_u + B^T h,   q_x = r_x + A^T h,
    K = -Q_uu^{-1} Q_ux,   k = -Q_uu^{-1} q_u,   K_nu = -Q_uu^{-1} B^T S,
    P_k = Q_xx + Q_ux^T K,   p_k = q_x + Q_ux^T k,   S_k = (A + B K)^T S,
    W_k = W - (B^T S)^T K_nu,   w_k = w + S^T (B k + e).

Terminal multiplier: W_0 nu = S_0^T D0 + w_0 - DN (W_0 symmetric positive semidefinite, n x n).
Forward pass: x_0 = D0, u_k = K x_k + k + K_nu nu, x_{k+1} = A x_k + B u_k + e_k; costates
lambda_k = P_k x_k + p_k + S_k nu (lambda_N = nu).

Implementation: S_k is the p_k of n extra columns (r = 0, e = 0, p_N = I, i.e. nu = e_j), so one
recursion over c + n columns gives p_k and S_k; the forward pass of those columns from x_0 = 0 ends
at x_N = -W_0 nu, and that of the c columns from D0 at S_0^T D0 + w_0. Every column's trajectory
and costates are then (its part) + (nu part) nu. One LAPACK dposv (Cholesky and solve) per stage.

Multipliers (sign convention): with L = cost + sum_k lambda_{k+1}^T (A_k x_k + B_k u_k + e_k - x_{k+1})
+ nu^T (x_N - DN) + mu^T (D0 - x_0), stationarity reads H_k z_k + r_k + [A_k, B_k]^T lambda_{k+1} -
[lambda_k; 0] = 0, lambda_N = nu, and mu = lambda_0.

Singular terminal map: when some direction v of x_N cannot be reached by the inputs (W_0 v = 0; e.g.
a unit-quaternion state, whose linearised dynamics keep x_N orthogonal to the quaternion), nu comes
from the truncated pseudo-inverse of W_0 (eigenvalues <= rcond * the largest are dropped). x_0 = D0
and the dynamics then hold exactly, x_N is the reachable terminal state closest to DN (Euclidean),
the trajectory is the cheapest one ending there and nu is the minimum-norm multiplier. When DN is
reachable (always, if W_0 is invertible) this is the unique solution of the problem.

Cost O(N (n^3 + n^2 c)) (m <= n). Failure: :class:`RiccatiError` when some Q_uu is not positive
definite (the recursion's sufficient second-order condition fails), so a caller can fall back to a
general KKT solve.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.linalg import lapack

#: default relative threshold on the eigenvalues of the terminal map W_0 (see the module docstring)
RCOND = 1e-10


class RiccatiError(np.linalg.LinAlgError):
    """A stage's input Hessian Q_uu = H_uu + B^T P B is not positive definite (Cholesky failed), or the
    sweep's numbers are not finite (non-finite data)."""


@dataclass
class LQSolution:
    """dx (N+1, n, c), du (N, m, c); lam (N+1, n, c) costates (lam[N] = nu, lam[0] the multiplier of
    x_0 = D0); rank of the terminal map W_0 (< n: the end was met in the least-squares sense)."""

    dx: np.ndarray
    du: np.ndarray
    lam: np.ndarray
    rank: int


def solve_lq(
    A: ArrayLike,
    B: ArrayLike,
    H: ArrayLike,
    r: ArrayLike,
    D0: ArrayLike,
    DN: ArrayLike,
    e: ArrayLike | None = None,
    rcond: float = RCOND,
) -> LQSolution:
    """Solve the fixed-end LQ problem of the module docstring for c right-hand sides.

    A (N, n, n), B (N, n, m), H (N, n+m, n+m) symmetric, r (N, n+m, c), D0 (n, c), DN (n, c), e
    (N, n, c) or None (zero). Raises :class:`RiccatiError` naming the stage whose Q_uu is not positive
    definite (or saying the sweep is not finite), ValueError on inconsistent shapes.
    """
    a, b, h, rr, d0, dn = (np.asarray(v, dtype=float)[None] for v in (A, B, H, r, D0, DN))
    batch = _solve(a, b, h, rr, d0, dn, None if e is None else np.asarray(e, dtype=float)[None], rcond)
    if batch.failure[0] is not None:
        raise RiccatiError(batch.failure[0])
    return batch.solution(0)


def solve_lq_many(
    A: ArrayLike,
    B: ArrayLike,
    H: ArrayLike,
    r: ArrayLike,
    D0: ArrayLike,
    DN: ArrayLike,
    e: ArrayLike | None = None,
    rcond: float = RCOND,
) -> list[LQSolution | None]:
    """D independent problems in one sweep (every argument of :func:`solve_lq` with a leading axis D):
    the solutions, None where a stage's Q_uu is not positive definite (or the numbers are not finite).
    The per-stage work is batched: sys2-sized problems (N = 30, n = 4, m = 2), D = 5, took 2.4 ms
    against 3.8 ms one by one (the Python loop over the stages dominates)."""
    a, b, h, rr, d0, dn = (np.asarray(v, dtype=float) for v in (A, B, H, r, D0, DN))
    batch = _solve(a, b, h, rr, d0, dn, None if e is None else np.asarray(e, dtype=float), rcond)
    return [batch.solution(d) if f is None else None for d, f in enumerate(batch.failure)]


@dataclass
class _Batch:
    dx: np.ndarray  # (D, N+1, n, c)
    du: np.ndarray
    lam: np.ndarray
    rank: np.ndarray  # (D,)
    failure: list  # per problem None, or why its sweep failed

    def solution(self, d: int) -> LQSolution:
        return LQSolution(self.dx[d], self.du[d], self.lam[d], int(self.rank[d]))


def _solve(
    A: np.ndarray,
    B: np.ndarray,
    H: np.ndarray,
    r: np.ndarray,
    D0: np.ndarray,
    DN: np.ndarray,
    e: np.ndarray | None,
    rcond: float,
) -> _Batch:
    """The batched sweep behind :func:`solve_lq` and :func:`solve_lq_many` (arguments with a leading D)."""
    if B.ndim != 4:
        raise ValueError(f"B has shape {B.shape[1:]}, expected (N, n, m)")
    D, N, n, m = B.shape
    c = r.shape[-1] if r.ndim == 4 else -1
    e = np.zeros((D, N, n, max(c, 0))) if e is None else e
    shapes: dict[str, tuple[np.ndarray, tuple[int, ...]]] = {
        "A": (A, (N, n, n)),
        "H": (H, (N, n + m, n + m)),
        "r": (r, (N, n + m, c)),
    }
    shapes |= {"D0": (D0, (n, c)), "DN": (DN, (n, c)), "e": (e, (N, n, c))}
    for name, (a, shape) in shapes.items():
        if a.shape != (D, *shape):
            raise ValueError(f"{name} has shape {a.shape[1:]}, expected {shape} (N={N}, n={n}, m={m}, c={c})")
    # the terminal multiplier as n extra columns (V_N(x) = nu^T x, nu = e_j): zero r, e and D0; by linearity
    # the solution is (column part) + (nu part) nu, and x_N of the nu part is -W_0
    nz, cc = n + m, c + n
    # (assigned into zeros: np.concatenate of these pieces took 10x longer on sys2-sized problems)
    Ra = np.zeros((D, N, nz, nz + cc))  # [H_k | r_k | 0]
    Ra[..., :nz], Ra[..., nz : nz + c] = H, r
    F = np.zeros((D, N, n, nz + cc))  # P F_k + [0 | p] = [P A, P B | P e + p]
    F[..., :n], F[..., n:nz], F[..., nz : nz + c] = A, B, e
    Ft = F[..., :nz].swapaxes(-1, -2)  # [A B]^T (D, N, nz, n)
    P = np.zeros((D, n, n))
    p = np.zeros((D, n, cc))  # [p_N | S_N]
    p[:, :, c:] = np.eye(n)
    Xs, sols = np.zeros((D, N + 1, n, nz + cc)), np.empty((D, N, m, nz + cc))  # [P_k | 0 | p_k, S_k], Q_uu^-1 Q_u.
    Xs[:, N, :, nz:] = p
    failed = np.full(D, -1)
    sol = np.empty((D, m, nz + cc))
    for k in range(N - 1, -1, -1):
        Y = P @ F[:, k]
        Y[..., nz:] += p
        Qa = Ft[:, k] @ Y
        Qa += Ra[:, k]  # [Q_xx Q_xu | q_x, A^T S; Q_ux Q_uu | q_u, B^T S]
        for d in range(D):  # Q_uu^{-1} [Q_ux | Q_uu | q_u, B^T S] (Cholesky: dposv reads one triangle)
            sol[d], info = lapack.dposv(Qa[d, n:, n:nz], Qa[d, n:], lower=1)[1:]
            if info != 0:
                failed[d] = k if failed[d] < 0 else failed[d]
                sol[d] = 0.0  # carry on with zero gains; this problem's answer is discarded
        X = Qa[:, :n] - Qa[:, :n, n:nz] @ sol
        P, p = X[..., :n], X[..., nz:]  # P_k symmetric up to rounding; X[..., n:nz] = 0
        Xs[:, k], sols[:, k] = X, sol
    # forward pass of every column: u_k = -(Kq_k x_k + kq_k), Kq = Q_uu^{-1} Q_ux, kq = Q_uu^{-1} [q_u, B^T S]
    Kq, kq = sols[..., :n], sols[..., nz:]
    Acl = A - B @ Kq
    ecl = -(B @ kq)
    ecl[..., :c] += e
    xs = np.empty((D, N + 1, n, cc))
    x = np.zeros((D, n, cc))
    x[..., :c] = D0
    for k in range(N):
        xs[:, k] = x
        x = Acl[:, k] @ x + ecl[:, k]
    xs[:, N] = x
    us = -(Kq @ xs[:, :N] + kq)
    lams = Xs[..., :n] @ xs + Xs[..., nz:]
    # x_N = x_N(columns) - W_0 nu = DN
    W0, b = -x[..., c:], x[..., :c] - DN
    W0 = 0.5 * (W0 + W0.swapaxes(-1, -2))
    failure = [
        f"stage {k}: Q_uu = H_uu + B^T P B is not positive definite"
        if k >= 0
        else (None if np.all(np.isfinite(W0[d])) and np.all(np.isfinite(b[d])) else "the sweep is not finite")
        for d, k in enumerate(failed)
    ]
    bad = np.array([f is not None for f in failure])
    W0[bad], b[bad] = np.eye(n), 0.0  # a failed sweep's numbers may be inf or nan (eigh would raise)
    nu, rank = _terminal_multiplier(W0, b, rcond)
    combine = lambda a: a[..., :c] + a[..., c:] @ nu[:, None]  # noqa: E731
    return _Batch(combine(xs), combine(us), combine(lams), rank, failure)


def _terminal_multiplier(W: np.ndarray, b: np.ndarray, rcond: float) -> tuple[np.ndarray, np.ndarray]:
    """nu = pinv(W) b for a stack W (D, n, n) symmetric positive semidefinite, b (D, n, c): eigenvalues
    <= rcond * the largest dropped; and the ranks (D,)."""
    vals, vecs = np.linalg.eigh(W)
    keep = vals > rcond * np.maximum(vals[:, -1:], 0.0)
    inv = np.where(keep, 1.0 / np.where(keep, vals, 1.0), 0.0)
    return vecs @ (inv[..., None] * (vecs.swapaxes(-1, -2) @ b)), keep.sum(axis=1)
