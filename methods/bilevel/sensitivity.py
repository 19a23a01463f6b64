"""Exact derivatives of the optimal trajectory w.r.t. the weights and the endpoints.

The forward problem is the suite's shortest-path problem (iocbench.core.ocp), solved by its cached
solvers: the LQ fast path when it applies, else fatrop with Ipopt as fallback. At its solution the KKT conditions

    F(w, y; s) = [ grad_w L(w, y; s) ; g_A(w; s) ] = 0,   L = sum_i Theta_i . phi(x_i, u_i) + y^T g_A,

(w the trajectory, y the multipliers of the equality and active inequality constraints g_A, s the
parameters: Theta (N, q) and the endpoints x0, xN) hold identically in s, so by the implicit
function theorem (the auxiliary control system of Jin et al., "Pontryagin Differentiable
Programming", NeurIPS 2020, written for the discretised problem)

    d(w, y)/ds = -K^{-1} dF/ds,   K = [[hess_ww L, J_A^T], [J_A, 0]].

Derivatives w.r.t. model parameters p follow by the chain rule through dTheta/dp (N, q, P), so one
sparse solve with P + 2n right-hand sides per demo gives the whole Jacobian; no finite differences.

- LQ path: K is the LQ solver's own KKT matrix (its cached LU factor, ``LQSolver.kkt_factor``);
  dF/dTheta_ij at stage i is H_j z_i + l_j (z_i = (x_i, u_i)).
- NLP path (a fatrop or Ipopt solution): K and dF/ds from CasADi Jacobians of the Ipopt solver's
  symbolic NLP (``IpoptSolver.nlp``, the same problem), the multipliers y by least squares on
  grad_w L = 0 at the solution, inequality constraints with g >= -1e-8 treated as active (strict
  complementarity assumed). On a state manifold (a unit quaternion) the end's rows of the coordinates
  across it (``iocbench.core.manifold.coordinates_across``) are left out, as the fatrop solve leaves
  them out: they are redundant, and K would be singular. The derivative w.r.t. such a coordinate of xN
  is then 0, and the others move xN along the manifold.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from iocbench.core.manifold import coordinates_across
from iocbench.core.ocp import OCPSolution, ipopt_solver, lq_solver, solve_shortest_path

ACTIVE_TOL = 1e-8
_NLP_DERIVS: dict = {}


@dataclass
class Trajectory:
    """A forward solution with its derivatives.

    X (N+1, n), U (N, m); dX (N+1, n, P + 2n), dU (N, m, P + 2n): columns are the model parameters
    (through dtheta) then x0 (n) then xN (n). ``solution`` is the solver's OCPSolution.
    """

    X: np.ndarray
    U: np.ndarray
    dX: np.ndarray
    dU: np.ndarray
    solution: OCPSolution


def forward(system, Ts, x0, xN, theta, guess=None) -> OCPSolution:
    """The suite's forward solve with fixed endpoints (as the validation error uses it)."""
    return solve_shortest_path(system, Ts, x0, xN, theta, solver="auto", terminal="fixed", guess=guess)


def differentiate(system, Ts, sol: OCPSolution, x0, xN, theta, dtheta) -> Trajectory:
    """Derivatives of ``sol`` (from :func:`forward` at x0, xN, theta (N, q)); dtheta (N, q, P)."""
    theta = np.ascontiguousarray(theta, dtype=float)
    N = theta.shape[0]
    if sol.solver == "lq":
        dX, dU = _lq_derivatives(lq_solver(system, N, Ts, "fixed"), sol, theta, dtheta)
    else:
        dX, dU = _nlp_derivatives(ipopt_solver(system, N, Ts, "fixed"), sol, x0, xN, theta, dtheta)
    return Trajectory(sol.X, sol.U, dX, dU, sol)


def _split_w(dw, n, m, N):
    """LQ ordering w = [x_0, u_0, ..., x_{N-1}, u_{N-1}, x_N] (rows) -> dX (N+1, n, c), dU (N, m, c)."""
    c = dw.shape[1]
    stages = dw[: N * (n + m)].reshape(N, n + m, c)
    dX = np.concatenate([stages[:, :n], dw[None, N * (n + m) :]], axis=0)
    return dX, stages[:, n:]


def lq_rhs(lq, sol: OCPSolution, theta, dtheta) -> np.ndarray:
    """-dF/ds of the LQ KKT system, rows [w; nu], columns [p (P), x0 (n), xN (n)]."""
    n, m, N = lq.system.n, lq.system.m, lq.N
    nz = n + m
    Z = np.hstack([sol.X[:N], sol.U])  # (N, nz)
    hz = np.einsum("jab,ib->ija", lq.H, Z) + lq.l[None]  # (N, q, nz): dF_w,i / dTheta_ij
    G = np.einsum("ija,ijp->iap", hz, dtheta)  # (N, nz, P)
    P = dtheta.shape[2]
    nw, neq = N * nz + n, n * (N + 2)  # x_0 = x0, N dynamics blocks, x_N = xN
    rhs = np.zeros((nw + neq, P + 2 * n))
    rhs[: N * nz, :P] = -G.reshape(N * nz, P)
    rhs[nw : nw + n, P : P + n] = np.eye(n)  # x_0 - x0 = 0: -dF/dx0 = +I
    rhs[nw + neq - n :, P + n :] = np.eye(n)  # x_N - xN = 0 (terminal fixed)
    return rhs


def _lq_derivatives(lq, sol, theta, dtheta):
    n, m, N = lq.system.n, lq.system.m, lq.N
    dsol = lq.kkt_factor(theta).solve(lq_rhs(lq, sol, theta, dtheta))
    return _split_w(dsol[: N * (n + m) + n], n, m, N)


def nlp_functions(solver):
    """Cached CasADi functions of the solver's NLP: first (w, s) -> (J_g, grad_w f, g), second
    (w, s, y) -> (hess_ww L, d grad_w L / ds) with L = f + y^T g."""
    key = id(solver)
    if key not in _NLP_DERIVS:
        nlp = solver.nlp
        w, s, f, g = nlp["x"], nlp["p"], nlp["f"], nlp["g"]
        y = ca.SX.sym("y", g.shape[0])
        gradL = ca.gradient(f + ca.dot(y, g), w)
        first = ca.Function("nlp_first", [w, s], [ca.jacobian(g, w), ca.gradient(f, w), g, ca.jacobian(g, s)])
        second = ca.Function("nlp_second", [w, s, y], [ca.jacobian(gradL, w), ca.jacobian(gradL, s)])
        _NLP_DERIVS[key] = (solver, first, second)
    return _NLP_DERIVS[key][1:]


def _csc(dm) -> sp.csc_matrix:
    """CasADi DM -> scipy CSC from its compressed-column storage (``DM.sparse()`` goes through Python
    element lists: 1.2 ms per call on sys2, N = 30, about 15 % of a bilevel fit)."""
    spy = dm.sparsity()
    data = np.asarray(dm.nonzeros(), dtype=float)
    return sp.csc_matrix((data, np.asarray(spy.row()), np.asarray(spy.colind())), shape=dm.shape)


def _nlp_derivatives(solver, sol, x0, xN, theta, dtheta):
    system, N = solver.system, solver.N
    n, m, q = system.n, system.m, system.q
    P = dtheta.shape[2]
    w = np.r_[sol.X.ravel(), sol.U.ravel()]
    s = np.r_[np.asarray(x0, float), np.asarray(xN, float), theta.ravel()]
    first, second = nlp_functions(solver)
    ng = solver.n_eq + solver.P * N
    # g_A: every equality, and the inequalities active at the solution
    Jg, gf, g, gs = (_csc(o) for o in first(w, s))
    active = np.ones(ng, bool)
    active[solver.n_eq :] = np.asarray(g.todense()).ravel()[solver.n_eq :] >= -ACTIVE_TOL
    # on a state manifold the end coordinates across it follow from the others (their rows are redundant)
    active[[n * (N + 1) + j for j in coordinates_across(system, xN)]] = False
    rows = np.flatnonzero(active)
    JA = Jg.tocsr()[rows]
    # multipliers: grad f + J_A^T y_A = 0 in the least-squares sense (exact at a KKT point)
    y = np.zeros(ng)
    y[rows] = spla.splu((JA @ JA.T).tocsc()).solve(-(JA @ np.asarray(gf.todense()).ravel()))
    H, Ls = (_csc(o) for o in second(w, s, y))
    gsA = gs.tocsr()[np.flatnonzero(active)]
    K = sp.bmat([[H, JA.T], [JA, None]]).tocsc()
    # dF/ds columns: Theta part chained through dtheta, then x0, xN
    dth = dtheta.reshape(N * q, P)
    rhs_w = np.hstack([Ls[:, 2 * n :] @ dth, Ls[:, : 2 * n].toarray()])
    rhs_g = np.hstack([gsA[:, 2 * n :] @ dth, gsA[:, : 2 * n].toarray()])
    dsol = -spla.splu(K).solve(np.vstack([rhs_w, rhs_g]))
    nX = n * (N + 1)
    dX = dsol[:nX].reshape(N + 1, n, -1)
    dU = dsol[nX : nX + N * m].reshape(N, m, -1)
    return dX, dU
