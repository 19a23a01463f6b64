"""The leaderboard of one study as the report shows it: tables (display names, formatted numbers) and the
names of its figures; the statistics are :mod:`iocbench.report.leaderboard`'s. ``report``: the study's
``[report]`` table (its ``primary`` metric and ``nonconverged`` choice; None: the defaults)."""

from __future__ import annotations

import math

import pandas as pd

from iocbench.report import leaderboard as L
from iocbench.report.tables import fmt_number, table_model

#: the leaderboard's figures (registered in iocbench.report.figures.leaderboard), in display order
FIGURES = ("performance_profiles", "critical_difference")


def _spread(median: float, iqr: float) -> str:
    if not math.isfinite(median):
        return "–"
    return f"{fmt_number(median)} (IQR {fmt_number(iqr)})"


def _interval(rank: float, lo: float, hi: float) -> str:
    if not math.isfinite(rank):
        return "–"
    if abs(hi - lo) < 5e-3:
        return f"{rank:.2f}"
    return f"{rank:.2f} [{lo:.2f}, {hi:.2f}]"


def _ranking(df: pd.DataFrame, report: dict | None) -> tuple[str, bool]:
    return L.primary_metric(df, report), L.counts_nonconverged(report)


def leaderboard_frame(df: pd.DataFrame, n_boot: int = L.BOOTSTRAP, report: dict | None = None) -> pd.DataFrame:
    """The leaderboard with display columns (one row per competitor, best first by the primary metric)."""
    metric, nonconv = _ranking(df, report)
    lb = L.leaderboard(df, n_boot, metric, nonconv)
    if lb.empty:
        return lb
    out = pd.DataFrame({"place": range(1, len(lb) + 1), "method": lb["competitor"]})
    out[f"mean rank of {L.metric_name(metric)} [95 % bootstrap interval]"] = [
        _interval(r, lo, hi) for r, lo, hi in zip(lb["rank"], lb["rank_low"], lb["rank_high"])
    ]
    for m, name in L.SHOWN.items():
        out[f"{name}: median (IQR)"] = [_spread(a, b) for a, b in zip(lb[f"{m}_median"], lb[f"{m}_iqr"])]
    out["seeds"] = lb["seeds"].astype(int)
    out["runs"] = lb["runs"].astype(int)
    out["failed runs"] = lb["failures"].astype(int)
    out["non-converged runs"] = lb["nonconverged"].astype(int)
    return out


def metric_ranks_frame(df: pd.DataFrame, report: dict | None = None, n_boot: int = L.BOOTSTRAP) -> pd.DataFrame:
    """Mean rank of every competitor by each metric of :data:`L.METRICS`, in the headline order."""
    metric, nonconv = _ranking(df, report)
    ranks = L.metric_ranks(df, nonconv, n_boot)
    if ranks.empty:
        return ranks
    order = list(L.mean_rank(L.problem_table(df, metric, nonconv), n_boot=1)["competitor"])
    ranks = ranks.reindex([c for c in order if c in ranks.index])
    out = pd.DataFrame({"method": ranks.index})
    for m, name in L.METRICS.items():
        cols = [f"{m}_rank", f"{m}_low", f"{m}_high"]
        out[f"rank by {name}"] = [_interval(*v) for v in ranks[cols].to_numpy(float)]
    return out


def wtl_frame(df: pd.DataFrame, report: dict | None = None) -> pd.DataFrame:
    """Wins / ties / losses of each method (row) against each other (column) by the primary metric, in
    leaderboard order."""
    metric, nonconv = _ranking(df, report)
    table = L.problem_table(df, metric, nonconv)
    if not table["names"]:
        return pd.DataFrame()
    order = list(L.mean_rank(table, n_boot=1)["competitor"])
    wtl = L.wins_ties_losses(table).loc[order, order]
    out = pd.DataFrame({"method": order})
    for b in order:
        out[f"against {b}"] = [_wtl(wtl.loc[a, b]) if a != b else "–" for a in order]
    return out


def _wtl(cell) -> str:
    w, t, lo, m = cell
    return f"{w} / {t} / {lo}" + (f" ({m} missing)" if m else "")


def cell_frame(df: pd.DataFrame, report: dict | None = None) -> pd.DataFrame:
    """The per-(system, profile, grid point) table with display names (ranks by the primary metric)."""
    t = L.cell_table(df, *_ranking(df, report))
    if t.empty:
        return t
    names = {f"{m}_median": f"{n} (median)" for m, n in L.SHOWN.items()}
    names.update({"competitor": "method", "failures": "failed runs"})
    return t.rename(columns=names)


def friedman_text(df: pd.DataFrame, report: dict | None = None) -> str:
    """One sentence: the Friedman test's result on the primary metric and the critical difference, or
    why there is none."""
    metric, nonconv = _ranking(df, report)
    res = L.friedman(L.problem_table(df, metric, nonconv))
    if not math.isfinite(res["p"]):
        return res["note"] + "." if res["note"] else ""
    verdict = "the methods' ranks differ significantly" if res["p"] <= L.ALPHA else "no significant difference"
    return (
        f"Friedman test of the ranks by {L.metric_name(metric)} over {res['blocks']} grid points and "
        f"{res['k']} methods: chi2 = {res['statistic']:.2f}, "
        f"p = {res['p']:.2g} ({verdict} at alpha = {L.ALPHA}); Nemenyi critical difference CD = {res['cd']:.2f} "
        "mean-rank units."
    )


def ranking_sentence(df: pd.DataFrame, report: dict | None = None) -> str:
    """Which metric the headline ranking uses, and why (the study's choice or the default)."""
    metric, nonconv = _ranking(df, report)
    why = (
        "the study's [report] primary"
        if (report or {}).get("primary")
        else "the default where the true weights are known"
        if metric == L.DEFAULT_PRIMARY
        else "the default where no true weights are known"
    )
    fails = "count as failures" if nonconv else "are ranked by their values"
    return f"Ranked by {L.metric_name(metric)} ({why}); non-converged fits {fails}."


def axis_frame(df: pd.DataFrame, report: dict | None = None, n_boot: int = 200) -> pd.DataFrame:
    """A leaderboard per robustness axis (:mod:`iocbench.report.severity`; the nominal cells in each):
    one row per (axis, competitor), best first by the primary metric, with its medians and its
    not-applicable runs; empty unless the rows depart on at least two axes."""
    from iocbench.report import severity

    rows = L.training_rows(df)
    panels = severity.axis_rows(rows) if not rows.empty and "scenario" in rows else {}
    if len(panels) < 2:
        return pd.DataFrame()
    out = []
    for axis, sub in panels.items():
        lb = leaderboard_frame(sub.drop(columns=["axis", "severity", "severity_label"]), n_boot, report)
        if lb.empty:
            continue
        na = L.not_applicable(sub)
        na_runs = dict(zip(na["competitor"], na["runs"])) if not na.empty else {}
        lb.insert(0, "axis", axis)
        lb["not applicable runs"] = [int(na_runs.get(m, 0)) for m in lb["method"]]
        out.append(lb)
    return pd.concat(out, ignore_index=True) if out else pd.DataFrame()


def leaderboard_tables(df: pd.DataFrame, key: str, report: dict | None = None) -> list[dict]:
    """The table models of one study's leaderboard (``key``: a unique id prefix)."""
    lb, na = leaderboard_frame(df, report=report), L.not_applicable(df)
    if lb.empty and na.empty:
        return []
    na_tables = [
        table_model(
            na.rename(columns={"competitor": "method", "runs": "runs not applicable"}),
            "Runs whose method cannot run on the cell's data (what is observed, the grid): not ranked, not failures",
            heading="Not applicable",
            table_id=f"{key}-not-applicable",
            csv_name=f"{key}-not-applicable.csv",
        )
    ] if not na.empty else []  # fmt: skip
    if lb.empty:
        return na_tables
    metric, nonconv = _ranking(df, report)
    name = L.metric_name(metric)
    fails = "a failed or non-converged run ranks last" if nonconv else "a failed run ranks last"
    na_tables = _axis_tables(df, key, report) + na_tables  # the per-axis leaderboard, then the n/a runs
    return [
        table_model(
            lb,
            f"{ranking_sentence(df, report)} Methods by mean rank of {name} over grid points (1 = best; ties "
            f"shared; {fails}); medians and interquartile ranges over the runs that finished",
            table_id=f"{key}-leaderboard",
            collapse=50,
            csv_name=f"{key}-leaderboard.csv",
        ),
        table_model(
            metric_ranks_frame(df, report),
            "Mean rank of every method by each metric (1 = best; 95 % bootstrap interval over seeds), in the "
            "headline order: a method that predicts well but does not recover the weights shows it here",
            heading="Ranks by metric",
            table_id=f"{key}-ranks",
            collapse=50,
            csv_name=f"{key}-ranks-by-metric.csv",
        ),
        table_model(
            wtl_frame(df, report),
            "Wins / ties / losses of the row's method against the column's on the same problems (grid point "
            f"and seed), {name}; ties as the claims define them",
            heading="Head to head",
            table_id=f"{key}-wtl",
            collapse=50,
            csv_name=f"{key}-head-to-head.csv",
        ),
        table_model(
            cell_frame(df, report),
            "Per grid point: mean rank over seeds and medians of every method",
            heading="By system, profile and grid point",
            table_id=f"{key}-cells",
            csv_name=f"{key}-grid-points.csv",
        ),
    ] + na_tables


def _axis_tables(df: pd.DataFrame, key: str, report: dict | None) -> list[dict]:
    """The per-axis leaderboard's table model ([] for a study without robustness axes)."""
    axes = axis_frame(df, report)
    if axes.empty:
        return []
    return [
        table_model(
            axes,
            "A leaderboard per robustness axis: the methods ranked on the nominal cells and that axis's departures "
            "only (mean rank of the primary metric over its grid points and seeds); a method not applicable on some "
            "of them is ranked on the rest, its not-applicable runs counted",
            heading="By robustness axis",
            table_id=f"{key}-axes",
            collapse=50,
            csv_name=f"{key}-by-axis.csv",
        )
    ]
