"""The sliding-window family nonlin0 .. nonlin4: theta(t) = 3 + 1.5 sin(k t), k = 0..4 [rad/s].

The weight changes faster (more curvature per window of fixed length) as k grows; k = 0 is constant.
Each profile carries its ``order`` k.
"""

from __future__ import annotations

import numpy as np

from iocbench.profile import Profile


def _nonlin(k: int) -> Profile:
    return Profile(
        f"nonlin{k}",
        lambda t: 3.0 + 1.5 * np.sin(k * t),
        f"3 + 1.5 sin({k} t)",
        f"3 + 1.5 sin({k} t) (sliding-window family, order {k}).",
        order=k,
    )


nonlin0, nonlin1, nonlin2, nonlin3, nonlin4 = (_nonlin(k) for k in range(5))
