"""Capabilities: can a method run on what is observed?

A method declares what it needs as class attributes (defaults on :class:`iocbench.method.Method`):
``needs_full_state`` (every state observed), ``needs_inputs`` (the inputs observed),
``needs_uniform_grid`` (every sample present on one uniform grid). :func:`not_applicable` reads the
observation masks (``meta["mask_x"]`` (D, N+1, n), ``meta["mask_u"]`` (D, N, m); absent = all
observed) and names the first need the data do not meet. A cell it names is stored with status
:data:`NOT_APPLICABLE` and the reason: not a failure. Methods for partly observed data: bilevel
(trajectory matching on the observed channels) and the ``smoothed`` wrapper (any method, e.g. spIOC,
on the demonstrations reconstructed by :mod:`iocbench.core.smoothing`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from iocbench.core.smoothing import fully_observed, masks

__all__ = ["NOT_APPLICABLE", "fully_observed", "masks", "not_applicable", "observed_channels"]

#: the status of a cell whose method cannot run on its data
NOT_APPLICABLE = "not applicable"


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


def observed_channels(demos: Any) -> float:
    """The mean number of observed entries (states and inputs) per sample k < N that has any: n + m
    when fully observed (the noise floor of eq. (9) on the observed channels is noise x its root)."""
    mx, mu = masks(demos)
    count = mx[:, :-1].sum(axis=2) + mu.sum(axis=2)  # (D, N)
    seen = count > 0
    return float(count[seen].mean()) if seen.any() else 0.0
