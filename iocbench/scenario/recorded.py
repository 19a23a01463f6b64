"""Recorded data (``data = "demos.npz"``): demonstrations from a file instead of the generator.

The file is what ``iocbench demos`` or ``iocbench import`` writes (:mod:`iocbench.core.demofiles`,
optional ``theta`` / ``weight_names`` true weights and optional ``mask`` (D, N+1, n) of the observed
states). Its names, dimensions, Ts and N must be the system's and the study's. Per seed the file's
demonstrations are split at random into D_train / D_val / D_test disjoint sets. Without true weights
the weight metrics are n/a (NaN with a reason); prediction metrics are on the held-out test set.
"""

from __future__ import annotations

import dataclasses
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from iocbench.core.data import Demonstrations
from iocbench.core.demofiles import DataError, load_npz
from iocbench.scenario import ScenarioError


@lru_cache(maxsize=8)
def _load(path: str, mtime_ns: int) -> Demonstrations:
    demos = load_npz(path)
    mask = demos.meta.get("mask")
    if mask is not None:
        x = np.where(mask, demos.x, np.nan)
        demos = dataclasses.replace(demos, x=x, meta={**demos.meta, "mask_x": mask})
    return demos


def load(path: str | Path) -> Demonstrations:
    """The file's demonstrations (cached per process; masked states are NaN, ``meta["mask_x"]``)."""
    p = Path(path)
    return _load(str(p), p.stat().st_mtime_ns)


def check(value: Any, system: Any, where: str, Ts: float, N: int, count: int) -> Demonstrations:
    """The file named by ``value`` (an absolute path) checked against the system, the study's Ts and N
    and the number of demonstrations a cell needs; ScenarioError naming the key and the value."""

    def fail(why: str) -> None:
        raise ScenarioError(f"{where}: key 'data': value {str(value)!r}: {why}")

    try:
        demos = load(value)
    except (DataError, OSError) as exc:
        fail(str(exc))
    if demos.state_names != tuple(system.state_names) or demos.input_names != tuple(system.input_names):
        fail(
            f"the file's states {list(demos.state_names)} and inputs {list(demos.input_names)} are not system "
            f"{system.name!r}'s {list(system.state_names)} and {list(system.input_names)}"
        )
    if not np.isclose(demos.Ts, Ts, rtol=1e-9, atol=0) or demos.N != N:
        fail(f"the file has Ts = {demos.Ts!r}, N = {demos.N}; the study has Ts = {Ts!r}, N = {N}")
    if demos.theta is not None and demos.weight_names != tuple(system.weight_names):
        fail(f"the file's weights {list(demos.weight_names or ())} are not system {system.name!r}'s")
    if count > demos.D:
        fail(f"the file has {demos.D} demonstrations; D_train + D_val + D_test = {count}")
    return demos


def split(demos: Demonstrations, sizes: dict[str, int], seed: int) -> dict[str, Demonstrations]:
    """Disjoint random subsets of ``demos`` of the given sizes {role: count}, in the order given,
    from one permutation drawn with ``seed``."""
    perm = np.random.default_rng(seed).permutation(demos.D)
    out, start = {}, 0
    for role, k in sizes.items():
        part = demos.subset(np.sort(perm[start : start + k]))
        for key in ("mask_x", "mask"):
            if key in demos.meta:
                part.meta[key] = np.asarray(demos.meta[key])[np.sort(perm[start : start + k])]
        out[role], start = part, start + k
    return out
