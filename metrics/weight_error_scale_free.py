"""The scale-free weight error: the estimate least-squares rescaled onto the truth at the test instants
(:func:`iocbench.core.metrics.weight_error_scale_free`); 0 for any positive multiple of the truth,
whichever weight the method normalised."""

from __future__ import annotations

import numpy as np

from iocbench.core.metrics import weight_error_scale_free
from iocbench.metric import Metric


class WeightErrorScaleFree(Metric):
    """max |c Theta_hat - Theta| / max |Theta| over the test demos' stage times, c >= 0 least squares."""

    name = "weight_error_scale_free"
    columns = ("weight_error_scale_free",)

    def evaluate(self, cell, estimate, demos) -> dict:
        if demos.test_clean.theta is None:
            return {"reason": "weight_error_scale_free: no true weights"}
        t = np.unique(demos.test_clean.t[:, :-1].ravel())
        hat = np.asarray(estimate.theta(t), float)
        true = cell.system.true_theta(cell.profile, t)
        return {"weight_error_scale_free": weight_error_scale_free(hat, true)}
