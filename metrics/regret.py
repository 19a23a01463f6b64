"""The regret of the controller the estimate makes, on the test tasks' endpoints
(:func:`iocbench.core.metrics.regret`):

    regret = mean_d (J_true(x_hat_d, u_hat_d) - J_true(x*_d, u*_d)) / J_true(x*_d, u*_d),

(x_hat_d, u_hat_d) the forward solution under Theta_hat between the endpoints of the noise-free test
demo d, (x*_d, u*_d) that demo (optimal under the true weights), J_true the forward problem's objective
(paper eq. (6)) with the true weights. The forward solutions are the test error's (``demos.test_report``,
each warm-started from its demonstration): the regret costs only cost evaluations. 0 for the truth,
>= 0 up to the solvers' tolerance; NaN with a reason where no truth is known or a solve failed.
"""

from __future__ import annotations

from iocbench.core.metrics import regret, validation_report
from iocbench.metric import Metric


class Regret(Metric):
    """True-cost suboptimality of the estimate's forward solutions on the test tasks (relative)."""

    name = "regret"
    columns = ("regret",)

    def evaluate(self, cell, estimate, demos) -> dict:
        clean = demos.test_clean
        if clean.theta is None:
            return {"reason": "regret: no true weights"}
        rep = demos.test_report or validation_report(cell.system, clean, estimate.theta)
        out = regret(cell.system, clean, rep["solutions"], clean.theta)
        return {"regret": out["regret"], **({"reason": f"regret: {out['reason']}"} if out["reason"] else {})}
