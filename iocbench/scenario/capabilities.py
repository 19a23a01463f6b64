"""Capabilities: can a method run on what is observed?

A method declares what it needs as class attributes (defaults on :class:`iocbench.method.Method`):
``needs_full_state`` (every state observed), ``needs_inputs`` (the inputs observed),
``needs_uniform_grid`` (every sample present on one uniform grid). :func:`not_applicable` reads the
observation masks (``meta["mask_x"]`` (D, N+1, n), ``meta["mask_u"]`` (D, N, m); absent = all
observed) and names the first need the data do not meet. A cell it names is stored with status
:data:`NOT_APPLICABLE` and the reason: not a failure.
"""

from __future__ import annotations

from typing import Any

import numpy as np

#: the status of a cell whose method cannot run on its data
NOT_APPLICABLE = "not applicable"


def masks(demos: Any) -> tuple[np.ndarray, np.ndarray]:
    """(mask_x (D, N+1, n), mask_u (D, N, m)) of ``demos``: True = observed; absent = all observed;
    a non-finite value counts as unobserved whatever the mask says."""
    mx = np.asarray(demos.meta.get("mask_x", np.ones(demos.x.shape, bool)), bool) & np.isfinite(demos.x)
    mu = np.asarray(demos.meta.get("mask_u", np.ones(demos.u.shape, bool)), bool) & np.isfinite(demos.u)
    return mx, mu


def fully_observed(demos: Any) -> bool:
    """Every state and input of ``demos`` observed."""
    mx, mu = masks(demos)
    return bool(mx.all() and mu.all())


def not_applicable(cls: Any, demos: Any) -> str:
    """Why method class ``cls`` cannot run on ``demos`` ("" if it can)."""
    mx, mu = masks(demos)
    gone: Any = ~mx.any(axis=2)  # (D, N+1): samples with nothing observed
    if getattr(cls, "needs_uniform_grid", True) and gone.any():
        return f"needs every sample on a uniform grid; {int(gone.sum())} of {gone.size} samples are missing"
    seen: np.ndarray = mx[~gone]
    if getattr(cls, "needs_full_state", True) and not seen.all():
        hidden = [s for j, s in enumerate(demos.state_names) if not seen[:, j].all()]
        return f"needs the full state; not observed: {', '.join(hidden)}"
    if getattr(cls, "needs_inputs", True) and not mu[~gone[:, :-1]].all():
        return "needs the observed inputs; the inputs are not observed"
    return ""
