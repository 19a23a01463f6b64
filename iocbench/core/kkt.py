"""The shared KKT structure (paper eq. (8)).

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
from functools import cached_property
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np
from scipy.optimize import nnls

from iocbench.core.data import Demonstrations
from iocbench.core.discretize import discrete_function, symbols

if TYPE_CHECKING:
    from iocbench.system import System

_LOCAL: dict[tuple[Any, float], ca.Function] = {}


def local_derivatives(system: System, Ts: float) -> ca.Function:
    """(x, u) -> (f_x, f_u, phi_x, phi_u, g, g_x, g_u), cached per (system, Ts)."""
    key = (system.key(), float(Ts))
    if key not in _LOCAL:
        x, u = symbols(system)
        f = discrete_function(system, Ts)(x, u)
        phi = system.features(x, u)
        if phi.shape != (system.q, 1):
            raise ValueError(
                f"system {system.name!r}: features have shape {phi.shape}, "
                f"expected ({system.q}, 1) for weights {list(system.weight_names)}"
            )
        g = system.constraints(x, u)
        outs = [
            ca.jacobian(f, x),
            ca.jacobian(f, u),
            ca.jacobian(phi, x),
            ca.jacobian(phi, u),
            g,
            ca.jacobian(g, x),
            ca.jacobian(g, u),
        ]
        _LOCAL[key] = ca.Function("local", [x, u], [ca.densify(o) for o in outs])
    return _LOCAL[key]


def backprop(
    fx: np.ndarray,
    fu: np.ndarray,
    cx: np.ndarray,
    cu: np.ndarray,
    lam_N: np.ndarray | None = None,
    own_step: bool = False,
) -> np.ndarray:
    """Reverse-mode (adjoint) sweep through the linearised dynamics: O(N) per column.

    fx (D, N, n, n), fu (D, N, n, m): local Jacobians of x_{k+1} = f(x_k, u_k) at the data;
    cx (D, N, n, p), cu (D, N, m, p): per-step seeds (gradients of a stage function w.r.t. x_k, u_k);
    lam_N (D, n, p) seed on x_N (None: zero). Returns r (D, N, m, p), the gradient w.r.t. u_k of
    sum_k seed_k through the dynamics:

        lam_k = cx_k + fx_k^T lam_{k+1},   r_k = cu_k + fu_k^T lam_{k+1},   lam_N given.

    ``own_step``: cx, cu have shape (D, N, ., s) and step k's seed feeds only columns k*s..(k+1)*s
    of p = N*s (the dense per-step Jacobians; O(N^2) as their size).
    """
    D, N, n, m = fu.shape
    s = cx.shape[3]
    p = N * s if own_step else s
    lam = np.zeros((D, n, p)) if lam_N is None else np.array(lam_N, dtype=float)
    r = np.empty((D, N, m, p))
    fxT, fuT = fx.transpose(0, 1, 3, 2), fu.transpose(0, 1, 3, 2)
    for k in range(N - 1, -1, -1):
        rk = fuT[:, k] @ lam
        lam = fxT[:, k] @ lam
        if own_step:
            cols = slice(k * s, (k + 1) * s)
            rk[:, :, cols] += cu[:, k]
            lam[:, :, cols] += cx[:, k]
        else:
            rk += cu[:, k]
            lam += cx[:, k]
        r[:, k] = rk
    return r


@dataclass(eq=False)
class KKTStructure:
    """Linear KKT structure of D demonstrations of N steps, stored in O(D N) (linear in N*D).

    t (D, N) stage times [s]; local Jacobians at the recorded points fx (D, N, n, n), fu (D, N, n, m),
    px (D, N, q, n), pu (D, N, q, m) of the discrete dynamics and the features;
    JN (D, n, Nm) = d x_N / dU; Q (D, Nm, n) orthonormal basis of range(J_N^T);
    g (D, N, P) constraint values at the data; active (D, N, P) bool;
    Ga / Gp: lists of D arrays (Nm, a_d), the Jacobians d g / dU of the active constraints, raw and
    projected. Products with the feature Jacobians go through :func:`backprop` (O(N) per column);
    the dense per-step Jacobians ``M`` / ``Mp`` (D, Nm, N, q), M[d, :, i, j] = (J_i[j, :])^T, are
    built only on demand (O(N^2): per-step KKT and the Ipopt reference solver use them).
    """

    t: np.ndarray
    fx: np.ndarray
    fu: np.ndarray
    px: np.ndarray
    pu: np.ndarray
    JN: np.ndarray
    Q: np.ndarray
    g: np.ndarray
    active: np.ndarray
    Ga: list[np.ndarray]
    Gp: list[np.ndarray]

    @property
    def D(self) -> int:
        return self.t.shape[0]

    @property
    def N(self) -> int:
        return self.t.shape[1]

    @property
    def q(self) -> int:
        return self.px.shape[2]

    @property
    def Nm(self) -> int:
        return self.N * self.fu.shape[3]

    @property
    def n_active(self) -> int:
        return int(self.active.sum())

    def project(self, V: np.ndarray) -> np.ndarray:
        """(I - Q_d Q_d^T) V_d for V of shape (D, Nm, ...)."""
        flat = V.reshape(V.shape[0], V.shape[1], -1)
        return (flat - self.Q @ (self.Q.transpose(0, 2, 1) @ flat)).reshape(V.shape)

    def gradients(self, theta: np.ndarray) -> np.ndarray:
        """sum_i J_i^T Theta_i for p weight trajectories at once: theta (D, N, q, p) -> (D, Nm, p)."""
        cx = self.px.transpose(0, 1, 3, 2) @ theta
        cu = self.pu.transpose(0, 1, 3, 2) @ theta
        return backprop(self.fx, self.fu, cx, cu).reshape(self.D, self.Nm, theta.shape[3])

    def cost_gradient(self, theta: np.ndarray) -> np.ndarray:
        """sum_i J_i^T Theta_i^T per demo: theta (D, N, q) -> (D, Nm)."""
        return self.gradients(theta[..., None])[..., 0]

    @cached_property
    def M(self) -> np.ndarray:
        """Dense (D, Nm, N, q) per-step feature Jacobians (built on first use, O(D N^2 m q))."""
        cx, cu = self.px.transpose(0, 1, 3, 2), self.pu.transpose(0, 1, 3, 2)
        return backprop(self.fx, self.fu, cx, cu, own_step=True).reshape(self.D, self.Nm, self.N, self.q)

    @cached_property
    def Mp(self) -> np.ndarray:
        """Projected dense Jacobians (I - Q Q^T) M (on first use)."""
        return self.project(self.M)

    def linear_system(
        self, basis: np.ndarray, offset: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Stack the projected residual for Theta_d = basis_d @ z + offset_d.

        basis (D, N, q, p), offset (D, N, q) -> A (D*Nm, p), b (D*Nm,), C (D*Nm, n_active) with
        projected residual r = A z + C lambda - b (lambda >= 0 the active-constraint multipliers).
        Cost O(D N p) (one adjoint sweep per column).
        """
        D, Nm = self.D, self.Nm
        A = self.project(self.gradients(basis)).reshape(D * Nm, -1)
        b = np.zeros(D * Nm) if offset is None else -self.project(self.gradients(offset[..., None])).reshape(-1)
        return A, b, self.constraint_matrix()

    def constraint_matrix(self, projected: bool = True) -> np.ndarray:
        """C (D*Nm, n_active): block-diagonal over demos of Gp (or Ga when not projected)."""
        blocks = self.Gp if projected else self.Ga
        C = np.zeros((self.D * self.Nm, self.n_active))
        col, Nm = 0, self.Nm
        for d, Gd in enumerate(blocks):
            C[d * Nm : (d + 1) * Nm, col : col + Gd.shape[1]] = Gd
            col += Gd.shape[1]
        return C

    def constant_system(self, norm_index: int, value: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`linear_system` for Theta constant in t with weight ``norm_index`` fixed to ``value``.

        z is the other q - 1 weights in order: returns A (D*Nm, q-1), b (D*Nm,), C (D*Nm, n_active).
        Shared by every constant-weight fit (spIOC, the sliding window's per-window fits).
        """
        D, N, q = self.D, self.N, self.q
        free = [j for j in range(q) if j != norm_index]
        basis = np.zeros((D, N, q, q - 1))
        basis[:, :, free, np.arange(q - 1)] = 1.0
        offset = np.zeros((D, N, q))
        offset[:, :, norm_index] = value
        return self.linear_system(basis, offset)

    def residual(self, theta: np.ndarray) -> dict[str, Any]:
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


def build_kkt(system: System, demos: Demonstrations, active_tol: float = 1e-6) -> KKTStructure:
    """KKT structure of ``demos`` for ``system`` (one batched CasADi call for all D*N points).

    Cost and memory O(D N) plus the active constraints' columns. active_tol: a constraint with
    g >= -active_tol at the data is active (gets lambda >= 0); inactive constraints have lambda = 0
    (complementarity at known data).
    """
    N, n, m = demos.N, system.n, system.m
    if (demos.n, demos.m) != (n, m):
        raise ValueError(f"demonstrations have n={demos.n}, m={demos.m}; system {system.name!r} has n={n}, m={m}")
    fx, fu, px, pu, g, gx, gu = local_arrays(system, demos)
    return kkt_from_local(demos.t[:, :N], fx, fu, px, pu, g, gx, gu, active_tol=active_tol)


def local_arrays(
    system: System, demos: Demonstrations
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The local derivatives of :func:`local_derivatives` at every recorded point (one batched CasADi
    call): fx (D, N, n, n), fu (D, N, n, m), px (D, N, q, n), pu (D, N, q, m), g (D, N, P),
    gx (D, N, P, n), gu (D, N, P, m). A window of steps s..s+M-1 of a demo is a slice of these."""
    D, N, n, m, q = demos.D, demos.N, system.n, system.m, system.q
    fn = local_derivatives(system, demos.Ts).map(D * N)
    xs = demos.x[:, :N].reshape(D * N, n).T
    us = demos.u.reshape(D * N, m).T
    fx, fu, px, pu, g, gx, gu = (np.asarray(o) for o in fn(xs, us))
    P = g.shape[0]

    def blocks(a: Any, rows: int, cols: int) -> np.ndarray:  # (rows, D*N*cols) -> (D, N, rows, cols)
        return a.reshape(rows, D, N, cols).transpose(1, 2, 0, 3)

    fx, fu, px, pu = blocks(fx, n, n), blocks(fu, n, m), blocks(px, q, n), blocks(pu, q, m)
    gx, gu = blocks(gx, P, n), blocks(gu, P, m)
    return fx, fu, px, pu, g.reshape(P, D, N).transpose(1, 2, 0), gx, gu


def kkt_from_local(
    t: np.ndarray,
    fx: np.ndarray,
    fu: np.ndarray,
    px: np.ndarray,
    pu: np.ndarray,
    g: np.ndarray,
    gx: np.ndarray,
    gu: np.ndarray,
    active_tol: float = 1e-6,
) -> KKTStructure:
    """:func:`build_kkt` from the local derivatives (:func:`local_arrays`) and stage times t (D, N) [s]."""
    D, N, n, m = fu.shape
    Nm = N * m
    # J_N^T: the adjoint of x_N seeded with the identity
    zx, zu = np.zeros((D, N, n, n)), np.zeros((D, N, m, n))
    JN = backprop(fx, fu, zx, zu, np.broadcast_to(np.eye(n), (D, n, n))).reshape(D, Nm, n).transpose(0, 2, 1)
    Q = np.linalg.qr(JN.transpose(0, 2, 1))[0]  # (D, Nm, n): one stacked call, the same QR per demo
    active = g >= -active_tol
    # active constraints: one adjoint column each, seeded at its own step (padded to the largest a_d)
    a = active.reshape(D, -1).sum(axis=1)
    amax = int(a.max(initial=0))
    cx, cu = np.zeros((D, N, n, amax)), np.zeros((D, N, m, amax))
    for d in range(D):
        steps, rows = np.nonzero(active[d])
        cols = np.arange(steps.size)
        cx[d, steps, :, cols] = gx[d, steps, rows]
        cu[d, steps, :, cols] = gu[d, steps, rows]
    Gall = backprop(fx, fu, cx, cu).reshape(D, Nm, amax) if amax else np.zeros((D, Nm, 0))
    Ga = [np.ascontiguousarray(Gall[d, :, : a[d]]) for d in range(D)]  # (Nm, a_d)
    Gp = [Gd - Q[d] @ (Q[d].T @ Gd) for d, Gd in enumerate(Ga)]  # per-demo projection
    return KKTStructure(np.array(t, dtype=float), fx, fu, px, pu, JN, Q, g, active, Ga, Gp)


# ---- Gram of the feature Jacobians (additive: D-independent normal equations) ----------------------
def forward_sweep(fx: np.ndarray, fu: np.ndarray, px: np.ndarray, pu: np.ndarray, V: np.ndarray) -> np.ndarray:
    """Forward (tangent) sweep: the feature Jacobians applied to k input directions per demo.

    fx, fu, px, pu as in :class:`KKTStructure`; V (D, Nm, k) directions in U = [u_0; ...; u_{N-1}].
    Returns F (D, N, q, k) with F[d, i, :, c] = J_{d,i} V_d[:, c], i.e. M_d^T V_d, by

        dx_0 = 0,   F_i = px_i dx_i + pu_i du_i,   dx_{i+1} = fx_i dx_i + fu_i du_i.

    Cost O(D N k (n + m) (n + q)).
    """
    D, N, n, m = fu.shape
    k = V.shape[2]
    Vs = V.reshape(D, N, m, k)
    dx = np.zeros((D, n, k))
    out = np.empty((D, N, px.shape[2], k))
    for i in range(N):
        du = Vs[:, i]
        out[:, i] = px[:, i] @ dx + pu[:, i] @ du
        dx = fx[:, i] @ dx + fu[:, i] @ du
    return out


def feature_gram_unprojected(fx: np.ndarray, fu: np.ndarray, px: np.ndarray, pu: np.ndarray) -> np.ndarray:
    """sum_d M_d^T M_d ((N q, N q), index i*q + j) without forming M (D, Nm, N, q), O(D N^2 n (n + q)).

    With S_ik = d phi_i / d u_k (= px_i Phi(i, k+1) fu_k for k < i, pu_i for k = i, 0 for k > i) and
    Phi(i, k) = fx_{i-1} ... fx_k, the blocks are G[i, i'] = sum_d sum_k S_ik S_i'k^T (q, q):

        P_0 = 0,   P_{i+1} = fx_i P_i fx_i^T + fu_i fu_i^T     (reachability Gramian of the steps < i)
        G[i, i]  = px_i P_i px_i^T + pu_i pu_i^T
        G[i, i'] = L_i (px_i' Phi(i', i+1))^T,  L_i = px_i P_i fx_i^T + pu_i fu_i^T   (i < i')

    and the rows Y_i' = px_i' Phi(i', i+1) are swept backwards in i (Y <- Y fx_i), summed over demos
    by one (q, D n) x (D n, .) product per step.
    """
    D, N, n, m = fu.shape
    q = px.shape[2]
    G = np.zeros((N * q, N * q))
    fxT, fuT, pxT = fx.transpose(0, 1, 3, 2), fu.transpose(0, 1, 3, 2), px.transpose(0, 1, 3, 2)
    fufu = fu @ fuT
    P = np.zeros((D, N, n, n))
    for i in range(N - 1):
        P[:, i + 1] = fx[:, i] @ P[:, i] @ fxT[:, i] + fufu[:, i]
    L = (px @ P @ fxT + pu @ fuT).transpose(1, 2, 0, 3).reshape(N, q, D * n)  # L_i, demos stacked
    diag = np.sum(px @ P @ pxT + pu @ pu.transpose(0, 1, 3, 2), axis=0)  # (N, q, q)
    # Yb[k][d, :, (i' - k B) q + j] = (px_i' Phi(i', i+1))[j, :]^T for the steps i' of block k (zero
    # until i' > i): contiguous blocks of B steps keep the per-demo products fx_i^T Y in BLAS.
    B = 16
    Yb = [np.zeros((D, n, (min(N, s0 + B) - s0) * q)) for s0 in range(0, N, B)]
    for i in range(N - 1, -1, -1):
        k_i = i // B
        for k in range(k_i, len(Yb)):
            if k == k_i and i % B == B - 1 or (k == k_i and i == N - 1):
                continue  # no step of this block is later than i yet
            c0 = k * B * q
            G[i * q : (i + 1) * q, c0 : c0 + Yb[k].shape[2]] = L[i] @ Yb[k].reshape(D * n, -1)
            Yb[k] = fxT[:, i] @ Yb[k]
        j0 = (i - k_i * B) * q
        Yb[k_i][:, :, j0 : j0 + q] = pxT[:, i]
    G += G.T  # the loop filled the blocks i < i' only (the rest is still zero)
    for i in range(N):
        G[i * q : (i + 1) * q, i * q : (i + 1) * q] = diag[i]
    return G


@dataclass(eq=False)
class FeatureGram:
    """Normal equations of the projected KKT residual over per-step weights, summed over demos.

    For r = sum_d [Mp_d y + C_d lam] (y (N q,) per-step weights, index i*q + j; Mp_d = (I - Q_d Q_d^T) M_d)
    every Gram product is here, independent of D: G = sum_d Mp_d^T Mp_d (N q, N q), GC = Mp^T C
    (N q, n_active), CC = C^T C (n_active, n_active). ``digits_lost``: log10 of
    max diag(M^T M) / max diag(G) (G = M^T M - F^T F, F = Q^T M, loses that many digits).
    """

    G: np.ndarray
    GC: np.ndarray
    CC: np.ndarray
    digits_lost: float


def feature_gram(kkt: KKTStructure) -> FeatureGram:
    """:class:`FeatureGram` of a KKT structure: O(D N^2 n (n + q)) + O(D n (N q)^2) for the projection.

    Computed once per structure (kept on it: later fits on the same data reuse it).
    """
    if "_feature_gram" in kkt.__dict__:
        return kkt.__dict__["_feature_gram"]
    D, N, q = kkt.D, kkt.N, kkt.q
    MtM = feature_gram_unprojected(kkt.fx, kkt.fu, kkt.px, kkt.pu)
    n = kkt.Q.shape[2]
    F = forward_sweep(kkt.fx, kkt.fu, kkt.px, kkt.pu, kkt.Q)  # (D, N, q, n): Q_d^T M_d
    Fr = F.transpose(0, 3, 1, 2).reshape(D * n, N * q)
    G = MtM - Fr.T @ Fr
    dm, dg = np.diag(MtM).max(initial=0.0), np.diag(G).max(initial=0.0)
    lost = float(np.log10(dm / dg)) if dm > 0 and dg > 0 else (0.0 if dm == 0 else np.inf)
    na = kkt.n_active
    GC = np.zeros((N * q, na))
    CC = np.zeros((na, na))
    if na:
        a = [Gd.shape[1] for Gd in kkt.Gp]
        V = np.zeros((D, kkt.Nm, max(a)))
        for d, Gd in enumerate(kkt.Gp):
            V[d, :, : a[d]] = Gd
        FC = forward_sweep(kkt.fx, kkt.fu, kkt.px, kkt.pu, V).reshape(D, N * q, -1)  # M_d^T Gp_d
        col = 0
        for d, Gd in enumerate(kkt.Gp):
            GC[:, col : col + a[d]] = FC[d, :, : a[d]]
            CC[col : col + a[d], col : col + a[d]] = Gd.T @ Gd
            col += a[d]
    kkt.__dict__["_feature_gram"] = out = FeatureGram(G, GC, CC, lost)
    return out
