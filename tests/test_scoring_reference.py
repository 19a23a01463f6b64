"""The paper reproduction's comparison, ranked as the report ranks it: per-step KKT (a free weight per
step: it fits any optimal trajectory, so it wins on prediction) is not first on the weight error.

Read from the committed quick reference. A reference stored before the scale-free weight error existed
lacks the column: it is then computed from each row's stored estimate, at the training instants (the
test demos share them: one Ts and N per cell, t0 = 0), with the function the metric plugin uses.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from iocbench import plugins
from iocbench.core.metrics import weight_error_scale_free
from iocbench.report import board
from iocbench.report import leaderboard as L
from iocbench.report.reference import reference_root
from iocbench.study.spec import load_study

TABLE = reference_root("quick") / "paper_compare_quick" / "table.parquet"


def _scale_free(row) -> float:
    if row.status != "ok":
        return np.nan
    est = json.loads(row.estimate)
    t = np.asarray(est["t"], float)
    truth = plugins.get_system(row.system).true_theta(plugins.get_profile(row.profile), t)
    return weight_error_scale_free(np.asarray(est["theta"], float), truth)


@pytest.fixture(scope="module")
def compare_rows():
    df = L.training_rows(pd.read_parquet(TABLE))
    if "weight_error_scale_free" not in df:
        df = df.assign(weight_error_scale_free=[_scale_free(r) for r in df.itertuples()])
    return df


def test_the_paper_comparison_ranks_by_the_scale_free_weight_error(compare_rows):
    report = load_study("paper_compare_quick").report
    assert L.primary_metric(compare_rows, report) == "weight_error_scale_free"
    assert board.ranking_sentence(compare_rows, report).startswith("Ranked by scale-free weight error")


def test_per_step_kkt_is_not_first_on_weight_error(compare_rows):
    by_weights = L.leaderboard(compare_rows, 200)
    assert by_weights["competitor"].iloc[0] != "per-step KKT"
    per_step = by_weights[by_weights["competitor"] == "per-step KKT"].iloc[0]
    assert by_weights["weight_error_scale_free_median"].iloc[0] < per_step["weight_error_scale_free_median"]
