"""Smooth weights outside the trigonometric class (no finite sum of sines and cosines is exact), t [s].

- ``logistic2to6``: 2 + 4 / (1 + exp(-(t - 3) / 0.3)), a smooth switch from 2 to 6 around t = 3 s
  (step2to6's transition spread over about a second); scalar, the system's varying weight.
- ``bump``: 4 + 3 exp(-(t - 3)^2 / (2 0.5^2)), a Gaussian bump of width 0.5 s at t = 3 s; scalar.
- ``sys1_logistic_phases``: sys1's f1 and f3 crossing over smoothly at t = 1 s (f1 = 2 + 4 s(t),
  f3 = 6 - 4 s(t), s(t) = 1 / (1 + exp(-(t - 1) / 0.15))): the smooth counterpart of ``sys1_phases2``;
  a vector profile.
"""

from __future__ import annotations

import numpy as np

from iocbench.profile import profile, vector_profile


def _logistic(t, at: float, width: float):
    return 1.0 / (1.0 + np.exp(-(np.asarray(t, dtype=float) - at) / width))


@profile("2 + 4 / (1 + exp(-(t - 3) / 0.3))")
def logistic2to6(t):
    """2 + 4 / (1 + exp(-(t - 3)/0.3)): a smooth switch from 2 to 6 around t = 3 s."""
    return 2.0 + 4.0 * _logistic(t, 3.0, 0.3)


@profile("4 + 3 exp(-(t - 3)^2 / 0.5)")
def bump(t):
    """4 + 3 exp(-(t - 3)^2 / (2 0.5^2)): a Gaussian bump at t = 3 s."""
    return 4.0 + 3.0 * np.exp(-((np.asarray(t, dtype=float) - 3.0) ** 2) / 0.5)


@vector_profile("f1 = 2 + 4 s(t), f3 = 6 - 4 s(t), s logistic at 1 s (width 0.15 s)", weights=("f1", "f3"))
def sys1_logistic_phases(t):
    """sys1: f1 and f3 crossing over smoothly at t = 1 s; t (T,) [s] -> (T, 2)."""
    s = _logistic(np.asarray(t, dtype=float).reshape(-1), 1.0, 0.15)
    return np.stack([2.0 + 4.0 * s, 6.0 - 4.0 * s], axis=1)
