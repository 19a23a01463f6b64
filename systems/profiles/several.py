"""Several weights varying at once, smoothly (vector profiles), t [s].

- ``sys1_inputs_wave``: sys1's three input weights at once, f1 = 2 + sin(t), f2 = 4 + 1.5 cos(2 t),
  f3 = 4 + 2 sin(0.5 t + 1) (each in its weight's unit, 1/N^2); x1 (the normalised weight) constant.
- ``sys1_drift``: sys1's position and velocity weights of masses 2 and 3 drifting linearly,
  x2 = 6 (1 + 0.1 t), x2dot = 8 (1 - 0.05 t), x3 = 6.5 (1 + 0.1 t), x3dot = 5.5 (1 - 0.05 t) (positive on
  t <= 20 s).
"""

from __future__ import annotations

import numpy as np

from iocbench.profile import vector_profile


@vector_profile("f1 = 2 + sin t, f2 = 4 + 1.5 cos 2t, f3 = 4 + 2 sin(t/2 + 1)", weights=("f1", "f2", "f3"))
def sys1_inputs_wave(t):
    """sys1: the input weights f1, f2, f3 varying at once (module docstring); t (T,) [s] -> (T, 3)."""
    t = np.asarray(t, dtype=float).reshape(-1)
    return np.stack([2.0 + np.sin(t), 4.0 + 1.5 * np.cos(2.0 * t), 4.0 + 2.0 * np.sin(0.5 * t + 1.0)], axis=1)


@vector_profile("x2, x3 grow 10 %/s; x2dot, x3dot shrink 5 %/s", weights=("x2", "x2dot", "x3", "x3dot"))
def sys1_drift(t):
    """sys1: four state weights drifting linearly at once (module docstring); t (T,) [s] -> (T, 4)."""
    t = np.asarray(t, dtype=float).reshape(-1)
    grow, shrink = 1.0 + 0.1 * t, 1.0 - 0.05 * t
    return np.stack([6.0 * grow, 8.0 * shrink, 6.5 * grow, 5.5 * shrink], axis=1)
