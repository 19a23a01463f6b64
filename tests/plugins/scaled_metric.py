"""A user's metric plugin (tests): twice the scale-free weight error, in its own column."""

from iocbench.metric import Metric
from iocbench.scoring.columns import Column


class Doubled(Metric):
    name = "doubled-test"
    columns = (Column("doubled_error", "float", "relative", True, "twice the scale-free weight error"),)

    def evaluate(self, cell, estimate, demos):
        import numpy as np

        from iocbench.core.metrics import weight_error_scale_free

        t = np.unique(demos.test_clean.t[:, :-1].ravel())
        true = cell.system.true_theta(cell.profile, t)
        return {"doubled_error": 2 * weight_error_scale_free(estimate.theta(t), true)}


class NotAMetric:
    name = "not-a-metric"
