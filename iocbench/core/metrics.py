"""Scores of an estimate.

validation_error: paper eq. (9). For each demo d, forward-solve the shortest-path problem
with Theta_hat at the demo's stage times and its endpoints (x_d(0), x_d(N)), starting from the demo's
own states and inputs (the solution is near them whenever Theta_hat is good; the solvers fall back to
their cold start when it is not), then
    e_v = 1/D sum_d sqrt( 1/N sum_{k=0}^{N-1} ||x_hat_d(k) - x_d(k)||^2 + ||u_hat_d(k) - u_d(k)||^2 ),
in the units of the states and inputs. A demo whose forward solve fails (status not "ok", e.g.
"not convex" for a Theta_hat without a minimiser) has no score: e_v is NaN and ``reason`` names the
failures; a number is never computed from such a solve.

Partly observed demonstrations (masks ``meta["mask_x"]`` / ``["mask_u"]``, NaN where hidden): the
endpoints of each forward solve are the observed ones, a hidden endpoint component the estimate of
the smoothing front end (:func:`iocbench.core.smoothing.reconstruct`, the same for every method: it
does not depend on Theta_hat), and the sums above run over the observed entries only, the mean over
the samples k < N with at least one observed entry. A demonstration is never solved from a NaN
endpoint (:func:`iocbench.core.ocp.solve_shortest_path` refuses it with a status).

weight_error: max and RMS of |Theta_hat(t) - Theta(t)| over the given times, divided by max |Theta|.

weight_error_scale_free: IOC determines the weights up to a positive factor, so the estimate is first
rescaled onto the truth by the least-squares factor c = max(0, <Theta_hat, Theta> / <Theta_hat,
Theta_hat>) (Frobenius products over the given times), then
    e_sf = max_{i,j} |c Theta_hat_j(t_i) - Theta_j(t_i)| / max |Theta|,
0 for any positive multiple of the truth, whichever weight the method normalised; 1 for an estimate
with no positive part along the truth (c = 0).

trajectory_cost: J(X, U) = sum_{i=0}^{N-1} Theta(t_i) . phi(x_i, u_i), the forward problem's
objective (paper eq. (6)) at a trajectory.

regret: per task d, (J_true(x_hat_d, u_hat_d) - J_true(x*_d, u*_d)) / J_true(x*_d, u*_d), with
(x_hat_d, u_hat_d) the forward solution under Theta_hat between the task's endpoints and (x*_d, u*_d)
the optimal one under the true weights (the noise-free demonstration); the mean over tasks. A task's
regret in [-REGRET_TOL, 0) is the solvers' tolerance and is reported as 0; below -REGRET_TOL the
"optimal" trajectory is not optimal and the regret is NaN with the reason.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from iocbench.core.ocp import solve_shortest_path
from iocbench.core.ocp_solution import OCPSolution

if TYPE_CHECKING:
    from iocbench.core.data import Demonstrations
    from iocbench.system import System


def validation_report(
    system: System, demos: Demonstrations, theta_fn: Callable[[np.ndarray], np.ndarray], solver: str = "auto"
) -> dict[str, Any]:
    """{"error": e_v, "per_demo": (D,), "failed": count, "status": [..], "reason": str, "solutions":
    [OCPSolution | None] (the forward solution of each demo under ``theta_fn``)} for ``theta_fn(t) ->
    (len(t), q)``; error and the failed demos' entries are NaN when a solve failed."""
    from iocbench.core import smoothing

    per, status = np.empty(demos.D), []
    solutions: list[OCPSolution | None] = []
    mx, mu = smoothing.masks(demos)
    partial = not (mx.all() and mu.all())
    ends = demos.x
    if partial:  # hidden endpoint components from the smoother; if it fails they stay NaN (no solve)
        try:
            ends = np.where(mx, demos.x, _estimated_states(system, demos))
        except ValueError:
            ends = np.where(mx, demos.x, np.nan)
    for d in range(demos.D):
        theta = np.asarray(theta_fn(demos.t[d, :-1]), dtype=float)
        if theta.shape != (demos.N, system.q) or not np.all(np.isfinite(theta)):
            per[d] = np.nan
            status.append(f"theta has shape {theta.shape} or is not finite")
            solutions.append(None)
            continue
        start = OCPSolution(ends[d], np.nan_to_num(demos.u[d]), "demonstration", 0, "demonstration")
        sol = solve_shortest_path(system, demos.Ts, ends[d, 0], ends[d, -1], theta, solver=solver, guess=start)
        status.append(sol.status)
        solutions.append(sol)
        if not sol.ok:
            per[d] = np.nan
            continue
        if partial:
            per[d] = _masked_error(sol, demos.x[d], demos.u[d], mx[d], mu[d])
            continue
        dx = sol.X[:-1] - demos.x[d, :-1]
        du = sol.U - demos.u[d]
        per[d] = np.sqrt(np.mean(np.sum(dx**2, axis=1) + np.sum(du**2, axis=1)))
    failed = [f"demo {d}: {s}" for d, s in enumerate(status) if s != "ok"]
    reason = f"{len(failed)} of {demos.D} forward solves failed ({'; '.join(failed)[:200]})" if failed else ""
    error = float(per.mean()) if not failed else float("nan")
    return {
        "error": error,
        "per_demo": per,
        "failed": len(failed),
        "status": status,
        "reason": reason,
        "solutions": solutions,
    }


def _estimated_states(system: System, demos: Demonstrations) -> np.ndarray:
    """The smoothing front end's states (D, N+1, n) of partly observed ``demos`` (module docstring)."""
    from iocbench.core.smoothing import reconstruct

    return reconstruct(system, demos).x


def _masked_error(sol: OCPSolution, x: np.ndarray, u: np.ndarray, mx: np.ndarray, mu: np.ndarray) -> float:
    """One demo's eq. (9) over its observed entries (module docstring); x (N+1, n), u (N, m), masks alike."""
    dx = np.where(mx[:-1], sol.X[:-1] - np.nan_to_num(x[:-1]), 0.0)
    du = np.where(mu, sol.U - np.nan_to_num(u), 0.0)
    seen = mx[:-1].any(axis=1) | mu.any(axis=1)
    if not seen.any():
        return float("nan")
    return float(np.sqrt(np.sum(dx**2) / seen.sum() + np.sum(du**2) / seen.sum()))


def validation_error(
    system: System, demos: Demonstrations, theta_fn: Callable[[np.ndarray], np.ndarray], solver: str = "auto"
) -> float:
    """Paper eq. (9) (see module docstring)."""
    return validation_report(system, demos, theta_fn, solver)["error"]


def weight_error(theta_hat: np.ndarray, theta_true: np.ndarray) -> dict[str, float]:
    """{"max": ..., "rms": ...} of |theta_hat - theta_true| (both (T, q)), relative to max |theta_true|.
    ValueError when every true weight is zero (no scale to be relative to)."""
    theta_hat, theta_true = np.asarray(theta_hat, float), np.asarray(theta_true, float)
    if theta_hat.shape != theta_true.shape:
        raise ValueError(f"theta shapes differ: {theta_hat.shape} vs {theta_true.shape}")
    scale = np.max(np.abs(theta_true)) if theta_true.size else 0.0
    if not scale > 0:
        raise ValueError(
            "field 'theta': every true weight is zero; the weight error (relative to max |theta|) is undefined"
        )
    diff = np.abs(theta_hat - theta_true)
    return {"max": float(diff.max() / scale), "rms": float(np.sqrt(np.mean(diff**2)) / scale)}


def weight_error_scale_free(theta_hat: np.ndarray, theta_true: np.ndarray) -> float:
    """e_sf of the module docstring for ``theta_hat``, ``theta_true`` (both (T, q)); ValueError when
    the shapes differ or every true weight is zero."""
    theta_hat, theta_true = np.asarray(theta_hat, float), np.asarray(theta_true, float)
    if theta_hat.shape != theta_true.shape:
        raise ValueError(f"theta shapes differ: {theta_hat.shape} vs {theta_true.shape}")
    scale = np.max(np.abs(theta_true)) if theta_true.size else 0.0
    if not scale > 0:
        raise ValueError("field 'theta': every true weight is zero; the scale-free weight error is undefined")
    norm2 = float(np.sum(theta_hat**2))
    c = max(0.0, float(np.sum(theta_hat * theta_true)) / norm2) if norm2 > 0 else 0.0
    return float(np.max(np.abs(c * theta_hat - theta_true)) / scale)


_PHI: dict[tuple[Any, int], Any] = {}


def _phi(system: System, N: int) -> Any:
    """phi mapped over N stages, a CasADi Function (X (n, N), U (m, N)) -> (q, N), built once per
    (system, N)."""
    import casadi as ca

    from iocbench.core.discretize import symbols

    key = (system.key(), int(N))
    if key not in _PHI:
        xs, us = symbols(system)
        _PHI[key] = ca.Function("phi", [xs, us], [system.features(xs, us)]).map(int(N))
    return _PHI[key]


def trajectory_cost(system: System, theta: np.ndarray, X: np.ndarray, U: np.ndarray) -> float:
    """J(X, U) = sum_i theta_i . phi(x_i, u_i) for theta (N, q), X (N+1, n), U (N, m)."""
    theta, X, U = np.asarray(theta, float), np.asarray(X, float), np.asarray(U, float)
    N = U.shape[0]
    stage = np.asarray(_phi(system, N)(X[:N].T, U.T), float)  # (q, N)
    return float(np.sum(theta.T * stage))


#: |regret| of a task below which a negative value is the solvers' tolerance (reported as 0)
REGRET_TOL = 1e-8


def regret(
    system: System, demos: Demonstrations, solutions: list[OCPSolution | None], theta_true: np.ndarray
) -> dict[str, Any]:
    """{"regret": mean over tasks, "per_task": (D,), "reason": str} of the module docstring: ``demos``
    the optimal trajectories under the true weights (noise-free), ``solutions`` the forward solution
    (an OCPSolution or None) under the estimate for each, ``theta_true`` (D, N, q) the true weights at
    the demos' stage times. NaN (with the reason) when a solve failed or a cost is not positive."""
    per, why = np.full(demos.D, np.nan), []
    for d in range(demos.D):
        sol = solutions[d] if d < len(solutions) else None
        if sol is None or not sol.ok:
            why.append(f"task {d}: the forward solve under the estimate failed ({getattr(sol, 'status', 'none')})")
            continue
        best = trajectory_cost(system, theta_true[d], demos.x[d], demos.u[d])
        got = trajectory_cost(system, theta_true[d], sol.X, sol.U)
        if not best > 0:
            why.append(f"task {d}: the optimal true cost {best:.3g} is not positive")
            continue
        r = (got - best) / best
        if r < -REGRET_TOL:
            why.append(f"task {d}: regret {r:.3g} < -{REGRET_TOL:g}: the reference trajectory is not optimal")
            continue
        per[d] = max(r, 0.0)
    reason = "; ".join(why)[:300]
    return {"regret": float(per.mean()) if not why else float("nan"), "per_task": per, "reason": reason}
