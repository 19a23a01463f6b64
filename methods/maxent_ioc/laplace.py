"""The Laplace-approximated likelihood of maximum-entropy IOC (Levine and Koltun, "Continuous inverse
optimal control with locally optimal examples", ICML 2012), for a weight model linear in its
coefficients: Theta_d(t_i) = basis_d[i] z + offset_d[i] (z (P,)).

Model. A demonstration's inputs U = [u_0; ...; u_{N-1}] (N m) are drawn from P(U) ~ exp(-beta J(U)),
J(U) = sum_i Theta(t_i) . phi(x_i, u_i), x_{i+1} = f(x_i, u_i), on the set of input sequences that
join the demonstration's recorded endpoints (x_0 given, x_N = recorded x_N) and keep its active input
bounds. A second-order expansion of J around the recorded U on that set (the paper's eq. for the
approximate log-likelihood, with the reward r = -beta J) gives per demonstration

    log P(U_d) ~ -beta/2 g_d^T H_d^{-1} g_d + 1/2 log|H_d| + k_d/2 log beta - k_d/2 log 2 pi,

g_d = Z_d^T dJ/dU (k_d,) the reduced gradient and H_d = Z_d^T (d^2 L / dU^2) Z_d (k_d, k_d) the reduced
Hessian of the Lagrangian L = J + nu^T x_N(U) (Z_d (N m, k_d) an orthonormal basis of the inputs'
directions that keep x_N and the active bounds, k_d = N m - n - a_d; the n directions of x_N are the
KKT structure's, as every residual method removes them). This is the paper's
1/2 g^T H^{-1} g + 1/2 log|-H| - (k/2) log 2 pi for its reward -beta J.

How g and H are obtained. As the suite's KKT structure does (``iocbench.core.kkt``): every derivative is
chained from local derivatives at the *recorded* states and inputs (exact for clean data; with noisy
records nothing is re-simulated from noisy inputs). The gradient is the adjoint sweep of
``KKTStructure.gradients``; for the Hessian, the state sensitivities dx_i/dU Z_d come from a forward
sweep of the linearised dynamics, the stage Hessians d^2/d(x_i, u_i)^2 of Theta_i . phi + mu_{i+1} . f
from one CasADi function (symbolic Hessian, mapped over all D N points), with the costates mu of the
adjoint sweep seeded with the least-squares terminal multiplier nu (and the active bounds' multipliers)
that make the gradient of L smallest. H_d = sum_i T_i^T W_i T_i with T_i = [dx_i/dU; du_i/dU] Z_d.
Everything is linear in Theta, hence in z: g_d(z) = g_d0 + G_d z and H_d(z) = H_d0 + sum_p z_p H_dp
are built once per fit (P + 1 directions) and the likelihood is evaluated from them. The curvature of
the constraints is neglected (exact for the input boxes of the shipped systems, which are linear).

Temperature. beta is not separately identifiable from a normalised Theta: it is the scale the
normalisation removed (w = beta Theta are the paper's unnormalised weights), so it is profiled out,
beta* = K / Q with K = sum_d k_d, Q = sum_d g_d^T H_d^{-1} g_d, leaving the negative log-likelihood

    NLL(z) = K/2 log Q(z) - 1/2 sum_d log|H_d(z)| + const.

Its minimiser is that of Psi(z) = Q(z) exp(-sum_d log|H_d(z)| / K) (a monotone transform, smooth
where Q -> 0: on clean data Psi = 0 exactly at the true weights, where the unprofiled likelihood is
unbounded in beta). ``psi`` and ``nll`` return the value and gradient; pure functions.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from scipy.linalg import cho_factor, cho_solve, qr, solve_triangular

from iocbench.core.discretize import discrete_function, symbols

_HESS: dict[tuple[Any, float], ca.Function] = {}


def stage_hessian(system, Ts: float) -> ca.Function:
    """(x, u, c (q,), mu (n,)) -> d^2 [c . phi(x, u) + mu . f(x, u)] / d(x, u)^2 ((n+m), (n+m)),
    cached per (system, Ts). Linear in (c, mu)."""
    key = (system.key(), float(Ts))
    if key not in _HESS:
        x, u = symbols(system)
        c, mu = ca.SX.sym("c", system.q), ca.SX.sym("mu", system.n)
        z = ca.vertcat(x, u)
        lag = ca.dot(c, system.features(x, u)) + ca.dot(mu, discrete_function(system, Ts)(x, u))
        H, _ = ca.hessian(lag, z)
        _HESS[key] = ca.Function("stage_hessian", [x, u, c, mu], [ca.densify(H)])
    return _HESS[key]


def costates(fx: np.ndarray, cx: np.ndarray, mu_N: np.ndarray) -> np.ndarray:
    """Adjoint sweep mu_i = cx_i + fx_i^T mu_{i+1}, mu_N given: fx (N, n, n), cx (N, n, p), mu_N (n, p)
    -> mu (N + 1, n, p) (mu[i + 1] multiplies the dynamics of step i)."""
    N = fx.shape[0]
    mu = np.empty((N + 1, *mu_N.shape))
    mu[N] = mu_N
    for i in range(N - 1, -1, -1):
        mu[i] = cx[i] + fx[i].T @ mu[i + 1]
    return mu


@dataclass
class LaplaceTerms:
    """g_d(z) = g0[d] + G[d] z, H_d(z) = H0[d] + sum_p z_p H[d][p]; k[d] = dimension of demo d's set."""

    g0: list[np.ndarray]  # (k_d,)
    G: list[np.ndarray]  # (k_d, P)
    H0: list[np.ndarray]  # (k_d, k_d)
    H: list[np.ndarray]  # (P, k_d, k_d)
    ref: float  # sum_d (Z^T U_d)^T H_d (Z^T U_d) at the estimate's scale: the cost of the inputs (noise floor)

    @property
    def K(self) -> int:
        return int(sum(g.size for g in self.g0))

    @property
    def P(self) -> int:
        return int(self.G[0].shape[1])


def reduced_basis(Qd: np.ndarray, Ga: np.ndarray) -> np.ndarray:
    """Z (Nm, k): an orthonormal basis of the complement of range([Qd, Ga]), Qd (Nm, n) the KKT
    structure's orthonormal basis of range(J_N^T) (n directions, as every residual method removes; on a
    state manifold J_N loses rank and Qd's extra direction is removed too), Ga (Nm, a) the active bounds'
    Jacobians; the rank of [Qd, Ga] from a column-pivoted QR (relative tolerance 1e-10)."""
    C = np.hstack([Qd, Ga])
    Qf, R, _ = qr(C, mode="full", pivoting=True)
    d = np.abs(np.diag(R)) if R.size else np.zeros(0)
    rank = int(np.sum(d > 1e-10 * max(float(d.max(initial=0.0)), 1e-300)))
    return Qf[:, rank:]


def laplace_terms(problem, basis: np.ndarray, offset: np.ndarray) -> LaplaceTerms:
    """The g and H of every demonstration for Theta_d = basis_d z + offset_d (basis (D, N, q, P),
    offset (D, N, q)), in the demonstrations' recorded states and inputs (module docstring)."""
    kkt, system, demos = problem.kkt, problem.system, problem.train
    D, N, n, m = kkt.fu.shape
    P = basis.shape[3]
    dirs = np.concatenate([offset[..., None], basis], axis=3)  # (D, N, q, P + 1)
    grads = kkt.gradients(dirs)  # (D, Nm, P + 1): dJ/dU per direction
    # costates per demo and direction, seeded with the least-squares multipliers of x_N and the bounds
    mu = np.empty((D, N, n, P + 1))
    for d in range(D):
        C = np.hstack([kkt.JN[d].T, kkt.Ga[d]])
        mult = np.linalg.lstsq(C, -grads[d], rcond=None)[0]  # (n + a, P + 1)
        cx = kkt.px[d].transpose(0, 2, 1) @ dirs[d]  # (N, n, P + 1)
        mu[d] = costates(kkt.fx[d], cx, mult[:n])[1:]  # mu_{i+1} for step i
    hess = stage_hessian(system, demos.Ts).map(D * N)
    xs = demos.x[:, :N].reshape(D * N, n).T
    us = demos.u.reshape(D * N, m).T
    r = n + m
    W = np.empty((P + 1, D, N, r, r))
    for p in range(P + 1):
        out = hess(xs, us, dirs[:, :, :, p].reshape(D * N, -1).T, mu[..., p].reshape(D * N, n).T)
        W[p] = np.asarray(out).reshape(r, D, N, r).transpose(1, 2, 0, 3)
    g0, G, H0, H = [], [], [], []
    ref = 0.0
    for d in range(D):
        Z = reduced_basis(kkt.Q[d], kkt.Ga[d])
        k = Z.shape[1]
        Zs = Z.reshape(N, m, k)
        # T_i = [dx_i/dU Z; du_i/dU Z]  (N, n + m, k) by a forward sweep of the linearised dynamics
        T = np.empty((N, r, k))
        s = np.zeros((n, k))
        for i in range(N):
            T[i, :n], T[i, n:] = s, Zs[i]
            s = kkt.fx[d, i] @ s + kkt.fu[d, i] @ Zs[i]
        Tf = T.reshape(N * r, k)
        WT = (W[:, d] @ T).reshape(P + 1, N * r, k)
        Hd = Tf.T @ WT
        Hd = 0.5 * (Hd + Hd.transpose(0, 2, 1))
        gd = Z.T @ grads[d]
        g0.append(gd[:, 0])
        G.append(gd[:, 1:])
        H0.append(Hd[0])
        H.append(Hd[1:])
        zu = Z.T @ demos.u[d].reshape(-1)
        ref += float(zu @ (Hd[0] @ zu))
    return LaplaceTerms(g0, G, H0, H, abs(ref))


def _factor(t: LaplaceTerms, d: int, z: np.ndarray):
    """(g, Cholesky of H, H^{-1} g, log|H|) of demo d at z, or None when H is not positive definite."""
    k = t.g0[d].size
    Hd = t.H0[d] + (z @ t.H[d].reshape(z.size, k * k)).reshape(k, k)
    try:
        c = cho_factor(Hd, lower=True, check_finite=False)
    except np.linalg.LinAlgError:
        return None
    g = t.g0[d] + t.G[d] @ z
    return g, c, cho_solve(c, g, check_finite=False), 2.0 * float(np.sum(np.log(np.diag(c[0]))))


def terms_at(t: LaplaceTerms, z: np.ndarray, grad: bool = True):
    """(Q, sum log|H|, dQ/dz, d sum log|H| / dz) at z; None when some H_d is not positive definite."""
    z = np.asarray(z, float)
    Q, L = 0.0, 0.0
    dQ, dL = np.zeros(z.size), np.zeros(z.size)
    for d in range(len(t.g0)):
        f = _factor(t, d, z)
        if f is None:
            return None
        g, c, y, logdet = f
        Q += float(g @ y)
        L += logdet
        if grad:
            # dQ/dz_p = 2 y^T G_p - y^T H_p y;  d log|H| / dz_p = tr(H^{-1} H_p)
            k = g.size
            dQ += 2.0 * (t.G[d].T @ y) - (t.H[d].reshape(z.size * k, k) @ y).reshape(z.size, k) @ y
            Hinv = cho_solve(c, np.eye(k), check_finite=False)
            dL += t.H[d].reshape(z.size, k * k) @ Hinv.ravel()  # tr(H^{-1} H_p), H_p symmetric
    return Q, L, dQ, dL


def psi(t: LaplaceTerms, z: np.ndarray) -> tuple[float, np.ndarray]:
    """Psi(z) = Q exp(-sum log|H| / K) and its gradient (inf and zeros where some H_d is not > 0)."""
    out = terms_at(t, z)
    if out is None:
        return np.inf, np.zeros(np.size(z))
    Q, L, dQ, dL = out
    e = np.exp(-L / t.K)
    return Q * e, e * (dQ - Q * dL / t.K)


def nll(t: LaplaceTerms, z: np.ndarray, grad: bool = True) -> tuple[float, np.ndarray]:
    """The profiled negative log-likelihood K/2 log Q - 1/2 sum log|H| + K/2 (1 + log(2 pi / K))
    and its gradient (inf where some H_d is not positive definite)."""
    out = terms_at(t, z, grad)
    if out is None:
        return np.inf, np.zeros(np.size(z))
    Q, L, dQ, dL = out
    K = t.K
    val = 0.5 * K * np.log(Q) - 0.5 * L + 0.5 * K * (1.0 + np.log(2.0 * np.pi / K))
    return float(val), 0.5 * K * dQ / Q - 0.5 * dL


def whitened_rows(t: LaplaceTerms, z: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """(A (K, P), b (K,)) with sum_d g_d(z')^T H_d(z)^{-1} g_d(z') = ||A z' - b||^2 for every z': the
    reduced gradients whitened by the Hessians frozen at z (L_d^{-1} [G_d, g0_d], H_d(z) = L_d L_d^T).
    Its least-squares solution is one reweighting step towards Q = 0 (the start and the preconditioner
    of the likelihood's minimisation); None when some H_d(z) is not positive definite."""
    A, b = [], []
    for d in range(len(t.g0)):
        f = _factor(t, d, np.asarray(z, float))
        if f is None:
            return None
        L = f[1][0]
        W = solve_triangular(L, np.hstack([t.G[d], t.g0[d][:, None]]), lower=True, check_finite=False)
        A.append(W[:, :-1])
        b.append(-W[:, -1])
    return np.vstack(A), np.concatenate(b)
