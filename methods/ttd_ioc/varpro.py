"""TTD-IOC by variable projection (paper eq. (14), solved in two levels).

For fixed frequencies W the problem in (z, lambda) is convex (z: free entries of A, see
:mod:`iocbench.core.trig`; nu is projected out by the KKT structure, lambda >= 0 on constraints active at
the data):

    V(W) = min_{z, lam >= 0}  ||A(W) z + C lam - b||^2 + sum_l beta_l |z_L,l|
           s.t. Theta(t_k) = Omega(W, t_k) A >= 0 at the training instants   (optional, ``nonneg``)

with z_L the lasso entries (the paper's A(2:2E+1, 2:q)). It is solved exactly: by least squares when
every beta_l = 0 and the least-squares solution is feasible (then it is the QP optimum); with
Theta >= 0 binding and no lasso as a least squares with linear inequalities
(:func:`iocbench.core.lstsq.inequality_lstsq`); with a lasso as a QP, by default (``qp="active-set"``)
with every Theta >= 0 row at once: where K is well conditioned, the previous solve's working set is tested
first and repaired by at most ``VERIFY_CHANGES`` changes (:func:`iocbench.core.active_set.verify`, one KKT
solve each); else on its orthants, each an exact
least squares with inequalities on the rows' triangular factor
(:func:`iocbench.core.lstsq.lasso_inequality_lstsq`: NNLS in compiled code, K not squared into K^T K,
started from the orthant and active rows of the fit's previous solve),
then, where those decline, by the exact dense active-set solver :func:`iocbench.core.active_set.lasso_qp`
(L1 on its orthants, started from the fit's previous solution: the optimum is unique, so the starts only
save iterations; it falls back to qpOASES when it declines), or
(L1 via slacks s >= |z_L|, cutting planes on the Theta >= 0 rows) with a CasADi conic solver owned by the
fit. Without the Gram-compressed system (or where it is untrusted) the D*Nm rows enter through their thin
QR, computed once per fit (:meth:`TTDSetup.exact`): the same least squares with N (q-1) + n_active rows.
The outer problem min_W V(W) over W in [omega_min, omega_max]^E
is E-dimensional: multi-start from the frequency grid, each start a Gauss-Newton phase (no lasso)
then L-BFGS-B with the envelope (Danskin) gradient dV/dW = d/dW L(z*, lam*, mu*; W)
(:func:`local_search`).

Objectives reported here are scaled by 1/||b||^2 (b the residual of the fixed column alone), so they
are dimensionless; ``objective`` in the diagnostics is this scaled value.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property, lru_cache

import numpy as np
from scipy.linalg import lapack, solve_triangular
from scipy.optimize import least_squares, minimize

from iocbench.core import trig
from iocbench.core.active_set import ActiveSet, lasso_qp, verify
from iocbench.core.kkt import backprop
from iocbench.core.lstsq import inequality_lstsq, lasso_inequality_lstsq, triangular_reduce
from iocbench.core.qp import QP_SOLVERS as CASADI_QP_SOLVERS
from iocbench.core.qp import qp_solver
from iocbench.methods.ttd_ioc.gram import CompressedSystem, shared_grid

ACTIVE_SET = "active-set"  # the exact dense solver of iocbench.core.active_set (no CasADi)
QP_SOLVERS = (ACTIVE_SET, *CASADI_QP_SOLVERS)
#: a previous working set is tested by a KKT solve on K^T K only when cond(K) is below about this
#: (:meth:`_Factor.well_conditioned`; sys2's rows, cond ~1e6, go to the orthant least squares on K's factor)
VERIFY_COND = 1e3
#: working-set changes tried from the previous solve's set before the orthant least squares
VERIFY_CHANGES = 4
#: entries of the dense per-step Jacobians (8 bytes each) above which A(W) goes through adjoint sweeps
MAX_DENSE = 4_000_000


@dataclass(eq=False)
class TTDSetup:
    """The data of one TTD-IOC fit, derived once from the KKT structure.

    E frequencies; z has p = (2E+1)(q-1) entries; t (D, N) stage times [s]; tu (T,) unique times
    (nonnegativity instants); b (D*Nm,), C (D*Nm, n_active) from ``kkt.linear_system``; A(W) and
    its W-derivative go through ``kkt.gradients`` (one adjoint sweep per column: O(D N) per W).
    ``compressed``: the same least squares with rank <= N (q-1) + n_active rows when the demos share a
    time grid (:mod:`iocbench.methods.ttd_ioc.gram`; O(N) per W whatever D), else None.
    :meth:`system` / :meth:`d_system` give the rows the inner solve uses (compressed when available).
    """

    E: int
    q: int
    norm_index: int
    value: float
    t: np.ndarray
    tu: np.ndarray
    b: np.ndarray
    C: np.ndarray
    kkt: object  # iocbench.core.kkt.KKTStructure
    scale: float  # ||b||^2, objective scale
    free: list = field(default_factory=list)
    compressed: CompressedSystem | None = None
    qp_cache: dict = field(default_factory=dict)  # this fit's QP solvers (iocbench.core.qp: hot starts stay in the fit)

    @classmethod
    def from_problem(cls, problem, E: int, compress: bool = True) -> TTDSetup:
        """``compress``: use the D-independent compressed system when it applies (``gram.py``)."""
        kkt, norm = problem.kkt, problem.normalization
        j0, q = problem.norm_index, kkt.q
        t = np.asarray(kkt.t, dtype=float)
        # b and C do not depend on W (the fixed column is constant): get them from the core once
        offset = np.zeros(t.shape + (q, 1))
        offset[:, :, j0] = norm.value
        b = -kkt.project(kkt.gradients(offset)).reshape(-1)  # kkt.linear_system's b for this offset
        C = kkt.constraint_matrix()
        tu = np.unique(t.ravel())
        scale = max(float(b @ b), 1e-300)
        comp = CompressedSystem.build(kkt, j0, float(norm.value)) if compress else None
        return cls(E, q, j0, float(norm.value), t, tu, b, C, kkt, scale, trig.free_columns(q, j0), comp)

    exact_cache: dict = field(default_factory=dict)  # the exact rows' QR system, built once per fit

    def exact(self) -> TTDSetup:
        """This setup without the Gram-compressed system: every inner solve on the D*Nm rows' least
        squares, by their QR (:meth:`CompressedSystem.from_rows`, built once per fit) when the demos share
        a time grid and the dense Jacobians are at hand, else on the rows themselves."""
        if "qr" not in self.exact_cache:
            dense = self.dense_jacobians
            qr = None
            if dense is not None and shared_grid(self.t):
                D, N = self.t.shape
                X = dense[0].reshape(D, self.kkt.Nm, self.q - 1, N).transpose(0, 1, 3, 2).reshape(D * self.kkt.Nm, -1)
                qr = CompressedSystem.from_rows(X, self.C, self.b, self.t[0])
            self.exact_cache["qr"] = qr
        return replace(self, compressed=self.exact_cache["qr"])

    @property
    def approximate(self) -> bool:
        """True when the inner solves use the Gram-compressed system (trusted only where well conditioned)."""
        return self.compressed is not None and not self.compressed.exact

    def lasso_weights(self, beta: float, relative: bool) -> np.ndarray:
        """Raw lasso weight per lasso entry (mask order).

        absolute: beta (the paper's raw beta). relative: beta ||b||^2 / value, with b the projected
        residual of the normalised weight alone (b = -value A0[:, norm]), so the scaled objective is
        ||r||^2/||b||^2 + beta ||A_L||_1 / value: invariant to the scale of the residual (units of U,
        number of demos) and of Theta.
        """
        return np.full(self.n_lasso, beta * (self.scale / self.value if relative else 1.0))

    @property
    def p(self) -> int:
        return (2 * self.E + 1) * (self.q - 1)

    @property
    def n_active(self) -> int:
        return self.C.shape[1]

    @property
    def dense_jacobians(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The projected per-step feature Jacobians ``kkt.Mp`` (D, Nm, N, q) in the two layouts that
        :meth:`matrix` and :meth:`d_matrix_z` multiply: free columns (D, Nm (q-1), N) and all columns
        (D, Nm, N q); None above :data:`MAX_DENSE` entries (then both go through adjoint sweeps)."""
        if "dense" not in self.exact_cache:  # shared by the setups replace() derives from this one
            kkt = self.kkt
            D, N, q, Nm = kkt.D, kkt.N, kkt.q, kkt.Nm
            dense = None
            if D * Nm * N * q <= MAX_DENSE:
                Mp = kkt.Mp
                free = np.ascontiguousarray(Mp[..., self.free].transpose(0, 1, 3, 2)).reshape(D, Nm * (q - 1), N)
                dense = (free, Mp.reshape(D, Nm, N * q))
            self.exact_cache["dense"] = dense
        return self.exact_cache["dense"]

    def matrix(self, W) -> np.ndarray:
        """A(W) (D*Nm, p): the columns of ``kkt.linear_system(trig.basis_map(W, ...))``. With the dense
        Jacobians (:attr:`dense_jacobians`) A_d(W)[:, c (2E+1) + r] = sum_i Mp_d[:, i, free_c] Omega(W, t_di)[r]:
        one batched product (the same sums as the adjoint sweep, in another order)."""
        kkt = self.kkt
        D, N = self.t.shape
        dense = self.dense_jacobians
        if dense is not None:
            Om = trig.omega(W, self.t.ravel()).reshape(D, N, -1)
            return (dense[0] @ Om).reshape(D * kkt.Nm, self.p)
        Om = trig.omega(W, self.t.ravel()).reshape(D, N, 1, 1, -1)
        # the seeds px_i^T basis_i as outer products px_i[free_c]^T Omega(W, t_i)[r] (the basis is mostly zeros)
        cx = (kkt.px[:, :, self.free].transpose(0, 1, 3, 2)[..., None] * Om).reshape(D, N, -1, self.p)
        cu = (kkt.pu[:, :, self.free].transpose(0, 1, 3, 2)[..., None] * Om).reshape(D, N, -1, self.p)
        g = backprop(kkt.fx, kkt.fu, cx, cu).reshape(D, kkt.Nm, self.p)
        return kkt.project(g).reshape(-1, self.p)

    def system(self, W, Om_u: np.ndarray | None = None):
        """(K, b, const, dK) with ||K [z; lam] - b||^2 + const the squared projected residual for every z,
        lam: the compressed rows (``gram.py``) when available, else K = [A(W), C] with D*Nm rows, const = 0.
        dK: what :meth:`d_system` needs at this W (the compressed system's dK/dW; else None). ``Om_u``:
        Omega(W, tu) when the caller has it (the compressed rows' time grid is tu)."""
        if self.compressed is not None:
            cs = self.compressed
            K, dK = cs.system(W, Om_u if self.grid_is_tu else None)
            return K, cs.c, cs.const, dK
        Am = self.matrix(W)
        return (np.hstack([Am, self.C]) if self.C.shape[1] else Am), self.b, 0.0, None

    def d_system(self, W, A, dK=None) -> np.ndarray:
        """d(K [z; lam]) / d w_e at fixed A, in the rows of :meth:`system` (``dK``: its fourth output): (E, rows)."""
        if self.compressed is not None:
            if dK is None:
                dK = self.compressed.system(W)[1]
            return self.compressed.d_system_z(dK, A, self.free)
        return self.d_matrix_z(W, A)

    @cached_property
    def mask(self) -> np.ndarray:
        """The lasso entries of z (:func:`iocbench.core.trig.lasso_mask`)."""
        return trig.lasso_mask(self.E, self.q)

    @cached_property
    def grid_is_tu(self) -> bool:
        """The compressed system's time grid is exactly tu (shared grid, sorted), so Omega(W, tu) serves it."""
        cs = self.compressed
        return cs is not None and cs.t.shape == self.tu.shape and bool(np.all(cs.t == self.tu))

    @cached_property
    def n_lasso(self) -> int:
        """Number of lasso entries of z."""
        return int(self.mask.sum())

    def d_matrix_z(self, W, A) -> np.ndarray:
        """d(A(W) z)/d w_e at fixed A (2E+1, q): (E, D*Nm)."""
        dth = trig.dtheta_dW(W, self.t, A)  # (E, D, N, q)
        dense = self.dense_jacobians
        if dense is not None:
            D, N = self.t.shape
            return (dense[1] @ dth.transpose(1, 2, 3, 0).reshape(D, -1, self.E)).reshape(-1, self.E).T
        g = self.kkt.project(self.kkt.gradients(dth.transpose(1, 2, 3, 0)))  # (D, Nm, E)
        return g.reshape(-1, self.E).T

    def nonneg_rows(self, W) -> np.ndarray:
        """Constraint matrix G (T*(q-1), p) with G z = Theta(tu)[:, free].ravel()."""
        Om = trig.omega(W, self.tu)  # (T, R)
        T, R = Om.shape
        G = np.zeros((T, self.q - 1, self.q - 1, R))
        for c in range(self.q - 1):
            G[:, c, c, :] = Om
        return G.reshape(T * (self.q - 1), self.p)

    def d_nonneg(self, W, A) -> np.ndarray:
        """d(G z)/d w_e at fixed A: (E, T*(q-1))."""
        dOm = trig.omega_dW(W, self.tu)  # (E, T, R)
        return (dOm @ A[:, self.free]).reshape(self.E, -1)


@dataclass
class InnerSolution:
    """Exact inner solution at W: z (p,), lam (n_active,), scaled objective, residual norm, dV/dW."""

    z: np.ndarray
    lam: np.ndarray
    objective: float
    residual: float
    grad: np.ndarray
    method: str
    status: str
    # want_jac: the Gauss-Newton model of the scaled residual r / ||b|| in E+1 rows, r_gn (E+1,), J_gn
    # (E+1, E) with ||r_gn + J_gn h|| = ||r + J h|| / ||b|| for every step h (J: variable-projection Jacobian)
    r_gn: np.ndarray | None = None
    J_gn: np.ndarray | None = None
    gram: np.ndarray | None = None  # K^T K of the rows solved on (p + n_active square)


def inner_solve(
    setup: TTDSetup,
    W,
    lw,
    nonneg: bool,
    qp: str = ACTIVE_SET,
    want_grad: bool = True,
    tol: float = 1e-12,
    want_jac: bool = False,
) -> InnerSolution:
    """Solve the convex problem for fixed W exactly (module docstring).

    lw: raw lasso weights per lasso entry (``TTDSetup.lasso_weights``) or a scalar.
    """
    W = np.asarray(W, dtype=float)
    Om_u = trig.omega(W, setup.tu)
    K, b, const, dK = setup.system(W, Om_u)
    s = setup.scale
    p, na = setup.p, setup.n_active
    mask = setup.mask
    lw = np.asarray(lw, dtype=float)
    if lw.shape != (setup.n_lasso,):
        lw = np.full(setup.n_lasso, float(lw)) if lw.ndim == 0 else np.broadcast_to(lw, (setup.n_lasso,))
    lasso = bool(lw.size and lw.max() > 0)

    def violated(w):  # nonneg rows (T*(q-1) order) with Theta < -tol * value
        if not nonneg:
            return np.zeros(0, dtype=int)
        theta_free = Om_u @ w[:p].reshape(setup.q - 1, -1).T  # (T, q-1): Theta(tu) of the free weights
        return np.flatnonzero(theta_free.ravel() < -tol * setup.value)

    # Exact in stages: a relaxation whose optimum is feasible solves the full convex problem.
    # lstsq -> constrained solve without Theta >= 0 (lasso, or a negative multiplier) -> with the violated
    # Theta >= 0 rows added until feasible (cutting planes; every round adds rows, so it ends, at worst
    # with all rows). The constrained solve is exact LSI without a lasso, a QP with one (_constrained).
    mu, status, w, v, rows = None, "ok", None, None, np.zeros(0, dtype=int)
    fac = _Factor(K, b)
    method = "lstsq"
    if not lasso:
        w = fac.lstsq()
        lam_ok = na == 0 or np.all(w[p:] >= -tol * max(1.0, np.abs(w[p:]).max(initial=0)))
        v = violated(w)
        if lam_ok and not v.size:
            v = None
        elif not lam_ok:
            w = None
    if w is None and lasso and qp == ACTIVE_SET:  # every Theta >= 0 row at once: no cutting planes
        every = np.arange(setup.tu.size * (setup.q - 1)) if nonneg else rows
        out = _active_set(setup, W, fac, lw, every, mask)
        if out is not None:
            w, mu = out
            rows, method = every, ACTIVE_SET
        else:
            qp = "qpoases"  # the dense solver declined (singular KKT system, iteration limit)
    if w is None:  # lasso, or a multiplier came out negative (or the dense solver declined)
        w, mu, status, method = _constrained(setup, W, fac, lw, rows, qp, mask, lasso)
        v = violated(w)
        if not v.size:
            v = None
    while v is not None:
        rows = np.union1d(rows, v)
        w, mu, status, method = _constrained(setup, W, fac, lw, rows, qp, mask, lasso)
        method += "+nonneg"
        known = set(rows.tolist())
        v = np.array([j for j in violated(w).tolist() if j not in known], dtype=int)  # new violations
        if not v.size:
            v = None
    z, lam = w[:p], w[p : p + na]
    r = K @ w[: p + na] - b
    rr = r @ r + const
    obj = (rr + lw @ np.abs(z[mask])) / s
    grad = np.zeros(setup.E)
    r_gn = J_gn = None
    if want_grad or want_jac:
        A = trig.assemble_A(z, setup.E, setup.q, setup.norm_index, setup.value)
        d = setup.d_system(W, A, dK)  # (E, rows)
        grad = 2.0 * d @ r / s
        if mu is not None and mu.size:  # nonneg rows: Lagrangian f + mu^T (G(W) z)
            grad += setup.d_nonneg(W, A)[:, rows] @ mu / s
        if want_jac:
            r_gn, J_gn = _gauss_newton_rows(_vp_jacobian(fac, d), r, const, s)
    gram = fac.gram() if setup.approximate else None  # for CompressedSystem.trusted
    return InnerSolution(z, lam, float(obj), float(np.sqrt(rr)), grad, method, status, r_gn, J_gn, gram)


def _gauss_newton_rows(J: np.ndarray, r: np.ndarray, const: float, s: float):
    """(r_gn (E+1,), J_gn (E+1, E)) with ||r_gn + J_gn h||^2 = (||r + J h||^2 + const) / s for every h:
    the R factor of the QR of [J, r] (rows, E+1), the unreachable residual ``const`` folded into the last
    entry. The Gauss-Newton search then works on E+1 rows instead of thousands."""
    E = J.shape[1]
    Jr = np.empty((J.shape[0], E + 1), order="F")  # LAPACK's layout: dgeqrf works on it in place
    Jr[:, :E], Jr[:, E] = J, r
    qr = lapack.dgeqrf(Jr, overwrite_a=1)[0]  # R in the upper triangle of the first E+1 rows
    Rf = np.zeros((E + 1, E + 1))
    m = min(qr.shape[0], E + 1)
    Rf[:m] = qr[:m]
    Rf[_strict_lower(E + 1)] = 0.0
    r_gn = Rf[:, E].copy()
    r_gn[E] = np.sqrt(r_gn[E] ** 2 + max(const, 0.0))
    return r_gn / np.sqrt(s), Rf[:, :E] / np.sqrt(s)


def _vp_jacobian(fac: _Factor, d: np.ndarray) -> np.ndarray:
    """Kaufman's variable-projection Jacobian of the residual rows r(W) = K(W) w*(W) - b: (rows, E),
    J = P_perp d^T with P_perp = I - K K^+ the projector off K's range and d (E, rows) the derivative
    of K(W) w at fixed w (``TTDSetup.d_system``). Exact for the unconstrained least squares up to the
    term Kaufman drops (zero at a zero residual); an approximation when constraints are active."""
    dT = d.T
    if not fac.K.shape[1]:
        return dT.copy()
    return dT - fac.K @ fac.pinv(dT)


class _Factor:
    """Least squares with one K (rows, k), b (rows,) of an inner solve; factorisations made on first use.

    :meth:`lstsq`: corrected semi-normal equations (H = K^T K Cholesky-definite, Hi = H^-1, w_0 = Hi K^T b,
    w_{j+1} = w_j + Hi K^T (b - K w_j); each step multiplies the error by ~eps cond(K)^2, accepted once a
    correction is below 1e-14 |w|): two products with K per step and no per-call LAPACK overhead; when
    that fails (ill-conditioned K), the reduced QR (:func:`iocbench.core.lstsq.triangular_reduce`), and for a
    rank-deficient K ``np.linalg.lstsq`` (minimum norm). The QR's R also serves the inequality-constrained
    solve and the variable-projection Jacobian (:meth:`pinv`); Q is never formed.
    """

    def __init__(self, K: np.ndarray, b: np.ndarray, max_refine: int = 4):
        self.K, self.b, self.max_refine = K, b, max_refine
        self.Hi = None
        self.H = None
        self._rc = False  # not computed yet

    def gram(self) -> np.ndarray:
        """H = K^T K (k, k)."""
        if self.H is None:
            self.H = self.K.T @ self.K
        return self.H

    def well_conditioned(self, limit: float = VERIFY_COND) -> bool:
        """True when the Cholesky factor U of H = K^T K has max U_ii / min U_ii <= ``limit`` (a lower
        estimate of cond(K)): then a KKT solve on H (:func:`iocbench.core.active_set.verify`) loses
        at most about eps limit^2 of relative accuracy; False for a rank-deficient or ill-conditioned K."""
        H = self.gram()
        if not H.shape[0]:
            return True
        U, info = lapack.dpotrf(H, lower=0, clean=0)
        if info != 0:
            return False
        d = np.abs(np.diag(U))
        return bool(d.min() > 0 and d.max() <= limit * d.min())

    def triangular(self):
        """(R, c) with ||K w - b||^2 = ||R w - c||^2 + const, or None (rank deficient)."""
        if self._rc is False:
            self._rc = triangular_reduce(self.K, self.b)
        return self._rc

    def lstsq(self) -> np.ndarray:
        K, b = self.K, self.b
        if K.shape[0] >= 2 * K.shape[1] and K.shape[1]:
            Hi = _spd_inverse(self.gram())
            if Hi is not None:
                w = Hi @ (K.T @ b)
                for _ in range(self.max_refine):
                    dw = Hi @ (K.T @ (b - K @ w))
                    w = w + dw
                    if dw @ dw <= 1e-28 * (w @ w):  # |dw| <= 1e-14 |w|
                        self.Hi = Hi
                        return w
        rc = self.triangular()
        if rc is not None:
            return solve_triangular(rc[0], rc[1], check_finite=False)
        return np.linalg.lstsq(K, b, rcond=None)[0]

    def pinv(self, X: np.ndarray) -> np.ndarray:
        """K^+ X for X (rows, j): semi-normal with H^-1 when :meth:`lstsq` found it accurate; else with
        the QR's R and one correction (Bjorck's corrected semi-normal equations; Q is not formed)."""
        if self.Hi is not None:
            return self.Hi @ (self.K.T @ X)
        rc = self.triangular()
        if rc is not None:
            R = rc[0]

            def normal(V):  # R^-1 R^-T K^T V
                y = solve_triangular(R, self.K.T @ V, trans="T", check_finite=False)
                return solve_triangular(R, y, check_finite=False)

            Y = normal(X)
            return Y + normal(X - self.K @ Y)
        return np.linalg.lstsq(self.K, X, rcond=None)[0]


def _spd_inverse(H: np.ndarray) -> np.ndarray | None:
    """H^-1 (symmetric) by Cholesky (LAPACK dpotrf, dpotri), or None when H is not positive definite."""
    U, info = lapack.dpotrf(H, lower=0, clean=0)
    if info != 0:
        return None
    Hi, info = lapack.dpotri(U, lower=0)
    if info != 0:
        return None
    low = _strict_lower(H.shape[0])
    Hi[low] = Hi.T[low]
    return Hi


@lru_cache(maxsize=8)
def _strict_lower(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Indices of the strictly lower triangle of an (n, n) array (``np.tril_indices(n, -1)``, kept)."""
    return np.tril_indices(n, -1)


def _constrained(setup, W, fac: _Factor, lw, rows, qp, mask, lasso: bool):
    """The convex problem with Theta >= 0 on ``rows`` and lam >= 0: (w, mu, status, method).

    Without a lasso it is a least squares with linear inequalities, solved exactly and statelessly by
    :func:`iocbench.core.lstsq.inequality_lstsq` (method "lsi"); with a lasso, or when that declines
    (rank-deficient K), by the QP solver ``qp``. ``fac``: the inner solve's K, b and their factors."""
    K, b = fac.K, fac.b
    Rc = fac.triangular() if not lasso else None
    if Rc is not None:
        p, na = setup.p, setup.n_active
        G = np.zeros((len(rows) + na, p + na))
        if len(rows):
            G[: len(rows), :p] = setup.nonneg_rows(W)[rows]
        G[len(rows) :, p:] = np.eye(na)
        out = inequality_lstsq(*Rc, G)
        if out is not None:
            w, lam = out
            return w, -lam[: len(rows)], "ok", "lsi"  # mu in the QP's sign (f + mu^T G z)
    if qp == ACTIVE_SET:
        qp = "qpoases"  # the dense solver serves the lasso (inner_solve); a rank-deficient K without one
    w, mu, status = _qp(setup, W, K, b, lw, rows, qp, mask)
    return w, mu, status, qp


def _active_set(setup, W, fac: _Factor, lw, rows, mask):
    """The QP of :func:`_qp` by :func:`iocbench.core.active_set.lasso_qp` on x = [z, lam] (no slacks):
    (w, mu) with mu for the nonneg rows ``rows`` in :func:`_qp`'s sign, or None when it declines. The
    working set of the fit's previous solve (``setup.qp_cache``; rows by their index into
    ``setup.nonneg_rows``) is the start: the optimum is unique, so it only saves iterations."""
    p, na = setup.p, setup.n_active
    K, b = fac.K, fac.b
    lasso = np.flatnonzero(mask)[: lw.size]
    lasso = lasso[np.asarray(lw)[: lasso.size] > 0]
    G = np.zeros((len(rows), p + na))
    if len(rows):
        G[:, :p] = setup.nonneg_rows(W)[rows]
    warm = setup.qp_cache.get(ACTIVE_SET)
    rows = np.asarray(rows, dtype=int)
    if warm is not None and warm.rows:  # the working rows by their index into nonneg_rows -> into G
        at = np.searchsorted(rows, warm.rows)
        ok = (at < rows.size) & (rows[np.minimum(at, rows.size - 1)] == warm.rows) if rows.size else at < 0
        warm = replace(warm, rows=at[ok].tolist())
    lwf = np.zeros(p + na)
    lwf[np.flatnonzero(mask)[: lw.size]] = lw
    if warm is not None and fac.well_conditioned():  # the previous working set, if it is optimal here
        sol = verify(fac.gram(), K.T @ b, lasso, lwf[lasso], p + np.arange(na), G, warm, max_changes=VERIFY_CHANGES)
        if sol is not None:
            setup.qp_cache[ACTIVE_SET] = replace(sol.active, rows=rows[sol.active.rows].tolist())
            setup.qp_cache[ACTIVE_SET + ":x"] = sol.x
            return sol.x, -sol.nu
    orthant = _orthant_lsi(setup, fac, G, lasso, lwf[lasso])
    if orthant is not None:
        w, mu = orthant
        setup.qp_cache[ACTIVE_SET] = _working_set(w, mu, lasso, p + np.arange(na), rows)
        setup.qp_cache[ACTIVE_SET + ":x"] = w
        return orthant
    x0 = setup.qp_cache.get(ACTIVE_SET + ":x")
    if x0 is not None and x0.size == p + na and len(rows):  # feasible start: raise each weight's constant
        x0 = x0.copy()  # term (its Omega column is 1) until Theta >= 0 on the rows used here
        theta = np.full((setup.tu.size, setup.q - 1), np.inf).ravel()
        theta[rows] = G @ x0
        lift = np.maximum(-theta.reshape(setup.tu.size, setup.q - 1).min(axis=0), 0.0)
        x0[np.arange(setup.q - 1) * (2 * setup.E + 1)] += lift
    sol = lasso_qp(fac.gram(), K.T @ b, lasso, lwf[lasso], p + np.arange(na), G, warm, x0=x0)
    if sol is None:
        return None
    setup.qp_cache[ACTIVE_SET] = replace(sol.active, rows=rows[sol.active.rows].tolist())
    setup.qp_cache[ACTIVE_SET + ":x"] = sol.x
    return sol.x, -sol.nu


def _working_set(w: np.ndarray, mu: np.ndarray, lasso: np.ndarray, nonneg: np.ndarray, rows: np.ndarray):
    """The :class:`iocbench.core.active_set.ActiveSet` of a solution w (n,) with nonneg-row multipliers mu
    (in :func:`_qp`'s sign): zero lasso and sign-constrained coordinates fixed, the rows with mu < 0 (by
    their index into ``setup.nonneg_rows``)."""
    n = w.size
    zero = np.abs(w) <= 1e-14 * max(float(np.abs(w).max(initial=0.0)), 1e-300)  # at 0 to rounding
    fixed = np.zeros(n, dtype=bool)
    fixed[lasso] = zero[lasso]
    fixed[nonneg] = zero[nonneg]
    sign = np.zeros(n, dtype=int)
    sign[lasso] = np.where(zero[lasso], 0, np.sign(w[lasso])).astype(int)
    return ActiveSet(fixed, sign, rows[np.flatnonzero(mu < 0)].tolist())


def _orthant_lsi(setup, fac: _Factor, G: np.ndarray, lasso: np.ndarray, lw: np.ndarray):
    """The lasso QP of :func:`_active_set` on its orthants (:func:`iocbench.core.lstsq.lasso_inequality_lstsq`:
    one exact least squares with inequalities per orthant, NNLS in compiled code), from the signs of the
    fit's previous solve: (w, mu) or None (rank-deficient K, or the rounds did not settle)."""
    rc = fac.triangular()
    if rc is None:
        return None
    p, na = setup.p, setup.n_active
    Gx = np.zeros((G.shape[0] + na, p + na))
    Gx[: G.shape[0]] = G
    Gx[G.shape[0] :, p:] = np.eye(na)  # lam >= 0
    signs, work = setup.qp_cache.get("orthant"), setup.qp_cache.get("orthant:rows")
    if signs is not None and signs.size != lasso.size:
        signs = None
    out = lasso_inequality_lstsq(
        rc[0],
        rc[1],
        Gx,
        lasso,
        lw,
        signs,
        work if work is not None and work.size and work.max() < Gx.shape[0] else None,
    )
    if out is None:
        return None
    w, lam, s, work = out
    setup.qp_cache["orthant"] = np.where(w[lasso] != 0, np.sign(w[lasso]), s)
    setup.qp_cache["orthant:rows"] = work[lam[work] > 0]  # the active rows: the next solve's start
    return w, -lam[: G.shape[0]]


def _qp(setup, W, K, b, lw, rows, qp, mask):
    """QP in w = [z, lam, s_L] with Theta >= 0 on the nonneg rows ``rows`` (indices into
    ``setup.nonneg_rows``): returns (w, mu for those rows in CasADi's sign, status)."""
    p, na, s = setup.p, setup.n_active, setup.scale
    nl = int(mask.sum()) if np.any(lw > 0) else 0
    n = p + na + nl
    H = np.zeros((n, n))
    g = np.zeros(n)
    KtK = K.T @ K
    H[: p + na, : p + na] = 2.0 * KtK / s
    g[: p + na] = -2.0 * (K.T @ b) / s
    g[p + na :] = lw[:nl] / s
    blocks, lba, uba = [], [], []
    n_nn = 0
    if len(rows):
        G = setup.nonneg_rows(W)[rows]
        n_nn = G.shape[0]
        blocks.append(np.hstack([G, np.zeros((n_nn, n - p))]))
        lba.append(np.zeros(n_nn))
        uba.append(np.full(n_nn, np.inf))
    if nl:
        L = np.eye(p)[mask]
        S = np.eye(nl)
        zeros = np.zeros((nl, na))
        blocks.append(np.hstack([-L, zeros, S]))  # s - z >= 0
        blocks.append(np.hstack([L, zeros, S]))  # s + z >= 0
        lba += [np.zeros(nl)] * 2
        uba += [np.full(nl, np.inf)] * 2
    Acon = np.vstack(blocks) if blocks else np.zeros((0, n))
    lbx = np.full(n, -np.inf)
    lbx[p:] = 0.0
    solver = qp_solver(qp, n, Acon.shape[0], setup.qp_cache)
    res = solver(
        h=H,
        g=g,
        a=Acon,
        lba=np.concatenate(lba) if lba else np.zeros(0),
        uba=np.concatenate(uba) if uba else np.zeros(0),
        lbx=lbx,
        ubx=np.full(n, np.inf),
    )
    st = solver.stats()
    status = "ok" if st.get("success", False) else str(st.get("return_status", "failed"))
    w = np.asarray(res["x"]).ravel()
    mu = np.asarray(res["lam_a"]).ravel()[:n_nn] * s  # Lagrangian f + mu^T (G z), unscaled f
    return w, mu, status


@dataclass
class StartResult:
    """One local search: start W0, final W (sorted), inner solution, optimiser info."""

    W0: np.ndarray
    W: np.ndarray
    inner: InnerSolution
    iterations: int
    message: str
    success: bool
    rows: str = "full"  # "compressed": searched on the compressed system (gram.py), else the D*Nm rows
    shared: int | None = None  # the index of the start whose search this one shares (:func:`fit_varpro`)

    @property
    def status(self) -> str:
        """'ok' when the local search converged and the inner solve succeeded."""
        if self.inner.status != "ok":
            return f"inner: {self.inner.status}"
        return "ok" if self.success else self.message


def local_search(
    setup: TTDSetup,
    W0,
    lw,
    nonneg: bool,
    lo: float,
    hi: float,
    qp: str = ACTIVE_SET,
    max_iter: int = 500,
    gauss_newton: bool = True,
) -> StartResult:
    """Minimise V(W) from W0 over [lo, hi]^E: Gauss-Newton, then L-BFGS-B with the envelope gradient.

    Without a lasso, V(W) = ||r(W)||^2 / ||b||^2 is a separable nonlinear least squares, so a trust-region
    Gauss-Newton (scipy ``least_squares``, "trf", bounds) with Kaufman's variable-projection Jacobian runs
    first: it converges quadratically when the residual vanishes at the optimum (noise-free
    demonstrations: 6-8 inner solves per start instead of 14-21) and hands over once a step gains less
    than half of the cost (ftol = 0.5: the linear rate of Gauss-Newton on a non-zero residual).
    L-BFGS-B then polishes (ftol 1e-15, gtol 1e-13: the same stopping rule as without the first phase;
    from a converged point it stops at its first evaluation). With a lasso the objective is not a sum of
    squares and L-BFGS-B runs alone.

    With a compressed system (``gram.py``) the search runs on it; if that is not trusted at the final W
    (ill-conditioned there), the search continues on the full rows from that W (the compressed rows'
    minimiser, close to the full rows' one: a descent from W0 again would retrace the same path; the
    result keeps W0 and counts the iterations of both). ``gauss_newton=False``: the L-BFGS-B search
    alone (as before the first phase existed; kept for comparison).
    """
    lasso = bool(np.any(np.asarray(lw) > 0))
    memo: dict = {}

    def solve(W):  # the last inner solution, shared by least_squares' fun/jac and L-BFGS-B's fun
        key = np.asarray(W, float).tobytes()
        if key not in memo:
            memo.clear()
            memo[key] = inner_solve(setup, W, lw, nonneg, qp, want_jac=not lasso and gauss_newton)
        return memo[key]

    x, n_gn = np.asarray(W0, float), 0
    if not lasso and gauss_newton:
        gn = least_squares(
            lambda W: solve(W).r_gn,
            x,
            jac=lambda W: solve(W).J_gn,
            bounds=(lo, hi),
            method="trf",
            ftol=0.5,
            xtol=1e-10,
            gtol=1e-14,
            max_nfev=max_iter,
        )
        x, n_gn = np.clip(gn.x, lo, hi), int(gn.nfev)
    opts = {"maxiter": max_iter, "ftol": 1e-15, "gtol": 1e-13, "maxcor": 20}
    if _projected_gradient(x, solve(x).grad, lo, hi) <= opts["gtol"]:
        W, nit, message, success = x, 0, LBFGSB_CONVERGED, True  # L-BFGS-B would stop at its first evaluation
    else:
        res = minimize(
            lambda W: (solve(W).objective, solve(W).grad),
            x,
            jac=True,
            method="L-BFGS-B",
            bounds=[(lo, hi)] * setup.E,
            options=opts,
        )
        W, nit, message, success = res.x, int(res.nit), str(res.message), bool(res.success)
    W = np.sort(W)  # V is symmetric in W: keep it sorted, re-solve there
    inner = solve(W)
    if setup.approximate and setup.compressed is not None and not setup.compressed.trusted(W, inner.gram):
        full = local_search(setup.exact(), W, lw, nonneg, lo, hi, qp, max_iter, gauss_newton)
        return replace(full, W0=np.asarray(W0, float), iterations=n_gn + nit + full.iterations)
    rows = "compressed" if setup.approximate else "full"
    return StartResult(np.asarray(W0, float), W, inner, n_gn + nit, message, success, rows)


LBFGSB_CONVERGED = "CONVERGENCE: NORM OF PROJECTED GRADIENT <= PGTOL"  # scipy's L-BFGS-B message for this stop


def _projected_gradient(x: np.ndarray, g: np.ndarray, lo: float, hi: float) -> float:
    """max_i |proj g_i| over the box [lo, hi]: L-BFGS-B's first stopping test (Byrd, Lu, Nocedal & Zhu
    1995, routine projgr): a descent component is cut at the distance to the bound it points to."""
    x, g = np.asarray(x, float), np.asarray(g, float)
    pg = np.where(g < 0, np.maximum(x - hi, g), np.minimum(x - lo, g))
    return float(np.max(np.abs(pg), initial=0.0))


#: two search start points coincide when they agree to this, relative to max(1, max |W|) (:func:`same_start`)
SAME_START_RTOL = 1e-9


def same_start(a: np.ndarray, b: np.ndarray) -> bool:
    """True when the frequency vectors a, b (E,) [rad/s] agree to SAME_START_RTOL: two searches begun there
    end at the same point to the precision of the search (its gradient tolerance of 1e-13 leaves the
    converged W uncertain by far more)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return bool(np.max(np.abs(a - b), initial=0.0) <= SAME_START_RTOL * max(1.0, float(np.max(np.abs(a), initial=0.0))))


def fit_varpro(
    setup: TTDSetup,
    starts: np.ndarray,
    lw,
    nonneg: bool,
    lo: float,
    hi: float,
    qp: str = ACTIVE_SET,
    max_iter: int = 500,
    gauss_newton: bool = True,
) -> tuple[StartResult, list]:
    """Multi-start local searches from the rows of ``starts`` (S, E) [rad/s]; returns (best, all) with best
    the lowest objective and all in the order of ``starts``. A start that coincides with an earlier one
    (:func:`same_start`; e.g. two grid starts that ended at the same point of the previous beta, from which
    the beta line search continues) is not searched again: its result is that start's, with ``shared``
    set to its index. Once one search finds the compressed system untrusted, the remaining ones use the
    full rows directly, and so do the later calls on this setup (the other betas of the line search:
    ``setup.exact_cache["untrusted"]``)."""
    results: list[StartResult] = []
    if setup.approximate and setup.exact_cache.get("untrusted"):
        setup = setup.exact()
    for W0 in np.atleast_2d(starts):
        k = next((j for j, r in enumerate(results) if r.shared is None and same_start(r.W0, W0)), None)
        if k is not None:
            results.append(replace(results[k], W0=np.asarray(W0, float), iterations=0, shared=k))
            continue
        results.append(local_search(setup, W0, lw, nonneg, lo, hi, qp, max_iter, gauss_newton))
        if setup.approximate and results[-1].rows == "full":
            setup.exact_cache["untrusted"] = True
            setup = setup.exact()
    best = min(results, key=lambda r: r.inner.objective if np.isfinite(r.inner.objective) else np.inf)
    return best, results
