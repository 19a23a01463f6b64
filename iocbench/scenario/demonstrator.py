"""Demonstrator stage (``[demonstrator]``): who produces the demonstrations.

- ``kind = "optimal"`` (default): the generator's open-loop optimum
  (:func:`iocbench.core.generate.generate_demo_pair`);
- ``kind = "mpc"``, ``horizon = k`` (steps): receding horizon of the TRUE cost; at step j the
  forward problem over Theta(t_j .. t_{j+k-1}) from the current state, free terminal state, is solved
  and its first input applied;
- ``kind = "noisy"``, ``actuation_noise = s`` (input units): the optimal demonstrator re-planned at
  every step over the remaining horizon (N + tail - j steps, so s = 0 gives the optimal demonstrations
  by Bellman's principle) and its first input executed with Gaussian noise of std s (clipped to the
  input box); the executed input is recorded.

The closed loop is simulated with the system's discrete map at Ts. Every forward solve is
:func:`iocbench.core.ocp.solve_shortest_path`. The initial states and the observation noise use the
generator's two streams of ``seed`` (so a seed gives the same x0 whatever the demonstrator); the
actuation noise a third. The true weights stay the scoring truth.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from iocbench.core.data import Demonstrations
from iocbench.core.discretize import discrete_function
from iocbench.core.generate import generate_demo_pair, observed_on_manifold
from iocbench.core.ocp import solve_shortest_path
from iocbench.scenario import ScenarioError

KINDS = ("optimal", "mpc", "noisy")
KEYS = {
    "kind": f"one of {list(KINDS)} (default 'optimal')",
    "horizon": "mpc: the receding horizon in steps (integer >= 1)",
    "actuation_noise": "noisy: std of the executed input's noise (input units, >= 0)",
}
#: the keys each kind takes besides ``kind``
KIND_KEYS = {"optimal": (), "mpc": ("horizon",), "noisy": ("actuation_noise",)}


def check(table: dict, system: Any, where: str) -> dict:
    """The ``[demonstrator]`` table validated, with defaults; ScenarioError naming the key and value."""

    def fail(key: str, value: Any, why: str) -> None:
        raise ScenarioError(f"{where}: key 'demonstrator.{key}': value {value!r}: {why}")

    if not isinstance(table, dict):
        raise ScenarioError(f"{where}: key 'demonstrator': value {table!r}: must be a table")
    kind = table.get("kind", "optimal")
    if kind not in KINDS:
        fail("kind", kind, f"choose one of {list(KINDS)}")
    for key in table:
        if key not in KEYS:
            fail(key, table[key], f"unknown key; known: {sorted(KEYS)}")
        if key != "kind" and key not in KIND_KEYS[kind]:
            fail(key, table[key], f"not a key of kind {kind!r} (its keys: {list(KIND_KEYS[kind])})")
    out = {"kind": kind}
    if kind == "mpc":
        h = table.get("horizon")
        if not isinstance(h, int) or isinstance(h, bool) or h < 1:
            fail("horizon", h, "required for kind 'mpc': an integer >= 1 (steps)")
        out["horizon"] = h
    if kind == "noisy":
        s = table.get("actuation_noise")
        if isinstance(s, bool) or not isinstance(s, (int, float)) or not math.isfinite(s) or s < 0:
            fail("actuation_noise", s, "required for kind 'noisy': a number >= 0")
        else:
            out["actuation_noise"] = float(s)
    return out


def closed_loop(
    system: Any, theta_long: np.ndarray, Ts: float, N: int, x0: np.ndarray, spec: dict, rng, solver: str = "auto"
) -> tuple[np.ndarray, np.ndarray]:
    """(X (N+1, n), U (N, m)) of one closed-loop demonstration from x0; ``theta_long`` (>= N + horizon, q)
    the true weights at the fine grid. RuntimeError naming the step when a forward solve fails."""
    f = discrete_function(system, Ts)
    X, U = np.empty((N + 1, system.n)), np.empty((N, system.m))
    X[0] = x0
    s = float(spec.get("actuation_noise", 0.0))
    for j in range(N):
        end = j + int(spec["horizon"]) if spec["kind"] == "mpc" else theta_long.shape[0]
        sol = solve_shortest_path(system, Ts, X[j], None, theta_long[j:end], solver=solver, terminal="free")
        if not sol.ok:
            raise RuntimeError(f"step {j}: forward solve failed: {sol.status}")
        u = sol.U[0] + (s * rng.standard_normal(system.m) if s else 0.0)
        U[j] = np.clip(u, system.u_low_, system.u_high_)
        X[j + 1] = np.asarray(f(X[j], U[j])).reshape(-1)
    return X, U


def generate(
    system: Any,
    profile: Any,
    Ts: float,
    N: int,
    count: int,
    seed: int,
    noise: float,
    spec: dict,
    tail: int | None = None,
    t0: float = 0.0,
    solver: str = "auto",
) -> tuple[Demonstrations, Demonstrations]:
    """(true, observed) demonstrations of ``spec``'s demonstrator: the contract of
    :func:`iocbench.core.generate.generate_demo_pair`, which ``kind = "optimal"`` is."""
    if spec.get("kind", "optimal") == "optimal":
        return generate_demo_pair(system, profile, Ts, N, count, seed, noise, tail, t0, solver)
    tail = N if tail is None else int(tail)
    rng_x0, rng_noise, rng_act = (np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(3))
    extra = int(spec["horizon"]) if spec["kind"] == "mpc" else tail
    theta_long = system.true_theta(profile, t0 + Ts * np.arange(N + extra))
    low, high = np.asarray(system.x0_low, float), np.asarray(system.x0_high, float)
    X, U = np.empty((count, N + 1, system.n)), np.empty((count, N, system.m))
    for d in range(count):
        x0 = rng_x0.uniform(low, high)
        try:
            X[d], U[d] = closed_loop(system, theta_long, Ts, N, x0, spec, rng_act, solver)
        except RuntimeError as exc:
            raise RuntimeError(f"demo {d} (seed {seed!r}, system {system.name}, demonstrator {spec}): {exc}") from None
    demos = Demonstrations(
        X,
        U,
        np.tile(t0 + Ts * np.arange(N + 1), (count, 1)),
        tuple(system.state_names),
        tuple(system.input_names),
        float(Ts),
        np.tile(theta_long[:N], (count, 1, 1)),
        tuple(system.weight_names),
        {"system": system.name, "seed": seed, "noise": 0.0, "tail": tail, "demonstrator": dict(spec)},
    )
    return demos, observed_on_manifold(system, demos.with_noise(noise, rng_noise))
