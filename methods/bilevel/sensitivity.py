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
- NLP path (a fatrop or Ipopt solution) with no inequality constraint active (every g < -1e-8): K is
  the KKT matrix of a stage-wise fixed-end LQ problem (Jin et al.'s auxiliary control system),
  solved for all P + 2n columns, and the demos of one evaluation together (:func:`differentiate_many`), by
  one Riccati sweep (iocbench.core.riccati, O(N n^3) per demo):

      min sum_k 1/2 dz_k^T H_k dz_k + r_k^T dz_k   s.t.  dx_{k+1} = A_k dx_k + B_k du_k,
      dx_0 = D0, dx_N = DN,

  A_k, B_k the Jacobians of the discrete map f at z_k = (x_k, u_k), H_k = sum_j Theta_kj hess phi_j(z_k)
  + hess(lambda_{k+1}^T f)(z_k), r_k = grad phi(z_k)^T dTheta_k (weight columns; zero for the
  endpoint columns), D0 = I for the x0 columns, DN = I for the xN columns (zero elsewhere). The
  costates solve the stationarity conditions lambda_k = grad_x l_k + A_k^T lambda_{k+1} (k = 1..N-1),
  grad_u l_k + B_k^T lambda_{k+1} = 0 (k = 0..N-1), l_k = Theta_k . phi(z_k), by least squares
  (exact at a KKT point), as the multipliers of the same LQ problem with H_k = I, r_k = grad l_k
  and zero ends (a second, one-column sweep). An end the inputs cannot reach in some direction (e.g. a unit quaternion)
  gets the Riccati solve's least-squares answer (see its docstring).
- Otherwise (an active inequality, or a stage whose input Hessian is not positive definite, where
  the Riccati recursion stops): K and dF/ds from CasADi Jacobians of the Ipopt solver's symbolic
  NLP (``IpoptSolver.nlp``, the same problem), the multipliers y by least squares on grad_w L = 0 at
  the solution, inequality constraints with g >= -1e-8 treated as active (strict complementarity
  assumed), one sparse LU solve. On a state manifold (a unit quaternion) the end's rows of the
  coordinates across it (``iocbench.core.manifold.coordinates_across``) are left out, as the fatrop
  solve leaves them out: they are redundant, and K would be singular. The derivative w.r.t. such a
  coordinate of xN is then 0, and the others move xN along the manifold.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from iocbench.core.discretize import discrete_function, symbols
from iocbench.core.manifold import coordinates_across
from iocbench.core.ocp import OCPSolution, ipopt_solver, lq_solver, solve_shortest_path
from iocbench.core.riccati import solve_lq_many

ACTIVE_TOL = 1e-8
_NLP_DERIVS: dict = {}
_STAGE_FUNCS: dict = {}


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
    return differentiate_many(system, Ts, [sol], [x0], [xN], [theta], [dtheta])[0]


def differentiate_many(system, Ts, sols, x0s, xNs, thetas, dthetas) -> list[Trajectory]:
    """:func:`differentiate` for several demos (lists of the same arguments): the Riccati sweeps of
    the demos with the same N and P run batched (one CasADi call, one sweep over the stages)."""
    derivs: list = [None] * len(sols)
    groups: dict = {}
    for d, (sol, theta, dtheta) in enumerate(zip(sols, thetas, dthetas)):
        theta = np.ascontiguousarray(theta, dtype=float)
        if sol.solver == "lq":
            derivs[d] = _lq_derivatives(lq_solver(system, theta.shape[0], Ts, "fixed"), sol, theta, dtheta)
        else:
            groups.setdefault((theta.shape[0], np.shape(dtheta)[2]), []).append(d)
    for (N, _), ds in groups.items():
        got = _riccati_derivatives(system, Ts, [sols[d] for d in ds], [thetas[d] for d in ds], [dthetas[d] for d in ds])
        for d, dv in zip(ds, got):
            if dv is None:
                theta = np.ascontiguousarray(thetas[d], dtype=float)
                dv = _nlp_derivatives(ipopt_solver(system, N, Ts, "fixed"), sols[d], x0s[d], xNs[d], theta, dthetas[d])
            derivs[d] = dv
    return [Trajectory(sol.X, sol.U, dX, dU, sol) for sol, (dX, dU) in zip(sols, derivs)]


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


def stage_functions(system, Ts, count):
    """Cached CasADi functions mapped over ``count`` stages (those of every demo of a batch), per
    (system, Ts, count): first (X (n, count), U (m, count)) -> ([A_k, B_k; d phi/dz] (n+q, count (n+m)),
    g (P, count)); second (X, U, Lambda (n, count) the costates lambda_{k+1}, Theta^T (q, count)) ->
    H_k = hess_z (Theta_k . phi + lambda_{k+1}^T f) (n+m, count (n+m)). One stacked output per call:
    each DM -> numpy conversion costs about 50 us on sys2, N = 30."""
    base = (system.key(), float(Ts))
    if base not in _STAGE_FUNCS:  # the symbolic derivatives, once per (system, Ts)
        xs, us = symbols(system)
        z = ca.vertcat(xs, us)
        f = discrete_function(system, Ts)(xs, us)
        phi = system.features(xs, us)
        lam, th = ca.SX.sym("lam", system.n), ca.SX.sym("theta", system.q)
        jac = ca.vertcat(ca.jacobian(f, z), ca.jacobian(phi, z))
        first = ca.Function("stage_first", [xs, us], [jac, system.constraints(xs, us)])
        hess = ca.hessian(ca.dot(th, phi) + ca.dot(lam, f), z)[0]
        _STAGE_FUNCS[base] = (first, ca.Function("stage_hess", [xs, us, lam, th], [hess]))
    key = (*base, int(count))
    if key not in _STAGE_FUNCS:
        _STAGE_FUNCS[key] = tuple(fn.map(int(count)) for fn in _STAGE_FUNCS[base])
    return _STAGE_FUNCS[key]


def _stages(dm, count) -> np.ndarray:
    """A mapped output (a, count b) -> (count, a, b)."""
    a = np.asarray(dm, dtype=float)
    return a.reshape(a.shape[0], count, -1).transpose(1, 0, 2)


def costates(A, B, grad) -> np.ndarray:
    """lambda_1..lambda_N (D, N, n) by least squares on the stationarity conditions of the module
    docstring for D demos; A (D, N, n, n), B (D, N, n, m), grad (D, N, n+m) = grad_z l_k.

    The least-squares multipliers of min_w 1/2 ||dz||^2 + grad^T dz s.t. the linearised constraints
    (the KKT system with H = I: y = argmin ||grad + C^T y||), by iocbench.core.riccati: no normal
    equations (which square the conditioning), and the minimum-norm nu where the multipliers are not
    unique (a unit quaternion's norm is conserved, so x_N's constraint along it repeats the others and
    the normal matrix is singular). Q_uu = I + B^T P B never fails."""
    D, N, n, m = B.shape
    I = np.broadcast_to(np.eye(n + m), (D, N, n + m, n + m))
    zero = np.zeros((D, n, 1))
    return np.stack([lq.lam[1:, :, 0] for lq in solve_lq_many(A, B, I, grad[..., None], zero, zero)])


def _riccati_derivatives(system, Ts, sols, thetas, dthetas) -> list:
    """[(dX, dU) or None] for demos with the same N and P by one batched Riccati sweep; None for a demo
    with an active inequality or a stage whose Q_uu is not positive definite (the sparse solve's job)."""
    D, (N, q), P = len(sols), np.shape(thetas[0]), np.shape(dthetas[0])[2]
    n, m = system.n, system.m
    first, second = stage_functions(system, Ts, D * N)
    X = np.concatenate([sol.X[:N] for sol in sols]).T  # (n, D N), demo-major
    U = np.concatenate([sol.U for sol in sols]).T
    theta = np.asarray(thetas, dtype=float)  # (D, N, q)
    jac, g = first(X, U)
    active = np.zeros(D, bool)
    if g.numel():
        active = np.any(np.asarray(g).reshape(-1, D, N) >= -ACTIVE_TOL, axis=(0, 2))
    jac = _stages(jac, D * N).reshape(D, N, n + q, n + m)
    A, B, Jphi = jac[..., :n, :n], jac[..., :n, n:], jac[..., n:, :]  # (D, N, n, n), (D, N, n, m), (D, N, q, n+m)
    lam = costates(A, B, np.einsum("dkq,dkqz->dkz", theta, Jphi))
    H = _stages(second(X, U, lam.reshape(D * N, n).T, theta.reshape(D * N, q).T), D * N).reshape(D, N, n + m, n + m)
    c = P + 2 * n
    r = np.zeros((D, N, n + m, c))
    r[..., :P] = Jphi.swapaxes(-1, -2) @ np.asarray(dthetas, dtype=float)
    D0, DN = np.zeros((D, n, c)), np.zeros((D, n, c))
    D0[:, :, P : P + n] = np.eye(n)
    DN[:, :, P + n :] = np.eye(n)
    out = solve_lq_many(A, B, H, r, D0, DN)
    return [None if lq is None or active[d] else (lq.dx, lq.du) for d, lq in enumerate(out)]
