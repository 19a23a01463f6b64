"""Weight profiles theta(t) for the time-varying weight; t in seconds, vectorised over numpy arrays.

Paper profiles: theta_m1 = 4 + 1.5 cos 2t + 1.5 cos 3t, theta_m2 = 1.5 + 0.02 t^2 - 0.01 t,
theta_m3 = 4 + exp(0.2 t); ``constant`` keeps the system's nominal value (returns None here and the
system fills its table value). Sliding-window family ``nonlin0`` .. ``nonlin4``:
theta(t) = 3 + 1.5 sin(k t) for k = 0..4, i.e. the weight changes faster (more curvature per window of
fixed length) as k grows; k = 0 is constant. A user profile is any callable of t.
"""

from __future__ import annotations

import numpy as np


def theta_m1(t):
    """4 + 1.5 cos(2t) + 1.5 cos(3t) (paper theta_{m,1})."""
    t = np.asarray(t, dtype=float)
    return 4.0 + 1.5 * np.cos(2.0 * t) + 1.5 * np.cos(3.0 * t)


def theta_m2(t):
    """1.5 + 0.02 t^2 - 0.01 t (paper theta_{m,2})."""
    t = np.asarray(t, dtype=float)
    return 1.5 + 0.02 * t**2 - 0.01 * t


def theta_m3(t):
    """4 + exp(0.2 t) (paper theta_{m,3})."""
    t = np.asarray(t, dtype=float)
    return 4.0 + np.exp(0.2 * t)


def _nonlin(k: int):
    def profile(t):
        t = np.asarray(t, dtype=float)
        return 3.0 + 1.5 * np.sin(k * t)

    profile.__name__ = f"nonlin{k}"
    profile.__doc__ = f"3 + 1.5 sin({k} t) (sliding-window family, order {k})."
    profile.order = k
    return profile


PROFILES = {
    "constant": None,
    "theta_m1": theta_m1,
    "theta_m2": theta_m2,
    "theta_m3": theta_m3,
    **{f"nonlin{k}": _nonlin(k) for k in range(5)},
}
"""Registered profiles by name; ``None`` means the system's constant nominal weight."""

FORMULAS = {
    "constant": "the system's nominal weight (Table 'Cost parameters')",
    "theta_m1": "4 + 1.5 cos(2t) + 1.5 cos(3t)",
    "theta_m2": "1.5 + 0.02 t^2 - 0.01 t",
    "theta_m3": "4 + exp(0.2 t)",
    **{f"nonlin{k}": f"3 + 1.5 sin({k} t)" for k in range(5)},
}
