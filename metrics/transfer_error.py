"""The transfer error: paper eq. (9) of the estimate on noise-free tasks the training never saw, drawn
with other initial states (their own seed) and other horizons than the training demonstrations.

The study's ``[scoring]`` table sets the tasks: ``transfer_horizons`` (factors of the training N,
default [0.5, 1.5]; each task's horizon is round(factor N), at least 2 steps) and ``transfer_tasks``
(demonstrations per horizon, default 1: one shorter and one longer task, so the quick profile stays
quick), at the training Ts. Each task is the first N' steps of an optimal trajectory of the true
weights (as every demonstration), scored as the test error is. NaN with a reason where a forward solve
under the estimate fails.
"""

from __future__ import annotations

import math

from iocbench.core.generate import generate_demo_pair
from iocbench.core.metrics import validation_report
from iocbench.metric import Metric

#: defaults of the study keys (``[scoring]``)
DEFAULT_HORIZONS = (0.5, 1.5)
DEFAULT_TASKS = 1

_TASKS: dict = {}


def tail_for(N: int, horizon: int) -> int:
    """The steps past the task's N that its generating solve optimises over: 2 horizon - N when that is
    positive, so the generating problem has the training demos' length (2 x the training horizon) and
    its solver, built for them, is reused; else N (the default). The task is optimal between its own
    endpoints either way (a part of an optimal trajectory is optimal)."""
    return 2 * horizon - N if N < 2 * horizon else N


def transfer_tasks(system, profile, profile_key: str, Ts: float, N: int, count: int, seed: int, horizon: int):
    """The noise-free transfer demonstrations of N steps (generated once per process and arguments;
    ``profile_key`` names the profile, ``horizon`` is the training N)."""
    key = (system.key(), profile_key, float(Ts), int(N), int(count), int(seed), int(horizon))
    if key not in _TASKS:
        if len(_TASKS) > 64:
            _TASKS.clear()
        _TASKS[key] = generate_demo_pair(system, profile, Ts, N, count, seed, tail=tail_for(N, horizon))[0]
    return _TASKS[key]


class TransferError(Metric):
    """Eq. (9) on tasks of other initial states and horizons (mean over horizons)."""

    name = "transfer_error"
    columns = ("transfer_error",)

    def evaluate(self, cell, estimate, demos) -> dict:
        opts = cell.options
        horizons = opts.get("transfer_horizons", DEFAULT_HORIZONS)
        count = int(opts.get("transfer_tasks", DEFAULT_TASKS))
        N, Ts = int(cell.spec.N), float(cell.spec.Ts)
        errors, why = [], []
        for i, f in enumerate(horizons):
            n = max(2, round(float(f) * N))
            tasks = transfer_tasks(
                cell.system, cell.profile, str(cell.spec.profile_ref), Ts, n, count, cell.seed + i, N
            )
            rep = validation_report(cell.system, tasks, estimate.theta)
            errors.append(rep["error"])
            if rep["reason"]:
                why.append(f"N={n}: {rep['reason']}")
        if why:
            return {"transfer_error": math.nan, "reason": "transfer_error: " + "; ".join(why)[:300]}
        return {"transfer_error": float(sum(errors) / len(errors))}
