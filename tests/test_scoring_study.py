"""The scoring contract on a study: every stored row carries the declared columns (the IOC metrics
among them), the leaderboard ranks by the study's primary metric (by default the scale-free weight
error) and says so, non-converged fits count as failures, and a study's own metric file scores its
cells."""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from iocbench.report import board
from iocbench.report import leaderboard as L
from iocbench.scoring import columns
from iocbench.study.cell import execute_cell, failure_rows
from iocbench.study.spec import StudyError, load_study

PLUGINS = Path(__file__).parent / "plugins"

STUDY = """
name = "scoring_sys1"
systems = ["sys1"]
profiles = ["constant"]
Ts = 0.1
N = 30
D_train = [3, 6]
D_val = 2
D_test = 3
noise = [0.0, 0.01]
seeds = 2
{extra}
[[methods]]
name = "spioc"

[[methods]]
name = "per-step-kkt"
{report}
"""


def _write(tmp_path: Path, extra: str = "", report: str = "") -> Path:
    path = tmp_path / "study.toml"
    path.write_text(textwrap.dedent(STUDY.format(extra=extra, report=report)))
    return path


@pytest.fixture(scope="module")
def sys1_rows(tmp_path_factory):
    study = load_study(_write(tmp_path_factory.mktemp("scoring")))
    rows = [r for c in study.cells() for r in execute_cell(c)]
    return study, pd.DataFrame(rows)


def test_every_row_has_the_ioc_metrics_and_only_declared_columns(sys1_rows):
    study, df = sys1_rows
    assert (df["status"] == "ok").all(), df["reason"].tolist()
    for col in ("regret", "weight_error_scale_free", "transfer_error", "fit_converged", "metric_reason"):
        assert col in df.columns
    assert np.isfinite(df["regret"]).all() and np.isfinite(df["weight_error_scale_free"]).all()
    assert [c for c in df.columns if columns.column(c) is None] == []
    failed = failure_rows(study.cells()[0], "failed", "boom")  # a failed cell's rows carry them too
    assert all(math.isnan(r["regret"]) and math.isnan(r["weight_error_scale_free"]) for r in failed)


def test_the_noise_free_spioc_cell_recovers_the_weights_and_has_no_regret(sys1_rows):
    _, df = sys1_rows
    clean = df[(df["method"] == "spioc") & (df["noise"] == 0.0)]
    assert len(clean) == 4
    assert (clean["regret"] <= 1e-6).all() and (clean["weight_error_scale_free"] <= 1e-6).all()
    assert (df["regret"] >= -1e-8).all()


def test_the_report_ranks_by_the_scale_free_weight_error_and_says_so(sys1_rows):
    study, df = sys1_rows
    assert L.primary_metric(df, study.report) == "weight_error_scale_free"
    tables = board.leaderboard_tables(df, "k", study.report)
    assert "Ranked by scale-free weight error" in tables[0]["caption"]
    assert "the default where the true weights are known" in tables[0]["caption"]
    headline = board.leaderboard_frame(df, n_boot=50, report=study.report)
    assert headline["method"].iloc[0] == "spIOC"  # spIOC recovers constant weights; per-step KKT does not
    assert any(c.startswith("mean rank of scale-free weight error") for c in headline.columns)
    ranks = board.metric_ranks_frame(df, study.report, n_boot=50)
    assert [c for c in ranks.columns if c.startswith("rank by")] == [f"rank by {n}" for n in L.METRICS.values()]
    assert board.friedman_text(df, study.report) == (
        "Friedman test needs >= 3 competitors and >= 2 grid points (2 and 4 here)."
    )


def test_a_study_without_truth_ranks_by_the_test_error(sys1_rows):
    _, df = sys1_rows
    blind = df.assign(weight_error_scale_free=math.nan)
    assert L.primary_metric(blind) == "test_error"
    assert "the default where no true weights are known" in board.ranking_sentence(blind)


def test_primary_picks_the_ranking_and_is_validated(tmp_path, sys1_rows):
    _, df = sys1_rows
    study = load_study(_write(tmp_path, report='[report]\nprimary = "fit_wall_s"\n'))
    assert L.primary_metric(df, study.report) == "fit_wall_s"
    assert "the study's [report] primary" in board.ranking_sentence(df, study.report)
    for bad in ('"status"', '"no_such_column"', "3"):
        path = _write(tmp_path, report=f"[report]\nprimary = {bad}\n")
        with pytest.raises(StudyError) as err:
            load_study(path)
        msg = str(err.value)
        assert str(path) in msg and "'report.primary'" in msg and "\n" not in msg


def test_nonconverged_fits_rank_as_failures_unless_the_study_says_otherwise(tmp_path, sys1_rows):
    _, df = sys1_rows
    spioc = df["method"] == "spioc"
    stalled = df.assign(fit_converged=~spioc, method_status=np.where(spioc, "max-iter", "ok"))
    assert L.leaderboard(stalled, 50, "weight_error_scale_free")["competitor"].iloc[0] == "per-step KKT"
    assert L.leaderboard(stalled, 50)["nonconverged"].max() == 8
    as_read = stalled.assign(fit_converged=pd.array([*stalled["fit_converged"][:-1], None], dtype="boolean"))
    assert (
        L.leaderboard(as_read, 50, "weight_error_scale_free")["competitor"].iloc[0] == "per-step KKT"
    )  # NA: not a failure
    ranked = L.leaderboard(stalled, 50, "weight_error_scale_free", nonconverged=False)
    assert ranked["competitor"].iloc[0] == "spIOC"
    study = load_study(_write(tmp_path, report='[report]\nnonconverged = "ranked"\n'))
    assert not L.counts_nonconverged(study.report)
    with pytest.raises(StudyError, match="'report.nonconverged'.*choose one of"):
        load_study(_write(tmp_path, report='[report]\nnonconverged = "maybe"\n'))


@pytest.mark.parametrize(
    "status, converged",
    [(None, True), ("ok", True), ("step below tol", True), ("maximum iterations reached", False),
     ("ABNORMAL_TERMINATION_IN_LNSRCH", False), ("poor-fit (ok)", False), ("CONVERGENCE: NORM_OF_PROJECTED", True)],
)  # fmt: skip
def test_fit_converged_reads_the_method_status(status, converged):
    from iocbench.study.cell import fit_converged

    assert fit_converged(status) is converged


def test_a_study_names_its_own_metric_file(tmp_path):
    extra = f'[scoring]\nmetrics = ["{PLUGINS / "scaled_metric.py"}:Doubled"]\ntransfer_horizons = [2.0]\n'
    study = load_study(_write(tmp_path, extra=extra, report='[report]\nprimary = "doubled_error"\n'))
    cell = next(c for c in study.cells() if c.method == "spioc" and c.noise == 0.0)
    row = execute_cell(cell)[0]
    assert row["status"] == "ok", row["reason"]
    assert row["doubled_error"] == pytest.approx(2 * row["weight_error_scale_free"], abs=1e-15)
    assert "hash_metrics" in row and cell.identity()["scoring"]["transfer_horizons"] == [2.0]
    (tmp_path / "plain").mkdir()
    plain = load_study(_write(tmp_path / "plain"))
    assert "scoring" not in plain.cells()[0].identity()  # cells of studies without [scoring] keep their ids


@pytest.mark.parametrize(
    "extra, match",
    [
        ('[scoring]\nmetrics = ["{p}:NotAMetric"]\n', "not a subclass of iocbench's Metric"),
        ('[scoring]\nmetrics = ["no_such_metric"]\n', "unknown metric"),
        ("[scoring]\ntransfer_horizons = [0]\n", "'scoring.transfer_horizons'"),
        ("[scoring]\ntransfer_tasks = 0\n", "'scoring.transfer_tasks'"),
        ("[scoring]\nsomething = 1\n", "'scoring.something'.*unknown key"),
    ],
)
def test_bad_scoring_tables_are_refused_in_one_line(tmp_path, extra, match):
    path = _write(tmp_path, extra=extra.replace("{p}", str(PLUGINS / "scaled_metric.py")))
    with pytest.raises(StudyError, match=match) as err:
        load_study(path)
    assert "\n" not in str(err.value) and str(path) in str(err.value)


def test_check_row_rejects_undeclared_columns_and_wrong_dtypes():
    with pytest.raises(ValueError, match="'surprise' is not declared"):
        columns.check_row({"surprise": 1.0})
    with pytest.raises(ValueError, match="'regret'.*not of dtype float"):
        columns.check_row({"regret": "small"})
    columns.check_row({"regret": 0.0, "param_beta": 0.1, "hash_runner": "ab", "fit_converged": None})


def test_the_glossary_lists_every_declared_column_once():
    md = columns.glossary_markdown()
    names = [c.name for c in columns.COLUMNS]
    assert len(names) == len(set(names))
    assert all(f"| `{n}` |" in md for n in names)
    assert md.count("\n") == len(names) + 2
    assert {"weight_error_scale_free", "regret", "test_error", "fit_wall_s"} <= set(columns.rankable())
    assert "status" not in columns.rankable() and "unc_coverage" not in columns.rankable()
