"""The paper's weight profiles (Results: "Cost parameters"), t in seconds; and the constant profile.

theta_m1 = 4 + 1.5 cos 2t + 1.5 cos 3t, theta_m2 = 1.5 + 0.02 t^2 - 0.01 t, theta_m3 = 4 + exp(0.2 t);
``constant`` keeps the system's nominal value.
"""

from __future__ import annotations

import numpy as np

from iocbench.profile import Profile, profile

constant = Profile("constant", None, "the system's nominal weight (Table 'Cost parameters')")


@profile("4 + 1.5 cos(2t) + 1.5 cos(3t)")
def theta_m1(t):
    """4 + 1.5 cos(2t) + 1.5 cos(3t) (the paper's theta_{m,1})."""
    return 4.0 + 1.5 * np.cos(2.0 * t) + 1.5 * np.cos(3.0 * t)


@profile("1.5 + 0.02 t^2 - 0.01 t")
def theta_m2(t):
    """1.5 + 0.02 t^2 - 0.01 t (the paper's theta_{m,2})."""
    return 1.5 + 0.02 * t**2 - 0.01 * t


@profile("4 + exp(0.2 t)")
def theta_m3(t):
    """4 + exp(0.2 t) (the paper's theta_{m,3})."""
    return 4.0 + np.exp(0.2 * t)
