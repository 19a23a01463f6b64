"""The leaderboard of one study as the report shows it: tables (display names, formatted numbers) and the
names of its figures; the statistics are :mod:`iocbench.report.leaderboard`'s."""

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


def leaderboard_frame(df: pd.DataFrame, n_boot: int = L.BOOTSTRAP) -> pd.DataFrame:
    """The leaderboard with display columns (one row per competitor, best first)."""
    lb = L.leaderboard(df, n_boot)
    if lb.empty:
        return lb
    out = pd.DataFrame({"place": range(1, len(lb) + 1), "method": lb["competitor"]})
    out["mean rank [95 % bootstrap interval]"] = [
        _interval(r, lo, hi) for r, lo, hi in zip(lb["rank"], lb["rank_low"], lb["rank_high"])
    ]
    for m, name in L.METRICS.items():
        out[f"{name}: median (IQR)"] = [_spread(a, b) for a, b in zip(lb[f"{m}_median"], lb[f"{m}_iqr"])]
    out["seeds"] = lb["seeds"].astype(int)
    out["runs"] = lb["runs"].astype(int)
    out["failed runs"] = lb["failures"].astype(int)
    return out


def wtl_frame(df: pd.DataFrame) -> pd.DataFrame:
    """Wins / ties / losses of each method (row) against each other (column), in leaderboard order."""
    table = L.problem_table(df, L.RANK_METRIC)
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


def cell_frame(df: pd.DataFrame) -> pd.DataFrame:
    """The per-(system, profile, grid point) table with display names."""
    t = L.cell_table(df)
    if t.empty:
        return t
    names = {f"{m}_median": f"{n} (median)" for m, n in L.METRICS.items()}
    names.update({"competitor": "method", "failures": "failed runs"})
    return t.rename(columns=names)


def friedman_text(df: pd.DataFrame) -> str:
    """One sentence: the Friedman test's result and the critical difference, or why there is none."""
    res = L.friedman(L.problem_table(df, L.RANK_METRIC))
    if not math.isfinite(res["p"]):
        return res["note"] + "." if res["note"] else ""
    verdict = "the methods' ranks differ significantly" if res["p"] <= L.ALPHA else "no significant difference"
    return (
        f"Friedman test over {res['blocks']} grid points and {res['k']} methods: chi2 = {res['statistic']:.2f}, "
        f"p = {res['p']:.2g} ({verdict} at alpha = {L.ALPHA}); Nemenyi critical difference CD = {res['cd']:.2f} "
        "mean-rank units."
    )


def leaderboard_tables(df: pd.DataFrame, key: str) -> list[dict]:
    """The table models of one study's leaderboard (``key``: a unique id prefix)."""
    lb, na = leaderboard_frame(df), L.not_applicable(df)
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
    return [
        table_model(
            lb,
            "Methods by mean rank of held-out test error over grid points (1 = best; ties shared; a failed run "
            "ranks last); medians and interquartile ranges over the runs that finished",
            table_id=f"{key}-leaderboard",
            collapse=50,
            csv_name=f"{key}-leaderboard.csv",
        ),
        table_model(
            wtl_frame(df),
            "Wins / ties / losses of the row's method against the column's on the same problems (grid point "
            "and seed), held-out test error; ties as the claims define them",
            heading="Head to head",
            table_id=f"{key}-wtl",
            collapse=50,
            csv_name=f"{key}-head-to-head.csv",
        ),
        table_model(
            cell_frame(df),
            "Per grid point: mean rank over seeds and medians of every method",
            heading="By system, profile and grid point",
            table_id=f"{key}-cells",
            csv_name=f"{key}-grid-points.csv",
        ),
    ] + na_tables
