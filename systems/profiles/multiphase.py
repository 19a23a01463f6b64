"""Piecewise-constant multiphase weights: several weights switching at given instants (vector profiles).

Theta_w(t) = levels[w][i] for switch_times[i-1] <= t < switch_times[i] (t [s], i = 0 .. phases-1), for
every weight w the profile names; the others keep the system's constant true values. Each profile
carries ``switch_times`` [s], ``levels`` {weight: values per phase} and ``phases`` (their count: the
severity of the robustness study's multiphase axis). The weight every method normalises by (the
system's first weight that is not ``varying``: x1 of sys1, hand_error of planar-reach) stays constant,
so that each phase's weights are identifiable (iocbench.core.problem.Normalization).

sys1 (2 s horizons: N = 20 at Ts = 0.1 s; the input weights f1, f2, f3, nominal 2, 4, 4):
- ``sys1_phases2``: f1, f3 switch once at 1 s (2 phases);
- ``sys1_phases3``: f1, f2, f3 switch at 0.7 and 1.4 s (3 phases);
- ``sys1_phases4``: f1, f2, f3 switch at 0.5, 1 and 1.5 s (4 phases).
planar-reach (2 s reaches, N = 20; weights torque and hand_vel, nominal 2 and 4):
- ``reach_phases3``: an acceleration phase (little hand-speed cost), a transport phase, a braking phase
  (a high hand-speed and torque cost), switching at 0.6 and 1.3 s.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from iocbench.profile import VectorProfile


def phases(name: str, switch_times: Sequence[float], levels: dict[str, Sequence[float]], doc: str) -> VectorProfile:
    """A multiphase profile (module docstring): ``levels[w]`` has len(switch_times) + 1 values; times
    strictly increasing. ValueError naming the profile, the key and the value otherwise."""
    times = np.asarray(switch_times, dtype=float)
    if times.ndim != 1 or not np.all(np.isfinite(times)) or np.any(np.diff(times) <= 0):
        raise ValueError(f"profile {name!r}: key 'switch_times': value {list(switch_times)!r}: must increase strictly")
    for w, vals in levels.items():
        if len(vals) != times.size + 1:
            why = f"needs {times.size + 1} values (one per phase)"
            raise ValueError(f"profile {name!r}: key 'levels.{w}': value {list(vals)!r}: {why}")
    names = tuple(levels)
    table = np.array([levels[w] for w in names], dtype=float).T  # (phases, k)

    def fn(t: np.ndarray) -> np.ndarray:
        return table[np.searchsorted(times, np.asarray(t, dtype=float).reshape(-1), side="right")]

    formula = "; ".join(f"{w}: " + " | ".join(f"{v:g}" for v in levels[w]) for w in names)
    formula += " (switches at " + ", ".join(f"{s:g}" for s in times) + " s)"
    return VectorProfile(
        name, fn, formula, names, doc, switch_times=tuple(times.tolist()), levels=dict(levels), phases=times.size + 1
    )


sys1_phases2 = phases("sys1_phases2", [1.0], {"f1": [2.0, 6.0], "f3": [6.0, 2.0]}, "sys1: f1, f3 switch at 1 s.")
sys1_phases3 = phases(
    "sys1_phases3",
    [0.7, 1.4],
    {"f1": [2.0, 6.0, 3.0], "f2": [4.0, 1.5, 6.0], "f3": [6.0, 2.0, 4.0]},
    "sys1: f1, f2, f3 switch at 0.7 and 1.4 s.",
)
sys1_phases4 = phases(
    "sys1_phases4",
    [0.5, 1.0, 1.5],
    {"f1": [2.0, 6.0, 3.0, 1.0], "f2": [4.0, 1.5, 6.0, 3.0], "f3": [6.0, 2.0, 4.0, 1.5]},
    "sys1: f1, f2, f3 switch at 0.5, 1 and 1.5 s.",
)
reach_phases3 = phases(
    "reach_phases3",
    [0.6, 1.3],
    {"torque": [1.0, 2.0, 4.0], "hand_vel": [1.0, 3.0, 8.0]},
    "planar-reach: accelerate, transport, brake (switches at 0.6 and 1.3 s).",
)
