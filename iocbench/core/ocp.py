"""Forward optimal control: the shortest-path problem (paper eq. (6)).

    min_{X, U} sum_{i=0}^{N-1} Theta_i . phi(x_i, u_i)
    s.t. x_{i+1} = f(x_i, u_i), g(x_i, u_i) <= 0, x_0 = x0, x_N = xN   (x_N free if terminal="free")

Theta_i = Theta(t_i) is time-varying (N, q). Three solvers, each built once per (system, N, Ts,
terminal) and reused across calls:
- :class:`IpoptSolver`: CasADi + Ipopt, multiple shooting, any system and constraints;
- :class:`iocbench.core.fatrop_ocp.FatropSolver`: the same NLP written stage-wise and solved by fatrop
  (a Riccati recursion per interior-point iteration); the default for nonlinear problems (on a state
  manifold too, e.g. a unit quaternion), with Ipopt as the fallback whenever fatrop does not report
  success;
- :class:`LQSolver`: exact sparse KKT solve for affine dynamics and quadratic features with no active
  constraints (the caller falls back to Ipopt when the unconstrained solution violates g <= 0).
  A stationary point of the KKT system is a minimiser only if the reduced Hessian (the stage
  Hessians projected on the null space of the dynamics and endpoint constraints) is positive
  definite (second-order sufficiency); otherwise the status is ``"not convex"`` and no solver
  reports it as ``"ok"`` (Ipopt would run off to an unbounded "solution").
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any, TypeVar

import casadi as ca
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import ArrayLike

from iocbench.core.discretize import discrete_function, symbols
from iocbench.core.fatrop_ocp import FatropSolver, available
from iocbench.core.ocp_solution import OCPSolution, start_point
from iocbench.core.solvebounds import MAX_WALL_TIME

if TYPE_CHECKING:
    from iocbench.system import System

#: Ipopt settings every NLP of the suite uses (tight tolerances, silent); see :func:`ipopt_options`
IPOPT_OPTIONS: dict[str, Any] = {
    "ipopt.tol": 1e-12,
    "ipopt.acceptable_tol": 1e-9,
    "ipopt.max_iter": 500,
    "ipopt.max_wall_time": MAX_WALL_TIME,  # iocbench.core.solvebounds: no solve runs for ever
    "ipopt.print_level": 0,
    "ipopt.sb": "yes",
    "print_time": False,
    # a trial step whose dynamics overflow (Inf) is rejected by Ipopt's line search, which then backtracks;
    # CasADi would print a warning for each one (over a hundred in a robotics study run)
    "show_eval_warnings": False,
}


def ipopt_options(max_iter: int | None = None) -> dict[str, Any]:
    """CasADi ``nlpsol`` options for Ipopt: :data:`IPOPT_OPTIONS`, with ``max_iter`` if given."""
    return {**IPOPT_OPTIONS, **({"ipopt.max_iter": int(max_iter)} if max_iter is not None else {})}


#: (solver class name, system key, N, Ts, terminal) -> the solver ("not LQ", ...) -> None
_CACHE: dict[tuple[Any, ...], Any] = {}

_Solver = TypeVar("_Solver", "IpoptSolver", "LQSolver", FatropSolver)


def _cached(cls: type[_Solver], system: System, N: int, Ts: float, terminal: str) -> _Solver:
    if N < 1:
        raise ValueError(f"N={N!r} must be >= 1")
    if terminal not in ("fixed", "free"):
        raise ValueError(f"terminal={terminal!r}: choose 'fixed' or 'free'")
    key = (cls.__name__, system.key(), int(N), float(Ts), terminal)
    if key not in _CACHE:
        _CACHE[key] = cls(system, int(N), float(Ts), terminal)
    return _CACHE[key]


class IpoptSolver:
    """Multiple-shooting NLP; parameters x0, xN, Theta (q, N). Use :func:`ipopt_solver` (cached)."""

    def __init__(self, system: System, N: int, Ts: float, terminal: str) -> None:
        self.system, self.N, self.Ts, self.terminal = system, N, Ts, terminal
        n, m, q = system.n, system.m, system.q
        f = discrete_function(system, Ts)
        xs, us = symbols(system)
        phi = ca.Function("phi", [xs, us], [system.features(xs, us)])
        gfun = ca.Function("g", [xs, us], [system.constraints(xs, us)])
        self.P = gfun.size1_out(0)
        X = ca.SX.sym("X", n, N + 1)
        U = ca.SX.sym("U", m, N)
        x0, xN, Th = ca.SX.sym("x0", n), ca.SX.sym("xN", n), ca.SX.sym("Theta", q, N)
        stage = phi.map(N)(X[:, :N], U)  # (q, N)
        cost = ca.sum2(ca.sum1(Th * stage))
        cons = [X[:, 0] - x0, ca.vec(f.map(N)(X[:, :N], U) - X[:, 1:])]
        if terminal == "fixed":
            cons.append(X[:, N] - xN)
        n_eq = sum(c.shape[0] for c in cons)
        if self.P:
            cons.append(ca.vec(gfun.map(N)(X[:, :N], U)))
        w = ca.vertcat(ca.vec(X), ca.vec(U))
        self.n_eq = n_eq
        self.lbg = np.r_[np.zeros(n_eq), np.full(self.P * N, -np.inf)]
        self.ubg = np.zeros(n_eq + self.P * N)
        nlp = {"x": w, "p": ca.vertcat(x0, xN, ca.vec(Th)), "f": cost, "g": ca.vertcat(*cons)}
        self.nlp = nlp  # the symbolic NLP, kept for parametric sensitivities of the solution
        self.solver = ca.nlpsol("spp", "ipopt", nlp, IPOPT_OPTIONS)

    def solve(
        self, x0: ArrayLike, xN: ArrayLike | None, theta: ArrayLike, guess: OCPSolution | None = None
    ) -> OCPSolution:
        n, m, N = self.system.n, self.system.m, self.N
        x0 = np.asarray(x0, float)
        xN = x0 if xN is None else np.asarray(xN, float)
        theta = np.asarray(theta, float).reshape(N, self.system.q)
        X0, U0 = start_point(x0, xN, N, m, guess)
        p = np.r_[x0, xN, theta.T.ravel(order="F")]
        res = self.solver(x0=np.r_[X0.ravel(), U0.ravel()], p=p, lbg=self.lbg, ubg=self.ubg)
        stats = self.solver.stats()
        w = np.asarray(res["x"]).ravel()
        X = w[: n * (N + 1)].reshape(N + 1, n)
        U = w[n * (N + 1) :].reshape(N, m)
        lam = np.asarray(res["lam_g"]).ravel()[self.n_eq :].reshape(N, self.P) if self.P else None
        status = "ok" if stats["success"] else str(stats["return_status"])
        return OCPSolution(X, U, status, int(stats.get("iter_count", -1)), "ipopt", lam)


class LQSolver:
    """Exact solve for affine f(x, u) = A x + B u + c and quadratic phi, via one sparse KKT system.

    phi_j(z) = 1/2 z^T H_j z + l_j^T z + c_j with z = (x, u); the stage Hessian is sum_j Theta_ij H_j.
    Raises ValueError at construction when the system is not linear-quadratic.
    """

    _factor_key: bytes | None  # the theta whose KKT matrix _factor factorises
    _factor: spla.SuperLU | None
    _convex_key: bytes | None  # the theta _convex was computed at
    _convex: bool

    def __init__(self, system: System, N: int, Ts: float, terminal: str) -> None:
        self.system, self.N, self.Ts, self.terminal = system, N, Ts, terminal
        xs, us = symbols(system)
        z = ca.vertcat(xs, us)
        fx = discrete_function(system, Ts)(xs, us)
        phi = system.features(xs, us)
        if not ca.is_linear(fx, z):
            raise ValueError(f"system {system.name!r} is not linear at Ts={Ts}")
        if not all(ca.is_quadratic(phi[j], z) for j in range(phi.shape[0])):
            raise ValueError(f"system {system.name!r} has non-quadratic features")
        zero = np.zeros(z.shape[0])
        ev: Callable[[ca.SX], np.ndarray] = lambda e: np.asarray(ca.Function("e", [z], [e])(zero), dtype=float)
        AB = ev(ca.jacobian(fx, z))
        self.A, self.B, self.c = AB[:, : system.n], AB[:, system.n :], ev(fx).ravel()
        self.H = np.stack([ev(ca.hessian(phi[j], z)[0]) for j in range(system.q)])  # (q, nz, nz)
        self.l = np.stack([ev(ca.gradient(phi[j], z)).ravel() for j in range(system.q)])  # (q, nz)
        g = system.constraints(xs, us)
        self.gfun = ca.Function("g", [xs, us], [g]) if g.shape[0] else None
        self._C, self._factor_key, self._factor = self._constraints(), None, None
        self._Z = self._null_space()
        self._convex_key, self._convex = None, True

    def _null_space(self) -> np.ndarray:
        """Orthonormal basis Z (N(n+m)+n, k) of {w : C w = 0}: the directions the dynamics and the
        endpoint constraints leave free (one per input, minus the terminal constraint)."""
        n, m, N = self.system.n, self.system.m, self.N
        nz = n + m
        # w = S U for x_0 = 0, c = 0: x_{i+1} = A x_i + B u_i
        S = np.zeros((N * nz + n, N * m))
        x = np.zeros((n, N * m))
        for i in range(N):
            S[i * nz : i * nz + n] = x
            S[i * nz + n + np.arange(m), i * m + np.arange(m)] = 1.0
            x = self.A @ x
            x[:, i * m : (i + 1) * m] += self.B
        S[N * nz :] = x
        if self.terminal == "fixed":  # x_N = 0 on the null space: U in null(d x_N / dU)
            _, sv, Vt = np.linalg.svd(x)
            rank = int(np.sum(sv > sv.max(initial=0.0) * max(x.shape) * np.finfo(float).eps))
            S = S @ Vt[rank:].T
        return np.linalg.qr(S)[0] if S.shape[1] else S

    def convex(self, theta: ArrayLike) -> bool:
        """Second-order sufficiency at Theta (N, q): Z^T H Z positive definite (Cholesky succeeds)."""
        key = np.ascontiguousarray(theta, dtype=float).tobytes()
        if key != self._convex_key:
            n, m, N = self.system.n, self.system.m, self.N
            nz, Z = n + m, self._Z
            Hs = np.einsum("ij,jab->iab", np.asarray(theta, float).reshape(N, -1), self.H)
            Zs = Z[: N * nz].reshape(N, nz, -1)
            red = Zs.reshape(N * nz, -1).T @ (Hs @ Zs).reshape(N * nz, -1)
            red = 0.5 * (red + red.T)
            scale = np.abs(np.diagonal(red)).max(initial=0.0)
            try:
                np.linalg.cholesky(red - 1e-12 * scale * np.eye(red.shape[0]))
                ok = scale > 0
            except np.linalg.LinAlgError:
                ok = False
            self._convex_key, self._convex = key, ok
        return self._convex

    def _constraints(self) -> sp.csc_matrix:
        """Equality constraint matrix over w = [x_0, u_0, ..., x_{N-1}, u_{N-1}, x_N] (CSC): x_0 = x0,
        x_{i+1} - A x_i - B u_i = c for every step, x_N = xN when the end is fixed; assembled from
        coordinates in one call (per-step sparse stacking took ~40 ms at N = 60)."""
        n, m, N = self.system.n, self.system.m, self.N
        nz, nw = n + m, N * (n + m) + n
        blk = np.hstack([-np.asarray(self.A, float), -np.asarray(self.B, float), np.eye(n)])  # (n, nz + n)
        br, bc = np.nonzero(blk)
        steps = np.arange(N)[:, None]
        rows = [np.arange(n), (n + steps * n + br).ravel()]
        cols = [np.arange(n), (steps * nz + bc).ravel()]
        vals = [np.ones(n), np.tile(blk[br, bc], N)]
        n_rows = n + N * n
        if self.terminal == "fixed":
            rows.append(n_rows + np.arange(n))
            cols.append(nw - n + np.arange(n))
            vals.append(np.ones(n))
            n_rows += n
        return sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n_rows, nw))

    def _factorize(self, theta: np.ndarray) -> spla.SuperLU:
        key = theta.tobytes()
        if key != self._factor_key:
            n = self.system.n
            Hs = np.einsum("ij,jab->iab", theta, self.H)
            H = sp.block_diag([*Hs, sp.csr_matrix((n, n))])
            C = self._C
            K = sp.bmat([[H, C.T], [C, None]]).tocsc()
            self._factor, self._factor_key = spla.splu(K), key
        assert self._factor is not None  # factorised above for this key (or earlier, with the key)
        return self._factor

    def kkt_factor(self, theta: ArrayLike) -> spla.SuperLU:
        """The (cached) sparse LU factor of the KKT matrix [[H(Theta), C^T], [C, 0]] at theta (N, q).

        Unknowns [w; nu], w = [x_0, u_0, ..., x_{N-1}, u_{N-1}, x_N]; for parametric sensitivities.
        """
        return self._factorize(np.ascontiguousarray(theta, dtype=float).reshape(self.N, self.system.q))

    def solve(
        self, x0: ArrayLike, xN: ArrayLike | None, theta: ArrayLike, guess: OCPSolution | None = None
    ) -> OCPSolution:
        n, m, N = self.system.n, self.system.m, self.N
        theta = np.ascontiguousarray(theta, dtype=float).reshape(N, self.system.q)
        rhs_eq = [np.asarray(x0, float)] + [self.c] * N
        if self.terminal == "fixed":
            rhs_eq.append(np.asarray(xN, float))
        lin = np.r_[(theta @ self.l).ravel(), np.zeros(n)]
        try:
            sol = self._factorize(theta).solve(np.r_[-lin, np.concatenate(rhs_eq)])
        except RuntimeError as exc:  # singular KKT matrix (e.g. Theta not positive)
            return OCPSolution(np.full((N + 1, n), np.nan), np.full((N, m), np.nan), f"singular: {exc}", 0, "lq")
        w = sol[: N * (n + m) + n]
        stages = w[: N * (n + m)].reshape(N, n + m)
        X = np.vstack([stages[:, :n], w[None, N * (n + m) :]])
        U = stages[:, n:]
        status = "ok" if np.all(np.isfinite(w)) else "not finite"
        if status == "ok" and not self.convex(theta):
            status = "not convex"
        if status == "ok" and self.gfun is not None:
            g = np.asarray(self.gfun.map(N)(X[:N].T, U.T))
            if np.any(g > 1e-9):
                status = "constraints active"
        return OCPSolution(X, U, status, 1, "lq")


def ipopt_solver(system: System, N: int, Ts: float, terminal: str = "fixed") -> IpoptSolver:
    return _cached(IpoptSolver, system, N, Ts, terminal)


def lq_solver(system: System, N: int, Ts: float, terminal: str = "fixed") -> LQSolver | None:
    """The cached LQ solver, or None when the system is not linear-quadratic (also cached: the
    symbolic linearity test took about 10 ms per call on a 13-state quadrotor)."""
    key = ("not LQ", system.key(), int(N), float(Ts), terminal)
    if key in _CACHE:
        return None
    try:
        return _cached(LQSolver, system, N, Ts, terminal)
    except ValueError:
        _CACHE[key] = None
        return None


def fatrop_solver(system: System, N: int, Ts: float, terminal: str = "fixed") -> FatropSolver:
    """The cached :class:`iocbench.core.fatrop_ocp.FatropSolver`."""
    return _cached(FatropSolver, system, N, Ts, terminal)


SOLVERS = ("auto", "fatrop", "ipopt", "lq")


#: the status prefix of a forward solve refused because an endpoint is not finite
NONFINITE_ENDPOINT = "non-finite endpoint"


def nonfinite_endpoint(x0: ArrayLike, xN: ArrayLike | None) -> str:
    """ "" if x0 (n,) and xN (n,) (None: free end) are finite, else the status naming the entries."""
    for label, v in (("x0", x0), ("xN", xN)):
        if v is None:
            continue
        v = np.asarray(v, dtype=float).reshape(-1)
        if not np.all(np.isfinite(v)):
            idx = np.flatnonzero(~np.isfinite(v)).tolist()
            return f"{NONFINITE_ENDPOINT}: {label} entries {idx} are not finite (unobserved?); not solved"
    return ""


def solve_shortest_path(
    system: System,
    Ts: float,
    x0: ArrayLike,
    xN: ArrayLike | None,
    theta: ArrayLike,
    solver: str = "auto",
    terminal: str = "fixed",
    guess: OCPSolution | None = None,
) -> OCPSolution:
    """Solve the shortest-path problem; theta (N, q) at the stage times.

    solver: "ipopt", "fatrop", "lq" or "auto": LQ when applicable and its solution satisfies the
    constraints; else fatrop, from ``guess`` (a previous solution, e.g. at nearby weights, or the
    demonstration) and then from the straight line x0 -> xN; Ipopt when fatrop does not
    succeed (so every failure status is Ipopt's), warm-started from ``guess`` or else the LQ solution.
    "fatrop" alone never falls back. A linear-quadratic problem whose reduced Hessian is not positive
    definite returns the LQ solution with status "not convex" (no fallback: it has no minimiser, and
    Ipopt would report an unbounded descent). A non-finite x0 or xN is never handed to a solver: the
    result is NaN with status ``"non-finite endpoint: ..."`` (:func:`nonfinite_endpoint`).
    """
    theta = np.asarray(theta, dtype=float)
    N = theta.shape[0]
    if solver not in SOLVERS:
        raise ValueError(f"solver={solver!r}: choose 'auto', 'fatrop', 'ipopt' or 'lq'")
    bad = nonfinite_endpoint(x0, xN)
    if bad:  # e.g. a hidden state of a partly observed demonstration: no solver is started from NaN
        return OCPSolution(np.full((N + 1, system.n), np.nan), np.full((N, system.m), np.nan), bad, 0, "none")
    if guess is not None and (
        guess.X.shape != (N + 1, system.n) or not np.all(np.isfinite(guess.X)) or not np.all(np.isfinite(guess.U))
    ):
        guess = None  # a guess of another horizon or a failed solve is no start
    if solver in ("auto", "lq"):
        lq = lq_solver(system, N, Ts, terminal)
        if lq is None and solver == "lq":
            raise ValueError(f"system {system.name!r} is not linear-quadratic; use solver='ipopt'")
        if lq is not None:
            sol = lq.solve(x0, xN, theta)
            if sol.ok or solver == "lq" or sol.status == "not convex":
                return sol
            if guess is None:
                guess = sol if np.all(np.isfinite(sol.X)) else None
    if solver in ("auto", "fatrop"):
        if available():
            sol = fatrop_solver(system, N, Ts, terminal).solve(x0, xN, theta, guess)
            if sol.ok or solver == "fatrop":
                return sol
        elif solver == "fatrop":
            raise ValueError("solver='fatrop': this CasADi build has no fatrop plugin; use solver='ipopt'")
    return ipopt_solver(system, N, Ts, terminal).solve(x0, xN, theta, guess)
