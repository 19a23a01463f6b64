"""Stage-wise shortest-path NLP (paper eq. (6)) solved by fatrop, the structure-exploiting interior-point
solver shipped with CasADi (Vanroye, Sathya, De Schutter, Decré, "FATROP: a fast constrained optimal
control problem solver for robot trajectory optimization and control", IROS 2023).

The same problem as :class:`iocbench.core.ocp.IpoptSolver`, written so that fatrop's automatic structure
detection (``structure_detection="auto"``) finds the optimal-control stages:

    w = [x_0, u_0, x_1, u_1, ..., x_{N-1}, u_{N-1}, x_N]                 (stage-wise ordering)
    g = [x_0 - x0, x_1 - f(x_0, u_0), g(x_0, u_0), x_2 - f(x_1, u_1), g(x_1, u_1), ..., x_N - xN]

with the gap-closing rows written x_{k+1} - f(x_k, u_k) (fatrop requires the +I on x_{k+1}) and the
``equality`` flags marking x_0 = x0, the dynamics and x_N = xN (terminal "fixed") as equalities and the
known constraints g <= 0 as inequalities. Each KKT system is then solved by a Riccati recursion,
O(N (n + m)^3) per iteration instead of a general sparse factorisation. Tolerances match the Ipopt
path (:data:`iocbench.core.ocp.IPOPT_OPTIONS`: tol 1e-12, 500 iterations; fatrop has no "acceptable" level).
Fixed end: fatrop's Riccati recursion needs the constraint Jacobian to have full rank (LICQ); a system
with a direction no input reaches violates it at every point, and fatrop then loops in its inertia
correction instead of failing. Two cases:
- A system on a manifold (``System.project_observed`` overridden, e.g. a unit quaternion, whose norm
  the attitude dynamics keep): the manifold's normal directions at xN are out of reach of every input
  (:func:`iocbench.core.manifold.normal_directions`). The solve constrains only n - r of x_N's
  coordinates: it leaves out the r coordinates that carry those directions most
  (:func:`iocbench.core.manifold.coordinates_across`; at most :data:`MAX_DROPPED`). The dynamics
  carry the left-out ones (a unit quaternion's largest component follows from its norm), so the
  solution is the fixed-end one when it reaches them anyway: it counts as a success only if
  |x_N - xN| <= :data:`END_ATOL` (1 + max |xN|) in every coordinate; otherwise (an end off the
  manifold, which no trajectory reaches) the status is "fatrop: end missed ...".
- Any other system: before the solve the reachable end directions along the start are found from
  the reachability matrix R = [Phi_{N,1} B_0, ..., B_{N-1}] (n, N m) of the linearisation (A_k, B_k
  the Jacobians of f along the start, Phi_{N,k} = A_{N-1} ... A_k): the left singular vectors V_r of R
  whose singular value exceeds :data:`REACH_RTOL` times max_k ||B_k|| (the reach of one step; R's
  largest singular value would grow with unstable modes; :mod:`iocbench.core.reach`). All n: every
  coordinate of x_N is fixed. r < n, at most :data:`MAX_DROPPED` directions short (a quaternion norm
  that plain RK4 keeps): the n - r coordinates that carry the unreachable directions most are left
  out (QR with column pivoting, as for a manifold), so that only the reachable part is held, and the
  solve counts as a success only if it reaches xN anyway (|x_N - xN| <= END_ATOL (1 + max |xN|));
  else "fatrop: end missed ...". (A rotated constraint V_r^T (x_N - xN) = 0 hung fatrop: the
  direction found along the straight line is a little off the one at the solution, and that
  component keeps the rows nearly dependent.) More directions short:
  "fatrop: end not reachable in every direction", without calling fatrop. Measured ratio at the
  straight-line start and at the solution: >= 0.38 on sys1, sys2, spring1 and the damped pendulum
  (N = 20 to 120); 0.05 to 0.13 at the demos of the robot arm and the cart-pole (N = 20 to 60: states
  of different units); lower on the explicit-Euler quadrotor of the tests, whose quaternion norm
  changes only at second order in the rates (``tests/plugins/quadrotor_euler.py``).
- A weakly reachable direction (that Euler quadrotor) passes the test but made fatrop never return
  from the straight line for some of its demonstrations' endpoints: with fatrop's default ``linsol_lu_fact_tol`` of
  1e-5 the end rows are eliminated through a tiny pivot and the inertia correction, which has no upper
  limit, diverges. :data:`FATROP_OPTIONS` sets 1e-4 (with it those solves converge to the demo;
  ``python -m benchmarks.bench_structured``), and every call runs under a wall-time bound
  (:data:`iocbench.core.solvebounds.FATROP_WALL_TIME`, lowered to FATROP_TYPICAL_FACTOR times the
  slowest call the solver returned from, at least FATROP_MIN_WALL_TIME;
  :mod:`iocbench.core.bounded_call`): a call past it is abandoned with the status "fatrop: no result
  within ...", and no cold run follows.
In every failure the caller goes on to Ipopt, which regularises the Jacobian, so every failure status
is Ipopt's.
Choices not in the paper: the default initial guess is the straight line x0 -> xN with u = 0 (as for
Ipopt); the NLP is expanded to SX so every derivative is one flat SX expression.
Warm starts: from a caller's guess (a previous solution at nearby weights, or the demonstration
itself) fatrop needs 2-5 iterations where the straight line needs 11-28 (quadrotor, N = 50); but
from a start that is exactly a KKT point (primal, with or without its multipliers; e.g. a noise-free
demonstration at exact weights) fatrop 1.1.8 takes zero steps until max_iter (sys2). So a guess is
nudged by :data:`WARM_NUDGE` relative (a fixed pseudo-random draw) before the run: from the nudged
optimum it converges in 1-3 iterations. Measured from demonstrations (clean and with noise 1e-2) at
weights off by a relative 0, 1e-3, 0.1 and 0.3, 6 demos each, on sys2 (N = 30, 50), the damped
pendulum, the quadrotor, the rocket, the cart-pole and the robot arm: 336 of 336 warm runs succeeded,
in at most 5 iterations (``python -m benchmarks.warm_starts``). A warm run that fails is followed by a
cold one.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from iocbench.core.bounded_call import call_bounded
from iocbench.core.discretize import discrete_function, symbols
from iocbench.core.manifold import coordinates_across
from iocbench.core.ocp_solution import OCPSolution, start_point
from iocbench.core.reach import REACH_RTOL, unreachable_coordinates
from iocbench.core.solvebounds import FATROP_MIN_WALL_TIME, FATROP_TYPICAL_FACTOR, FATROP_WALL_TIME, start_screen

if TYPE_CHECKING:
    from iocbench.system import System

#: fatrop's own options (the ``fatrop`` dict of ``nlpsol``): tolerances of the Ipopt path, silent;
#: ``linsol_lu_fact_tol`` (fatrop's default 1e-5) is the pivot below which the LU factorisation of a
#: stage's equality rows counts a row as dependent and hands it on to the stage before: at 1e-5 a
#: weakly reachable end direction (the quaternion norm of an explicit-Euler quadrotor) is eliminated
#: through a tiny pivot and the inertia correction never ends (module docstring)
FATROP_OPTIONS = {"tol": 1e-12, "max_iter": 500, "print_level": 0, "linsol_lu_fact_tol": 1e-4}
#: relative size of the fixed pseudo-random nudge a caller's guess gets before fatrop starts from it
WARM_NUDGE = 1e-8
#: at most this many end coordinates or directions are left out of a fixed-end solve (a quaternion's norm: 1)
MAX_DROPPED = 2
#: status prefix of a fatrop call abandoned after FATROP_WALL_TIME (iocbench.core.bounded_call)
TIMED_OUT = "fatrop: no result within"
#: a solve with end coordinates left out succeeds only if it reaches them anyway, to this tolerance
#: (relative to 1 + max |xN|; Ipopt's tolerance is 1e-12)
END_ATOL = 1e-9


def available() -> bool:
    """True when this CasADi build ships the fatrop plugin."""
    try:
        return bool(ca.has_nlpsol("fatrop"))
    except Exception:  # noqa: BLE001 - a broken plugin loader means "not available"
        return False


class FatropSolver:
    """The stage-wise NLP of the module docstring; parameters x0, xN, Theta (q, N).

    Use :func:`iocbench.core.ocp.fatrop_solver` (cached per system, N, Ts, terminal).
    """

    def __init__(self, system: System, N: int, Ts: float, terminal: str) -> None:
        self.system, self.N, self.Ts, self.terminal = system, N, Ts, terminal
        n, m, q = system.n, system.m, system.q
        f = discrete_function(system, Ts)
        xs, us = symbols(system)
        phi = ca.Function("phi", [xs, us], [system.features(xs, us)])
        gfun = ca.Function("g", [xs, us], [system.constraints(xs, us)])
        self.P = P = gfun.size1_out(0)
        x0, xN, Th = ca.SX.sym("x0", n), ca.SX.sym("xN", n), ca.SX.sym("Theta", q, N)
        X = [ca.SX.sym(f"x_{k}", n) for k in range(N + 1)]
        U = [ca.SX.sym(f"u_{k}", m) for k in range(N)]
        w: list[ca.SX] = []
        g = [X[0] - x0]
        eq = [True] * n
        ineq_rows: list[np.ndarray] = []
        cost: ca.SX | int = 0
        for k in range(N):
            w += [X[k], U[k]]
            g.append(X[k + 1] - f(X[k], U[k]))
            eq += [True] * n
            if P:
                ineq_rows.append(len(eq) + np.arange(P))
                g.append(gfun(X[k], U[k]))
                eq += [False] * P
            cost += ca.dot(Th[:, k], phi(X[k], U[k]))
        w.append(X[N])
        self._ineq = np.concatenate(ineq_rows) if ineq_rows else np.zeros(0, int)
        # the NLP without its terminal rows; _variant adds x_N[rows] = xN[rows] for the rows a solve keeps
        self._parts = (ca.vertcat(*w), ca.vertcat(x0, xN, ca.vec(Th)), cost, g, eq, X[N], xN)
        self._variants: dict[tuple[int, ...], tuple[Any, np.ndarray, np.ndarray]] = {}
        self._slowest = 0.0  # [s] the slowest fatrop call that returned (sets the wall-time limit)
        self._reachable: dict[bytes, tuple[int, ...]] = {}  # start (X, U) bytes -> end coordinates left out
        xu = ca.vertcat(xs, us)
        jac = ca.Function("AB", [xs, us], [ca.jacobian(f(xs, us), xu)])
        self._AB = jac.map(N)
        self._f, self._jac = f, jac  # one stage: the start screen (iocbench.core.solvebounds)

    def _variant(self, rows: tuple[int, ...]) -> tuple[Any, np.ndarray, np.ndarray]:
        """(nlpsol, lbg, ubg) of the NLP whose end keeps x_N[rows] = xN[rows] (built once per rows)."""
        if rows not in self._variants:
            w, p, cost, g, eq, x_end, xN = self._parts
            g, eq = list(g), list(eq)
            if rows:
                idx = list(rows)
                g.append(x_end[idx] - xN[idx])
                eq += [True] * len(idx)
            eq_arr = np.array(eq)
            opts: dict[str, Any] = {  # values of several types (nlpsol's stub takes its generic type)
                "structure_detection": "auto",
                "equality": eq,
                "expand": True,
                "print_time": False,
                "fatrop": dict(FATROP_OPTIONS),
            }
            solver = ca.nlpsol("spp_fatrop", "fatrop", {"x": w, "p": p, "f": cost, "g": ca.vertcat(*g)}, opts)
            self._variants[rows] = (solver, np.where(eq_arr, 0.0, -np.inf), np.zeros(eq_arr.size))
        return self._variants[rows]

    def _jacobians(self, X: np.ndarray, U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Stage Jacobians A (N, n, n), B (N, n, m) of f along X (N+1, n), U (N, m)."""
        n, N = self.system.n, self.N
        AB = np.asarray(self._AB(X[:N].T, U.T)).reshape(n, N, -1)  # (n, N, n + m)
        return np.moveaxis(AB[:, :, :n], 1, 0), np.moveaxis(AB[:, :, n:], 1, 0)

    def end_constraint(self, X: np.ndarray, U: np.ndarray, xN: np.ndarray) -> tuple[int, ...] | None:
        """The coordinates of x_N a fixed-end solve holds (module docstring), or None (Ipopt).

        A system on a manifold: every coordinate but those that carry the manifold's normal directions
        at xN most. Otherwise every coordinate but those that carry the end directions no input
        reaches along the guess X (N+1, n), U (N, m) most
        (:func:`iocbench.core.reach.unreachable_coordinates`, threshold :data:`REACH_RTOL`). At most
        :data:`MAX_DROPPED` left out, else None.
        """
        n = self.system.n
        across = coordinates_across(self.system, xN)
        if not across:
            key = np.concatenate([X.ravel(), U.ravel()]).tobytes()
            if key not in self._reachable:  # the same start recurs: an IOC fit solves one end at many weights
                if len(self._reachable) >= 64:
                    self._reachable.pop(next(iter(self._reachable)))
                self._reachable[key] = unreachable_coordinates(*self._jacobians(X, U), REACH_RTOL)
            across = self._reachable[key]
        return tuple(i for i in range(n) if i not in across) if len(across) <= MAX_DROPPED else None

    def end_rows(self, X: np.ndarray, U: np.ndarray, xN: np.ndarray) -> tuple[int, ...] | None:
        """Alias of :meth:`end_constraint` (the name of earlier versions)."""
        return self.end_constraint(X, U, xN)

    def _pack(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        """(X (N+1, n), U (N, m)) -> w in stage-wise order."""
        stages = np.hstack([X[: self.N], U]).ravel()
        return np.r_[stages, X[self.N]]

    def _unpack(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n, m, N = self.system.n, self.system.m, self.N
        stages = w[: N * (n + m)].reshape(N, n + m)
        return np.vstack([stages[:, :n], w[None, N * (n + m) :]]), stages[:, n:].copy()

    def solve(
        self, x0: ArrayLike, xN: ArrayLike | None, theta: ArrayLike, guess: OCPSolution | None = None
    ) -> OCPSolution:
        """OCPSolution (solver "fatrop") at x0 (n,), xN (n,) or None (free end), theta (N, q).

        With a ``guess`` (a previous solution, or any trajectory near the optimum): first from the guess
        (nudged, module docstring); then, unless that succeeded, cold from the straight line.
        ``iterations`` counts both.
        """
        m, N = self.system.m, self.N
        x0 = np.asarray(x0, float)
        xN = x0 if xN is None else np.asarray(xN, float)
        theta = np.asarray(theta, float).reshape(N, self.system.q)
        spent = 0
        if guess is not None:
            warm = self._solve_from(x0, xN, theta, guess.X, guess.U, warm=True)
            if warm.ok or warm.status.startswith(TIMED_OUT):
                return warm
            spent = warm.iterations
        cold = self._solve_from(x0, xN, theta, *start_point(x0, xN, N, m, None), warm=False)
        cold.iterations += spent
        return cold

    def _solve_from(
        self, x0: np.ndarray, xN: np.ndarray, theta: np.ndarray, X0: np.ndarray, U0: np.ndarray, warm: bool
    ) -> OCPSolution:
        """One fatrop run from X0 (N+1, n), U0 (N, m); a ``warm`` start is moved by WARM_NUDGE first."""
        n, m, N = self.system.n, self.system.m, self.N
        # the first stage: an overflowing parameter shows at any stage (two CasADi calls per solve)
        why = start_screen(np.asarray(self._f(X0[0], U0[0])).ravel() - X0[1], np.asarray(self._jac(X0[0], U0[0])))
        if why is not None:  # fatrop loops on such a start instead of returning (iocbench.core.solvebounds)
            nan = (np.full((N + 1, n), np.nan), np.full((N, m), np.nan))
            return OCPSolution(*nan, f"fatrop: not started: {why}", 0, "fatrop")
        rows = self.end_constraint(X0, U0, xN) if self.terminal == "fixed" else ()
        if rows is None:
            nan = (np.full((N + 1, n), np.nan), np.full((N, m), np.nan))
            return OCPSolution(*nan, "fatrop: end not reachable in every direction", 0, "fatrop")
        solver, lbg, ubg = self._variant(rows)
        p = np.r_[x0, xN, theta.T.ravel(order="F")]
        w0 = self._pack(X0, U0)
        if warm:  # fatrop 1.1.8 takes zero steps from an exact KKT point (module docstring)
            w0 = w0 + WARM_NUDGE * (1.0 + np.abs(w0)) * np.random.default_rng(0).standard_normal(w0.size)
        limit = FATROP_WALL_TIME
        if self._slowest > 0:
            limit = min(limit, max(FATROP_MIN_WALL_TIME, FATROP_TYPICAL_FACTOR * self._slowest))
        started = time.perf_counter()
        try:
            done, res = call_bounded(lambda: solver(x0=w0, p=p, lbg=lbg, ubg=ubg), limit, keep=solver)
        except RuntimeError as exc:  # fatrop raises on, e.g., a non-finite function value
            failed = np.full((N + 1, n), np.nan), np.full((N, m), np.nan)
            return OCPSolution(*failed, f"fatrop error: {exc}", 0, "fatrop")
        if not done:  # the abandoned solver object is never called again: a new one is built next time
            self._variants.pop(rows, None)
            failed = np.full((N + 1, n), np.nan), np.full((N, m), np.nan)
            return OCPSolution(*failed, f"{TIMED_OUT} {limit:g} s (abandoned)", 0, "fatrop")
        self._slowest = max(self._slowest, time.perf_counter() - started)
        stats = solver.stats()
        w = np.asarray(res["x"]).ravel()
        X, U = self._unpack(w)
        lam = np.asarray(res["lam_g"]).ravel()[self._ineq].reshape(N, self.P) if self.P else None
        ok = bool(stats.get("success", False)) and np.all(np.isfinite(w))
        status = "ok" if ok else f"fatrop: {stats.get('return_status', 'failed')}"
        if ok and self.terminal == "fixed" and len(rows) < n:
            missed = np.abs(X[N] - xN).max()
            if not missed <= END_ATOL * (1.0 + np.abs(xN).max()):
                status = f"fatrop: end missed by {missed:.1e} in the directions no input reaches"
        return OCPSolution(X, U, status, int(stats.get("iter_count", -1)), "fatrop", lam)
