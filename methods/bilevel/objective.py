"""The bilevel trajectory-matching objective, its Gauss-Newton gradient and normal matrix.

Parameters x = [p (P model parameters), e_1, ..., e_D] with e_d = (e0_d, eN_d) (2n) when the
endpoints are estimated (absent when fixed to the recorded x_d(0), x_d(N)). The forward problem of
demo d (iocbench.core.ocp, terminal fixed, as the validation error solves it) runs between
x0_d = Pi(e0_d) and xN_d = Pi(eN_d), Pi the system's projection onto its state manifold
(``System.project_observed``: the identity for most systems, the unit norm of a quaternion), and gives
the predicted (X_hat_d, U_hat_d)(p, e_d); the objective is

    F(x) = 1/(D N) sum_d [ sum_{k=1}^{N-1} ||x_hat_dk - x_dk||^2 + sum_{k=0}^{N-1} ||u_hat_dk - u_dk||^2
                           + rho (||e0_d - x_d0||^2 + ||eN_d - x_dN||^2) ]
         + kappa / (T q) sum_{i=1}^{T} ||(Theta_p(t_i) - Theta_0(t_i)) / v||^2

with the recorded (possibly noisy) x_dk, u_dk in their SI units; rho the endpoint prior weight
(rho = 1: the endpoints are observations with the same Gaussian noise as every other sample, so F
is the negative log-likelihood up to scale; with fixed endpoints the rho terms vanish); kappa >= 0
the proximal weight towards the initial estimate Theta_0 at the T distinct training instants t_i,
relative to the normalisation value v. F = ||r(x)||^2 for the stacked residual r; the Jacobian is
exact (:mod:`.sensitivity`, chained through Pi's Jacobian by central differences), so g = J^T r and
M = J^T J are the exact gradient / 2 and the Gauss-Newton Hessian / 2. The prior is on e_d itself, so
it also fixes e_d's component across the manifold, which Pi ignores (M stays nonsingular).

Partial observation (``demos.meta["mask_x"]`` (D, N+1, n), ``["mask_u"]`` (D, N, m), NaN where
unobserved; :func:`iocbench.scenario.capabilities.masks`): every sum above runs over the observed
entries only (the residual keeps just those rows), including the prior terms: an unobserved
component of an endpoint has no prior and is a free decision variable, fitted by the interior
residuals through the dynamics (e.g. the initial velocities when only positions are observed). Its
starting value is ``x_start`` (the method passes the smoothing front end's states,
:mod:`iocbench.core.smoothing`), else the channel's observed samples interpolated linearly in t
(held constant beyond the first / last observed one), 0 for a channel never observed in that demo. Fixed endpoints need
every endpoint entry observed (the method's ``skip`` says so otherwise).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from iocbench.core.manifold import declares_manifold, projection_jacobian
from iocbench.core.smoothing import filled as filled_states
from iocbench.core.smoothing import masks

from .model import WeightModel
from .sensitivity import differentiate_many, forward


@dataclass
class Evaluation:
    """cost F, ok (every forward solve succeeded), status (first failure), solutions per demo."""

    cost: float
    ok: bool
    status: str
    solutions: list = field(default_factory=list)


class TrajectoryObjective:
    """F(x) of the module docstring for recorded demos (Demonstrations) and a WeightModel."""

    def __init__(
        self,
        system,
        demos,
        model: WeightModel,
        estimate_endpoints: bool,
        rho: float,
        kappa: float,
        theta0,
        x_start=None,
    ):
        self.system, self.demos, self.model = system, demos, model
        self.estimate_endpoints, self.rho, self.kappa = bool(estimate_endpoints), float(rho), float(kappa)
        self.t = demos.t[:, :-1]  # (D, N) stage times [s]
        self.t_unique = np.unique(self.t.ravel())
        self.theta0 = np.asarray(theta0, dtype=float)  # (T, q) at t_unique
        self.scale = 1.0 / np.sqrt(demos.D * demos.N)
        self.guess: list = [None] * demos.D  # Ipopt warm starts: the last linearised solutions
        self.mask_x, self.mask_u = masks(demos)  # (D, N+1, n), (D, N, m): True = observed
        # (D, N+1, n), no NaN: observed entries as recorded; hidden ones from x_start (the smoother's
        # states) if given, else interpolated (module docstring)
        fill = filled_states(demos.t, demos.x, self.mask_x) if x_start is None else np.asarray(x_start, float)
        self.x_filled = np.where(self.mask_x, np.nan_to_num(demos.x), fill)
        self.rows = [self._row_mask(d) for d in range(demos.D)]  # per demo: which residual rows are observed

    # -- parameter vector ----------------------------------------------------------------
    @property
    def n_endpoint(self) -> int:
        return 2 * self.system.n if self.estimate_endpoints else 0

    @property
    def size(self) -> int:
        return self.model.size + self.demos.D * self.n_endpoint

    @property
    def n_rows(self) -> int:
        """Rows of the stacked residual r: per demo the observed entries of the N-1 interior states, the
        N inputs (and the 2 endpoints' prior)."""
        return int(sum(int(rows.sum()) for rows in self.rows))

    def _row_mask(self, d: int) -> np.ndarray:
        """Which rows of demo d's full residual [interior states, inputs, (e0, eN)] are observed."""
        mx, mu = self.mask_x[d], self.mask_u[d]
        parts = [mx[1:-1].ravel(), mu.ravel()]
        if self.estimate_endpoints:
            parts += [mx[0], mx[-1]]
        return np.concatenate(parts)

    def initial(self, p0) -> np.ndarray:
        """x0 of the search: p0 and the recorded endpoints (unobserved entries: see the module docstring)."""
        if not self.estimate_endpoints:
            return np.asarray(p0, float).copy()
        ends = np.concatenate([self.x_filled[:, 0], self.x_filled[:, -1]], axis=1).ravel()
        return np.r_[np.asarray(p0, float), ends]

    def raw_endpoints(self, x):
        """(e0 (D, n), eN (D, n)): the endpoint parameters of x (the recorded endpoints when fixed)."""
        if not self.estimate_endpoints:
            return self.demos.x[:, 0], self.demos.x[:, -1]
        n = self.system.n
        e = np.asarray(x[self.model.size :]).reshape(self.demos.D, 2, n)
        return e[:, 0], e[:, 1]

    def endpoints(self, x):
        """(x0 (D, n), xN (D, n)) the forward problems use at x: the endpoint parameters mapped onto the
        system's state manifold (``System.project_observed``; the identity for most systems). An LM step
        moves the parameters in R^n, off a unit quaternion, where no trajectory ends."""
        e0, eN = self.raw_endpoints(x)
        if not self.estimate_endpoints or not declares_manifold(self.system):
            return e0, eN
        return self.system.project_observed(e0), self.system.project_observed(eN)

    def data_square(self) -> float:
        """Mean square of the recorded samples, on the scale of F: 1/(D N) sum ||x_dk||^2 + ||u_dk||^2."""
        dm = self.demos
        xs = np.where(self.mask_x[:, :-1], dm.x[:, :-1], 0.0)
        us = np.where(self.mask_u, dm.u, 0.0)
        return float((np.sum(xs**2) + np.sum(us**2)) / (dm.D * dm.N))

    # -- residual ------------------------------------------------------------------------
    def _demo_residual(self, d, X, U, e0, eN):
        """Demo d's residual; the prior terms on the endpoint parameters e0, eN (n,) as estimated."""
        dm, xf = self.demos, self.x_filled
        parts = [(X[1:-1] - xf[d, 1:-1]).ravel(), (U - np.nan_to_num(dm.u[d])).ravel()]
        if self.estimate_endpoints:
            sr = np.sqrt(self.rho)
            parts += [sr * (e0 - xf[d, 0]), sr * (eN - xf[d, -1])]
        return self.scale * np.concatenate(parts)[self.rows[d]]

    def _prox_residual(self, p):
        if self.kappa == 0:
            return np.zeros(0)
        T, q = self.theta0.shape
        c = np.sqrt(self.kappa / (T * q)) / self.model.value
        return c * (self.model.theta(p, self.t_unique) - self.theta0).ravel()

    def evaluate(self, x) -> Evaluation:
        """Forward-solve every demo at x; cost inf and ok False when one fails."""
        p = np.asarray(x[: self.model.size])
        x0s, xNs = self.endpoints(x)
        e0s, eNs = self.raw_endpoints(x)
        cost, sols = 0.0, []
        for d in range(self.demos.D):
            theta = self.model.theta(p, self.t[d])
            sol = forward(self.system, self.demos.Ts, x0s[d], xNs[d], theta, self.guess[d])
            if not sol.ok:
                return Evaluation(np.inf, False, f"demo {d}: {sol.status}", sols)
            sols.append(sol)
            r = self._demo_residual(d, sol.X, sol.U, e0s[d], eNs[d])
            cost += float(r @ r)
        rp = self._prox_residual(p)
        return Evaluation(cost + float(rp @ rp), True, "ok", sols)

    def _demo_jacobians(self, p, x, sols):
        """[(r_d, J_d, cols)] per demo at x: its residual, its exact Jacobian and the columns of x it
        covers (the demos' sensitivities in one batched call; the endpoint columns chained through the
        projection onto the state manifold)."""
        P, ne, n = self.model.size, self.n_endpoint, self.system.n
        (x0s, xNs), (e0s, eNs) = self.endpoints(x), self.raw_endpoints(x)
        thetas = [self.model.theta(p, self.t[d]) for d in range(len(sols))]
        dthetas = [self.model.jacobian(p, self.t[d]) for d in range(len(sols))]
        trs = differentiate_many(self.system, self.demos.Ts, sols, x0s, xNs, thetas, dthetas)
        on_manifold = ne and declares_manifold(self.system)
        out = []
        for d, (sol, tr) in enumerate(zip(sols, trs)):
            J = np.vstack([tr.dX[1:-1].reshape(-1, P + 2 * n), tr.dU.reshape(-1, P + 2 * n)])
            if on_manifold:
                J[:, P : P + n] = J[:, P : P + n] @ projection_jacobian(self.system, e0s[d])
                J[:, P + n :] = J[:, P + n :] @ projection_jacobian(self.system, eNs[d])
            if ne:
                prior = np.zeros((ne, P + 2 * n))
                prior[:, P:] = np.sqrt(self.rho) * np.eye(ne)
                J, cols = np.vstack([J, prior]), np.r_[np.arange(P), P + d * ne + np.arange(ne)]
            else:
                J, cols = J[:, :P], np.arange(P)
            out.append((self._demo_residual(d, sol.X, sol.U, e0s[d], eNs[d]), self.scale * J[self.rows[d]], cols))
        return out

    def _prox_jacobian(self, p) -> np.ndarray:
        T, q = self.theta0.shape
        c = np.sqrt(self.kappa / (T * q)) / self.model.value
        return c * self.model.jacobian(p, self.t_unique).reshape(T * q, self.model.size)

    def linearize(self, x, ev: Evaluation):
        """g = J^T r (size,), M = J^T J (size, size) at x with the solutions of ``ev`` = evaluate(x).

        Also makes these solutions the warm starts of later forward solves.
        """
        P = self.model.size
        p = np.asarray(x[:P])
        g, M = np.zeros(self.size), np.zeros((self.size, self.size))
        for d, (r, J, cols) in enumerate(self._demo_jacobians(p, x, ev.solutions)):
            g[cols] += J.T @ r
            M[np.ix_(cols, cols)] += J.T @ J
            self.guess[d] = ev.solutions[d]
        if self.kappa:
            rp, Jp = self._prox_residual(p), self._prox_jacobian(p)
            g[:P] += Jp.T @ rp
            M[:P, :P] += Jp.T @ Jp
        return g, M

    def residual_and_jacobian(self, x):
        """The stacked r(x) (F = ||r||^2) and the dense J(x) (for tests). RuntimeError if a solve fails."""
        ev = self.evaluate(x)
        if not ev.ok:
            raise RuntimeError(ev.status)
        P = self.model.size
        p = np.asarray(x[:P])
        rs, Js = [], []
        for r, J, cols in self._demo_jacobians(p, x, ev.solutions):
            full = np.zeros((r.size, self.size))
            full[:, cols] = J
            rs.append(r)
            Js.append(full)
        if self.kappa:
            rs.append(self._prox_residual(p))
            Js.append(np.hstack([self._prox_jacobian(p), np.zeros((rs[-1].size, self.size - P))]))
        return np.concatenate(rs), np.vstack(Js)
