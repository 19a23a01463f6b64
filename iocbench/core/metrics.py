"""Scores of an estimate.

validation_error: paper eq. (9). For each demo d, forward-solve the shortest-path problem
with Theta_hat at the demo's stage times and its endpoints (x_d(0), x_d(N)), starting from the demo's
own states and inputs (the solution is near them whenever Theta_hat is good; the solvers fall back to
their cold start when it is not), then
    e_v = 1/D sum_d sqrt( 1/N sum_{k=0}^{N-1} ||x_hat_d(k) - x_d(k)||^2 + ||u_hat_d(k) - u_d(k)||^2 ),
in the units of the states and inputs. A demo whose forward solve fails (status not "ok", e.g.
"not convex" for a Theta_hat without a minimiser) has no score: e_v is NaN and ``reason`` names the
failures; a number is never computed from such a solve.

weight_error: max and RMS of |Theta_hat(t) - Theta(t)| over the given times, divided by max |Theta|.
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
    """{"error": e_v, "per_demo": (D,), "failed": count, "status": [..], "reason": str} for
    ``theta_fn(t) -> (len(t), q)``; error and the failed demos' entries are NaN when a solve failed."""
    per, status = np.empty(demos.D), []
    for d in range(demos.D):
        theta = np.asarray(theta_fn(demos.t[d, :-1]), dtype=float)
        if theta.shape != (demos.N, system.q) or not np.all(np.isfinite(theta)):
            per[d] = np.nan
            status.append(f"theta has shape {theta.shape} or is not finite")
            continue
        start = OCPSolution(demos.x[d], demos.u[d], "demonstration", 0, "demonstration")
        sol = solve_shortest_path(system, demos.Ts, demos.x[d, 0], demos.x[d, -1], theta, solver=solver, guess=start)
        status.append(sol.status)
        if not sol.ok:
            per[d] = np.nan
            continue
        dx = sol.X[:-1] - demos.x[d, :-1]
        du = sol.U - demos.u[d]
        per[d] = np.sqrt(np.mean(np.sum(dx**2, axis=1) + np.sum(du**2, axis=1)))
    failed = [f"demo {d}: {s}" for d, s in enumerate(status) if s != "ok"]
    reason = f"{len(failed)} of {demos.D} forward solves failed ({'; '.join(failed)[:200]})" if failed else ""
    error = float(per.mean()) if not failed else float("nan")
    return {"error": error, "per_demo": per, "failed": len(failed), "status": status, "reason": reason}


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
