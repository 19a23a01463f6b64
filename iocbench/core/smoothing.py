"""Smoothing front end: the hidden states and inputs of partly observed demonstrations, reconstructed
with the system's dynamics.

Fixed-interval smoothing written as one least-squares problem over the whole trajectory (the batch
form of the Rauch-Tung-Striebel smoother: B. M. Bell, "The iterated Kalman smoother as a Gauss-Newton
method", SIAM J. Optimization 4(3), 1994, eq. (2.1); Rauch, Tung and Striebel, "Maximum likelihood
estimates of linear dynamic systems", AIAA Journal 3(8), 1965). Per demonstration d, with the
observation masks M_x (N+1, n), M_u (N, m) (True = observed) and the observed values y, v:

    min_{X, U}  sum_{M_x} ((X_kj - y_kj) / s_j)^2 + sum_{M_u} ((U_kj - v_kj) / r_j)^2
                + lambda sum_{k, j: U_kj or U_k+1,j hidden} ((U_k+1,j - U_kj) / r_j)^2
    s.t.        X_k+1 = f(X_k, U_k)   (the system's discrete map at the demonstrations' Ts)

Choices the papers leave open (stated here):

- the dynamics are equality constraints (no process noise): the methods assume the same model, and a
  hidden input is then whatever the observed states require through f;
- an unobserved input is modelled as a random walk (the augmented-state model of unknown inputs,
  E. Lourens et al., "An augmented Kalman filter for force identification in structural dynamics",
  Mechanical Systems and Signal Processing 27, 2012): the lambda term, only on steps touching a hidden
  input. Without it the positions alone leave one input sequence per initial velocity;
- the measurement stds s (n,), r (m,) are estimated per channel from the observed samples
  (differences of orders 3 to 6, the smallest estimate: :func:`measurement_std`), floored at :data:`REL_FLOOR` x
  the channel's RMS (noise-free data: the observed samples are then matched to that precision); a
  channel never observed gets its std from the pooled observed ones (only its random-walk term uses it);
- the start is the observed samples interpolated in t (:func:`filled`), U from the observed inputs
  interpolated, 0 where none is; solved by Ipopt (CasADi), one NLP per (system, N, Ts) built once.

Observed entries are replaced by their smoothed values too (the smoother also filters the noise of
what is observed). Shapes: demos x (D, N+1, n), u (D, N, m), t (D, N+1) [s]. A fully observed set is
returned unchanged.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from iocbench.core.discretize import discrete_function

if TYPE_CHECKING:
    from iocbench.core.data import Demonstrations
    from iocbench.system import System

#: the smallest measurement std relative to a channel's RMS (the noise-free limit)
REL_FLOOR = 1e-6
#: the range of log10 lambda the discrepancy principle searches, and its bisection steps
WALK_RANGE = (-6.0, 6.0)
WALK_STEPS = 10
#: the difference orders of the noise estimate (:func:`measurement_std`)
DIFF_ORDERS = (3, 4, 5, 6)
#: normalised third-difference coefficients (as iocbench.core.uncertainty.DIFF3: white noise of variance
#: s^2 gives differences of variance s^2)
DIFF3 = np.array([1.0, -3.0, 3.0, -1.0]) / np.sqrt(20.0)

#: the first pass's walk weight relative to the largest state weight 1 / s^2 (the states decide the inputs)
FIRST_PASS = 1e-6
#: Ipopt statuses taken as converged when the dynamics hold (the least squares is flat at its minimum)
ACCEPTED = ("Solved_To_Acceptable_Level", "Search_Direction_Becomes_Too_Small")
#: Ipopt options of the smoothing NLP: the suite's, with a tolerance the scaled least squares reaches
OPTIONS = {"ipopt.tol": 1e-10, "ipopt.acceptable_tol": 1e-8}

_CACHE: dict[tuple[Any, ...], ca.Function] = {}


def masks(demos: Demonstrations) -> tuple[np.ndarray, np.ndarray]:
    """(mask_x (D, N+1, n), mask_u (D, N, m)) of ``demos``: True = observed (``meta["mask_x"]`` /
    ``["mask_u"]``, absent = all observed); a non-finite value counts as unobserved whatever the mask says."""
    mx = np.asarray(demos.meta.get("mask_x", np.ones(demos.x.shape, bool)), bool) & np.isfinite(demos.x)
    mu = np.asarray(demos.meta.get("mask_u", np.ones(demos.u.shape, bool)), bool) & np.isfinite(demos.u)
    return mx, mu


def fully_observed(demos: Demonstrations) -> bool:
    """Every state and input of ``demos`` observed (and finite)."""
    mx, mu = masks(demos)
    return bool(mx.all() and mu.all())


def masked_difference_variance(y: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Per-channel noise variance (c,) of y (D, K, c) from the normalised third differences whose four
    samples are all observed (``mask``): :func:`iocbench.core.uncertainty.difference_variance` over the
    observed entries (equal to it when all are); 0 for a channel with none."""
    y = np.where(mask, y, np.nan)
    K = y.shape[1] - DIFF3.size + 1
    if K < 1:
        return np.zeros(y.shape[2])
    d = sum(c * y[:, i : K + i] for i, c in enumerate(DIFF3))
    ok = np.isfinite(d)
    n = ok.sum(axis=(0, 1))
    return (np.where(ok, d, 0.0) ** 2).sum(axis=(0, 1)) / np.maximum(n, 1)


def filled(t: np.ndarray, y: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """y (D, K, c) with every unobserved entry (``mask`` False) replaced by the channel's observed
    samples interpolated linearly in t (D, K) [s], held constant outside them; 0 for a channel with no
    observed sample in that demo. Observed entries are unchanged."""
    out = np.where(mask, y, 0.0)
    for d in range(y.shape[0]):
        for j in range(y.shape[2]):
            seen = mask[d, :, j]
            if seen.any() and not seen.all():
                out[d, ~seen, j] = np.interp(t[d, ~seen], t[d, seen], y[d, seen, j])
    return out


def _difference_variance(y: np.ndarray, mask: np.ndarray, k: int) -> np.ndarray:
    """Per-channel mean square (c,) of the k-th differences of y (D, K, c) whose k+1 samples are all
    observed, divided by binom(2k, k) (the variance of a k-th difference of white noise of variance 1);
    +inf for a channel with none."""
    from math import comb

    z = np.where(mask, y, np.nan)
    d = np.diff(z, n=k, axis=1) if z.shape[1] > k else np.full((z.shape[0], 0, z.shape[2]), np.nan)
    ok = np.isfinite(d)
    n = ok.sum(axis=(0, 1))
    ms = (np.where(ok, d, 0.0) ** 2).sum(axis=(0, 1)) / np.maximum(n, 1)
    return np.where(n > 0, ms / comb(2 * k, k), np.inf)


def measurement_std(y: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Per-channel std (c,) of the measurement term (module docstring): the smallest over the orders k
    in DIFF_ORDERS of the k-th-difference noise variance (:func:`_difference_variance`; white noise gives
    sigma^2 at every order, a smooth signal's leak falls with k), its square root floored at
    REL_FLOOR x the observed RMS; a channel never observed: the pooled value."""
    var = np.min([_difference_variance(y, mask, k) for k in DIFF_ORDERS], axis=0)
    seen: np.ndarray = np.asarray(mask.any(axis=(0, 1)), bool)
    rms = np.sqrt(np.array([np.mean(y[..., j][mask[..., j]] ** 2) if seen[j] else 0.0 for j in range(y.shape[2])]))
    pooled_rms = float(np.sqrt(np.mean(rms[seen] ** 2))) if seen.any() else 1.0
    std = np.sqrt(np.where(np.isfinite(var), var, 0.0))
    std = np.maximum(std, REL_FLOOR * np.where(seen, rms, pooled_rms))
    std = np.maximum(std, REL_FLOOR * max(pooled_rms, 1e-300))
    if seen.any() and not seen.all():
        std[~seen] = float(np.sqrt(np.mean(std[seen] ** 2)))
    return std


def _solver(system: System, N: int, Ts: float) -> ca.Function:
    """The smoothing NLP of (system, N, Ts), built once: variables X (n, N+1), U (m, N); parameters the
    observed values and the weights (module docstring)."""
    key = (system.key(), int(N), float(Ts))
    if key in _CACHE:
        return _CACHE[key]
    n, m = system.n, system.m
    f = discrete_function(system, Ts)
    X, U = ca.SX.sym("X", n, N + 1), ca.SX.sym("U", m, N)
    Y, WX = ca.SX.sym("Y", n, N + 1), ca.SX.sym("WX", n, N + 1)
    V, WU = ca.SX.sym("V", m, N), ca.SX.sym("WU", m, N)
    WD = ca.SX.sym("WD", m, max(N - 1, 1))
    J = ca.sum1(ca.sum2(WX * (X - Y) ** 2)) + ca.sum1(ca.sum2(WU * (U - V) ** 2))
    if N > 1:
        J += ca.sum1(ca.sum2(WD[:, : N - 1] * (U[:, 1:] - U[:, :-1]) ** 2))
    F = f.map(N)
    g = ca.vec(X[:, 1:] - F(X[:, :-1], U))
    w = ca.veccat(X, U)
    p = ca.veccat(Y, WX, V, WU, WD)
    from iocbench.core.ocp import ipopt_options

    solver = ca.nlpsol("smoother", "ipopt", {"x": w, "p": p, "f": J, "g": g}, {**ipopt_options(), **OPTIONS})
    _CACHE[key] = solver
    return solver


def smooth_demo(
    system: System,
    Ts: float,
    y: np.ndarray,
    v: np.ndarray,
    mx: np.ndarray,
    mu: np.ndarray,
    weights: tuple[np.ndarray, np.ndarray, np.ndarray],
    start: tuple[np.ndarray, np.ndarray],
) -> tuple[np.ndarray, np.ndarray, str]:
    """One demonstration's (X (N+1, n), U (N, m), status) (module docstring): y (N+1, n), v (N, m) the
    observed values (anything where unobserved), mx, mu their masks, ``weights`` (1 / s^2 (n,),
    1 / r^2 (m,), lambda / r_step^2 (m,)), start (X0, U0) the initial guess."""
    N, n = v.shape[0], y.shape[1]
    m = v.shape[1]
    solver = _solver(system, N, Ts)
    WX = np.where(mx, weights[0], 0.0)
    WU = np.where(mu, weights[1], 0.0)
    hidden = ~mu
    WD = np.where(hidden[1:] | hidden[:-1], weights[2], 0.0) if N > 1 else np.zeros((1, m))
    scale = float(np.max(weights[0]))  # the objective scaled to O(1) weights (Ipopt's tolerances)
    WX, WU, WD = WX / scale, WU / scale, WD / scale
    y0, v0 = np.where(mx, y, 0.0), np.where(mu, v, 0.0)
    p = np.concatenate([a.ravel() for a in (y0, WX, v0, WU, WD)])  # column-major (channels, time) = C order
    x0 = np.concatenate([start[0].ravel(), start[1].ravel()])
    zeros = np.zeros(N * n)
    sol = solver(x0=x0, p=p, lbg=zeros, ubg=zeros)
    stats = solver.stats()
    w = np.asarray(sol["x"], float).ravel()
    X = w[: n * (N + 1)].reshape(N + 1, n)
    U = w[n * (N + 1) :].reshape(N, m)
    status = str(stats.get("return_status"))
    gap = float(np.max(np.abs(np.asarray(sol["g"], float)))) if N else 0.0
    close = gap <= 1e-8 * max(1.0, float(np.max(np.abs(X))))
    if stats.get("success") or (status in ACCEPTED and close):
        status = "ok"
    return X, U, status


def step_std(u: np.ndarray, mu: np.ndarray) -> np.ndarray:
    """Per-channel RMS (m,) of the input steps u_k+1 - u_k (u (D, N, m)) whose two samples are observed;
    NaN for a channel with none."""
    both = mu[:, 1:] & mu[:, :-1]
    du = np.where(both, np.diff(np.where(mu, u, 0.0), axis=1), 0.0)
    n = both.sum(axis=(0, 1))
    return np.where(n > 0, np.sqrt((du**2).sum(axis=(0, 1)) / np.maximum(n, 1)), np.nan)


def reconstruct(system: System, demos: Demonstrations, input_walk: float | None = None) -> Demonstrations:
    """The full-state demonstrations of ``demos`` (module docstring); unchanged when fully observed.

    The random walk's step std r_step (m,): the RMS of the observed input steps; for a channel with no
    observed step, the RMS of the steps of a first pass whose walk weight is FIRST_PASS x the largest
    state weight (the inputs the states alone require). ``input_walk``, lambda: None chooses it by
    the discrepancy principle (:func:`_discrepancy`), a number fixes it. ``meta["smoothing"]``:
    {"status": per demo, "state_std": (n,), "input_std": (m,), "step_std": (m,), "input_walk":
    lambda}; the masks are dropped (every entry is now an estimate). ValueError naming the demo when
    a smoothing NLP fails."""
    if fully_observed(demos):
        return demos
    mx, mu = masks(demos)
    sx, su = measurement_std(demos.x, mx), measurement_std(demos.u, mu)
    start = filled(demos.t, demos.x, mx), filled(demos.t[:, :-1], demos.u, mu)
    rs = step_std(demos.u, mu)
    if np.isnan(rs).any():  # first pass: the states decide the inputs
        walk = np.full(demos.m, FIRST_PASS * float(np.max(1 / sx**2)))
        first = _all(system, demos, mx, mu, (1 / sx**2, 1 / su**2, walk), start)
        start = first[0], first[1]
        rs = np.where(np.isnan(rs), step_std(first[1], np.ones(first[1].shape, bool)), rs)
    rs = np.maximum(rs, REL_FLOOR * max(float(np.nanmax(np.abs(start[1]))) if start[1].size else 0.0, 1e-12))

    def solve(lam: float) -> tuple[np.ndarray, np.ndarray, list[str]]:
        return _all(system, demos, mx, mu, (1 / sx**2, 1 / su**2, lam / rs**2), start)

    if input_walk is None:
        lam, (xs, us, status) = _discrepancy(solve, demos, mx, sx)
    else:
        lam = float(input_walk)
        xs, us, status = solve(lam)
    meta = {k: v for k, v in demos.meta.items() if k not in ("mask_x", "mask_u")}
    meta["smoothing"] = {
        "status": status,
        "state_std": sx.tolist(),
        "input_std": su.tolist(),
        "step_std": rs.tolist(),
        "input_walk": lam,
    }
    return dataclasses.replace(demos, x=xs, u=us, meta=meta)


def _all(system, demos, mx, mu, weights, start) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Every demo smoothed: (X (D, N+1, n), U (D, N, m), statuses); ValueError on a failed one."""
    xs, us, status = np.empty(demos.x.shape), np.empty(demos.u.shape), []
    for d in range(demos.D):
        X, U, st = smooth_demo(
            system, demos.Ts, demos.x[d], demos.u[d], mx[d], mu[d], weights, (start[0][d], start[1][d])
        )
        if st != "ok" or not (np.all(np.isfinite(X)) and np.all(np.isfinite(U))):
            raise ValueError(f"smoothing: demo {d}: the state estimation did not converge ({st})")
        xs[d], us[d] = X, U
        status.append(st)
    return xs, us, status


def _discrepancy(solve, demos, mx, sx) -> tuple[float, tuple[np.ndarray, np.ndarray, list[str]]]:
    """lambda by Morozov's discrepancy principle (V. A. Morozov, "On the solution of functional
    equations by the method of regularization", Soviet Math. Dokl. 7, 1966): the largest lambda (bisection
    in log10 over WALK_RANGE, WALK_STEPS steps) whose mean squared standardised state misfit
    mean_{M_x} ((X - y) / s)^2 is at most 1, i.e. the smoothest inputs that explain the observed states
    to their noise level. Only used when an input is hidden (else lambda has no effect)."""
    lo, hi = WALK_RANGE
    best = None

    def misfit(x) -> float:
        return float(np.mean(((x - demos.x) / sx)[mx] ** 2))

    for _ in range(WALK_STEPS):
        mid = 0.5 * (lo + hi)
        out = solve(10.0**mid)
        if misfit(out[0]) <= 1.0:
            lo, best = mid, (10.0**mid, out)
        else:
            hi = mid
    if best is None:
        return 10.0**lo, solve(10.0**lo)
    return best
