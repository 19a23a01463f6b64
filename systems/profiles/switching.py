"""Weights that switch between phases: theta(t) piecewise constant in t [s].

- ``step2to6``: 2 before t = 3 s, 6 from then on (sys1's switching case: the weight of f3 over a
  6 s horizon, N = 60 at Ts = 0.1 s).
- ``reach_brake``: 2 before t = 1 s, 6 from then on (planar-reach's hand-speed weight: a free
  acceleration phase, then a braking phase that penalises the hand's speed more; the middle of the
  2 s reaches of the studies, N = 20 at Ts = 0.1 s).
- ``reach_launch``: 6 before t = 1 s, 2 from then on (the reverse: a careful start, a free end).
Each carries its ``switch_time`` [s], the ``levels`` (before, after) and ``phases`` = 2.
"""

from __future__ import annotations

import numpy as np

from iocbench.profile import Profile


def _step(name: str, before: float, after: float, at: float, doc: str) -> Profile:
    return Profile(
        name,
        lambda t: np.where(t < at, before, after),
        f"{before:g} for t < {at:g} s, {after:g} after",
        doc,
        switch_time=at,
        levels=(before, after),
        phases=2,
    )


step2to6 = _step("step2to6", 2.0, 6.0, 3.0, "2 before t = 3 s, 6 after (a switch between two phases).")
reach_brake = _step("reach_brake", 2.0, 6.0, 1.0, "2 before t = 1 s, 6 after (planar-reach's braking phase).")
reach_launch = _step("reach_launch", 6.0, 2.0, 1.0, "6 before t = 1 s, 2 after (planar-reach's careful start).")
