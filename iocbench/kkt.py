"""The shared KKT structure (DESIGN.md, paper eq. timedependentlagrangian).

At a demonstration (X*, U*) the gradient of the Lagrangian w.r.t. U = [u_0; ...; u_{N-1}] (N m) is

    r_d = sum_i J_i^T Theta_i^T + J_N^T nu_d + sum_i G_i^T lambda_{d,i},

J_i = d phi(x_i, u_i)/dU (q, Nm), J_N = d x_N/dU (n, Nm), G_i = d g(x_i, u_i)/dU (P, Nm).
It is linear in Theta, nu and lambda. The Jacobians are chained from local derivatives evaluated at
the *recorded* states and inputs (for exact data this equals differentiating the shooting map
F_i(U, x0); for noisy data it avoids re-simulating from noisy inputs), with one CasADi Function per
(system, Ts) mapped over all D*N points in a single batched call.

The terminal multiplier nu_d is eliminated exactly by projecting onto the orthogonal complement of
range(J_N^T) (orthonormal basis Q_d): the least-squares nu never has to be formed, which avoids the
1e8 scaling of nu on unstable systems.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.optimize import nnls

from iocbench.discretize import discrete_function, symbols

_LOCAL: dict = {}


def local_derivatives(system, Ts: float) -> ca.Function:
    """(x, u) -> (f_x, f_u, phi_x, phi_u, g, g_x, g_u), cached per (system, Ts)."""
    key = (system.key(), float(Ts))
    if key not in _LOCAL:
        x, u = symbols(system)
        f = discrete_function(system, Ts)(x, u)
        phi = system.features(x, u)
        if phi.shape != (system.q, 1):
            raise ValueError(f"system {system.name!r}: features have shape {phi.shape}, "
                             f"expected ({system.q}, 1) for weights {list(system.weight_names)}")
        g = system.constraints(x, u)
        outs = [ca.jacobian(f, x), ca.jacobian(f, u), ca.jacobian(phi, x), ca.jacobian(phi, u),
                g, ca.jacobian(g, x), ca.jacobian(g, u)]
        _LOCAL[key] = ca.Function("local", [x, u], [ca.densify(o) for o in outs])
    return _LOCAL[key]


@dataclass(eq=False)
class KKTStructure:
    """Linear KKT structure of D demonstrations of N steps.

    t (D, N) stage times [s]; M (D, Nm, N, q) with M[d, :, i, j] = (J_i[j, :])^T;
    JN (D, n, Nm); Q (D, Nm, n) orthonormal basis of range(J_N^T); Mp = (I - Q Q^T) M;
    g (D, N, P) constraint values at the data; G (D, N, P, Nm); active (D, N, P) bool;
    Gp list of D arrays (Nm, a_d): projected Jacobians of the active constraints.
    """
    t: np.ndarray
    M: np.ndarray
    JN: np.ndarray
    Q: np.ndarray
    Mp: np.ndarray
    g: np.ndarray
    G: np.ndarray
    active: np.ndarray
    Gp: list

    @property
    def D(self) -> int:
        return self.M.shape[0]

    @property
    def N(self) -> int:
        return self.M.shape[2]

    @property
    def q(self) -> int:
        return self.M.shape[3]

    @property
    def n_active(self) -> int:
        return int(self.active.sum())

    def project(self, V: np.ndarray) -> np.ndarray:
        """(I - Q_d Q_d^T) V_d for V of shape (D, Nm, ...)."""
        flat = V.reshape(V.shape[0], V.shape[1], -1)
        return (flat - self.Q @ (self.Q.transpose(0, 2, 1) @ flat)).reshape(V.shape)

    def cost_gradient(self, theta: np.ndarray) -> np.ndarray:
        """sum_i J_i^T Theta_i^T per demo: theta (D, N, q) -> (D, Nm)."""
        return np.einsum("dkij,dij->dk", self.M, theta)

    def linear_system(self, basis: np.ndarray, offset: np.ndarray | None = None):
        """Stack the projected residual for Theta_d = basis_d @ z + offset_d.

        basis (D, N, q, p), offset (D, N, q) -> A (D*Nm, p), b (D*Nm,), C (D*Nm, n_active) with
        projected residual r = A z + C lambda - b (lambda >= 0 the active-constraint multipliers).
        """
        D, Nm = self.D, self.M.shape[1]
        A = np.einsum("dkij,dijp->dkp", self.Mp, basis).reshape(D * Nm, -1)
        b = np.zeros(D * Nm) if offset is None else -np.einsum("dkij,dij->dk", self.Mp, offset).ravel()
        C = np.zeros((D * Nm, self.n_active))
        col = 0
        for d, Gd in enumerate(self.Gp):
            C[d * Nm:(d + 1) * Nm, col:col + Gd.shape[1]] = Gd
            col += Gd.shape[1]
        return A, b, C

    def constant_system(self, norm_index: int, value: float):
        """:meth:`linear_system` for Theta constant in t with weight ``norm_index`` fixed to ``value``.

        z is the other q - 1 weights in order: returns A (D*Nm, q-1), b (D*Nm,), C (D*Nm, n_active).
        Shared by every constant-weight fit (spIOC, the sliding window's per-window fits).
        """
        D, N, q = self.D, self.N, self.M.shape[3]
        free = [j for j in range(q) if j != norm_index]
        basis = np.zeros((D, N, q, q - 1))
        basis[:, :, free, np.arange(q - 1)] = 1.0
        offset = np.zeros((D, N, q))
        offset[:, :, norm_index] = value
        return self.linear_system(basis, offset)

    def residual(self, theta: np.ndarray) -> dict:
        """KKT residual at Theta (D, N, q) with least-squares nu and NNLS lambda on active constraints.

        Returns {"residual": (D,) ||r_d||, "gradient": (D,) ||sum_i J_i^T Theta_i^T||,
        "relative": (D,) their ratio}.
        """
        grad = self.cost_gradient(theta)
        rp = self.project(grad[:, :, None])[:, :, 0]
        res = np.empty(self.D)
        for d in range(self.D):
            if self.Gp[d].shape[1]:
                _, res[d] = nnls(self.Gp[d], -rp[d])
            else:
                res[d] = np.linalg.norm(rp[d])
        gnorm = np.linalg.norm(grad, axis=1)
        return {"residual": res, "gradient": gnorm, "relative": res / np.maximum(gnorm, 1e-300)}


def build_kkt(system, demos, active_tol: float = 1e-6) -> KKTStructure:
    """KKT structure of ``demos`` for ``system`` (one batched CasADi call for all D*N points).

    active_tol: a constraint with g >= -active_tol at the data is active (gets lambda >= 0);
    inactive constraints have lambda = 0 (complementarity at known data).
    """
    D, N, n, m, q = demos.D, demos.N, system.n, system.m, system.q
    if (demos.n, demos.m) != (n, m):
        raise ValueError(f"demonstrations have n={demos.n}, m={demos.m}; system {system.name!r} has n={n}, m={m}")
    fn = local_derivatives(system, demos.Ts).map(D * N)
    xs = demos.x[:, :N].reshape(D * N, n).T
    us = demos.u.reshape(D * N, m).T
    fx, fu, px, pu, g, gx, gu = (np.asarray(o) for o in fn(xs, us))
    P = g.shape[0]

    def blocks(a, rows, cols):   # (rows, D*N*cols) -> (D, N, rows, cols)
        return a.reshape(rows, D, N, cols).transpose(1, 2, 0, 3)

    fx, fu, px, pu = blocks(fx, n, n), blocks(fu, n, m), blocks(px, q, n), blocks(pu, q, m)
    gx, gu = blocks(gx, P, n), blocks(gu, P, m)
    g = g.reshape(P, D, N).transpose(1, 2, 0)
    Nm = N * m
    S = np.zeros((D, n, Nm))                       # d x_i / dU
    M = np.empty((D, Nm, N, q))
    G = np.empty((D, N, P, Nm))
    for i in range(N):
        Ji = px[:, i] @ S                            # (D, q, Nm)
        Ji[:, :, i * m:(i + 1) * m] += pu[:, i]
        M[:, :, i, :] = Ji.transpose(0, 2, 1)
        if P:
            Gi = gx[:, i] @ S
            Gi[:, :, i * m:(i + 1) * m] += gu[:, i]
            G[:, i] = Gi
        S = fx[:, i] @ S
        S[:, :, i * m:(i + 1) * m] += fu[:, i]
    JN = S
    Q = np.empty((D, Nm, n))
    for d in range(D):
        Q[d] = np.linalg.qr(JN[d].T)[0]
    kkt = KKTStructure(demos.t[:, :N].copy(), M, JN, Q, None, g, G, g >= -active_tol, [])
    kkt.Mp = kkt.project(M)
    Gact = [G[d][kkt.active[d]].T for d in range(D)]          # (Nm, a_d)
    kkt.Gp = [Ga - Q[d] @ (Q[d].T @ Ga) for d, Ga in enumerate(Gact)]   # per-demo projection
    return kkt
