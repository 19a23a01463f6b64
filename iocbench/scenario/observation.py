"""Observation stage (``[observation]``): what of a demonstration the methods see.

Input: the true demonstrations (D, N+1, n) states and (D, N, m) inputs on the grid Ts, and the ones
the generator observed (its iid noise ``noise`` added, or the true ones). Output: the observed
:class:`~iocbench.core.data.Demonstrations`, with ``meta["mask_x"]`` (D, N'+1, n) and
``meta["mask_u"]`` (D, N', m) boolean masks (True = observed); unobserved entries are NaN. The truth
is not changed (the cell scores against it). Applied in this order:

1. ``noise``: a number (std on every channel) or a table {channel name: std} (channels not named get
   0), in the channels' units; replaces the generator's noise (the study's ``noise`` must then be 0);
2. ``outliers = {fraction = f, scale = s}``: each entry, with probability f, gets an extra
   s x Student-t (2 degrees of freedom, heavy-tailed) error;
3. the states are mapped on the system's manifold (``System.project_observed``) when 1. or 2. applied;
4. ``every = k``: every k-th sample is kept, so the grid is Ts' = k Ts with N' = N // k steps (the
   input of a coarse step is the first fine input in it: a zero-order hold that is no longer exact);
5. ``states = [...]``: only these states are observed (default all); ``inputs = false``: no input;
6. ``missing = f``: per demonstration, one contiguous segment of round(f (N'+1)) samples is dropped
   (all its states and inputs), at a uniformly drawn start.

Deterministic in ``rng`` (the cell passes one derived from the demonstrations' seed).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from iocbench.core.data import Demonstrations
from iocbench.scenario import ScenarioError

KEYS = {
    "states": "observed states by name (default: all)",
    "inputs": "true: inputs observed (default); false: not",
    "every": "keep every k-th sample (integer >= 1, default 1)",
    "missing": "fraction of samples dropped in a contiguous segment per demo, 0 <= f < 1 (default 0)",
    "noise": "observation noise std: a number, or a table {channel: std}",
    "outliers": "{fraction = f, scale = s}: heavy-tailed errors on a fraction f of the entries",
}
DEFAULTS: dict[str, Any] = {"inputs": True, "every": 1, "missing": 0.0}
#: degrees of freedom of the outliers' Student-t
OUTLIER_DOF = 2.0


def _num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def check(table: dict, system: Any, where: str, N: int | None = None) -> dict:
    """The ``[observation]`` table validated against ``system`` (and the study's smallest N), with
    defaults; ScenarioError naming ``where``, the key and the value."""

    def fail(key: str, value: Any, why: str) -> None:
        raise ScenarioError(f"{where}: key 'observation.{key}': value {value!r}: {why}")

    if not isinstance(table, dict):
        raise ScenarioError(f"{where}: key 'observation': value {table!r}: must be a table")
    for key in table:
        if key not in KEYS:
            fail(key, table[key], f"unknown key; known: {sorted(KEYS)}")
    out = {**DEFAULTS, **table}
    states = out.get("states", list(system.state_names))
    if not isinstance(states, list) or not states or not all(isinstance(s, str) for s in states):
        fail("states", states, "must be a non-empty list of state names")
    for s in states:
        if s not in system.state_names:
            fail("states", s, f"unknown state of system {system.name!r}; its states: {list(system.state_names)}")
    if len(set(states)) != len(states):
        fail("states", states, "a state is named twice")
    out["states"] = [s for s in system.state_names if s in states]
    if not isinstance(out["inputs"], bool):
        fail("inputs", out["inputs"], "must be true or false")
    every = out["every"]
    if not isinstance(every, int) or isinstance(every, bool) or every < 1:
        fail("every", every, "must be an integer >= 1")
    if N is not None and N // every < 2:
        fail("every", every, f"keeps {N // every} steps of N = {N}; at least 2 are needed")
    missing = out["missing"]
    if not _num(missing) or not 0 <= missing < 1:
        fail("missing", missing, "must be a fraction 0 <= f < 1")
    out["missing"] = float(missing)
    if "noise" in out:
        noise = out["noise"]
        channels = list(system.state_names) + list(system.input_names)
        if isinstance(noise, dict):
            for c, v in noise.items():
                if c not in channels:
                    fail("noise", c, f"unknown channel of system {system.name!r}; its channels: {channels}")
                if not _num(v) or v < 0:
                    fail(f"noise.{c}", v, "must be a number >= 0")
        elif not _num(noise) or noise < 0:
            fail("noise", noise, "must be a number >= 0 or a table {channel: std}")
    if "outliers" in out:
        o = out["outliers"]
        if not isinstance(o, dict) or set(o) != {"fraction", "scale"}:
            fail("outliers", o, "must be a table {fraction = f, scale = s}")
        if not _num(o["fraction"]) or not 0 <= o["fraction"] <= 1:
            fail("outliers.fraction", o["fraction"], "must be a fraction 0 <= f <= 1")
        if not _num(o["scale"]) or not o["scale"] > 0:
            fail("outliers.scale", o["scale"], "must be a number > 0")
    return out


def channel_std(spec: dict, state_names, input_names) -> tuple[np.ndarray, np.ndarray]:
    """(n,) and (m,) noise stds of ``spec["noise"]`` (zeros without noise)."""
    noise = spec.get("noise", 0.0)
    if isinstance(noise, dict):
        sx = np.array([float(noise.get(s, 0.0)) for s in state_names])
        su = np.array([float(noise.get(s, 0.0)) for s in input_names])
        return sx, su
    return np.full(len(state_names), float(noise)), np.full(len(input_names), float(noise))


def observe(truth: Demonstrations, generated: Demonstrations, spec: dict, system: Any, rng) -> Demonstrations:
    """The observed demonstrations (module docstring) of ``truth``; ``generated`` is the generator's
    observed set (used when ``spec`` has no noise or outliers of its own)."""
    x, u = truth.x.copy(), truth.u.copy()
    perturbed = "noise" in spec or "outliers" in spec
    if "noise" in spec:
        sx, su = channel_std(spec, truth.state_names, truth.input_names)
        x += sx * rng.standard_normal(x.shape)
        u += su * rng.standard_normal(u.shape)
    if "outliers" in spec:
        f, s = float(spec["outliers"]["fraction"]), float(spec["outliers"]["scale"])
        for a in (x, u):
            hit = rng.random(a.shape) < f
            a += np.where(hit, s * rng.standard_t(OUTLIER_DOF, a.shape), 0.0)
    if perturbed:
        x = np.asarray(system.project_observed(x), dtype=float)
    else:
        x, u = generated.x.copy(), generated.u.copy()
    k = int(spec.get("every", 1))
    N2 = truth.N // k
    x, t = x[:, : k * N2 + 1 : k], truth.t[:, : k * N2 + 1 : k]
    u = u[:, : k * N2 : k]
    theta = None if truth.theta is None else truth.theta[:, : k * N2 : k]
    mask_x = np.ones(x.shape, bool)
    mask_u = np.ones(u.shape, bool)
    states = spec.get("states", list(truth.state_names))
    mask_x[:, :, [j for j, s in enumerate(truth.state_names) if s not in states]] = False
    if not spec.get("inputs", True):
        mask_u[:] = False
    length = int(round(float(spec.get("missing", 0.0)) * (N2 + 1)))
    if length:
        for d in range(x.shape[0]):
            start = int(rng.integers(0, N2 + 2 - length))
            mask_x[d, start : start + length] = False
            mask_u[d, start : min(start + length, N2)] = False
    x, u = np.where(mask_x, x, np.nan), np.where(mask_u, u, np.nan)
    meta = {**generated.meta, "observation": dict(spec), "mask_x": mask_x, "mask_u": mask_u}
    return dataclasses.replace(generated, x=x, u=u, t=t, Ts=truth.Ts * k, theta=theta, meta=meta)
