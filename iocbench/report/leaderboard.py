"""Who wins a study: ranks, paired wins/ties/losses, the Friedman test and performance profiles.

Pure functions over a study's result rows (the runner's schema; only each cell's training-point row,
``evaluated_on == "test"``, is used). A leaderboard ranks by one metric: the study's ``[report]
primary`` column, by default the scale-free weight error where the truth is known, else the held-out
test error (:func:`primary_metric`); :data:`METRICS` are the metrics every study is ranked by beside it.
A fit whose ``fit_converged`` is False (its method_status says max-iter, ABNORMAL, poor-fit...) counts
as a failure unless the study sets ``[report] nonconverged = "ranked"``. Terms:

- competitor: a method as the study shows it (its label; with the method parameters that vary
  under one label appended, e.g. ``TTD-IOC (E=2)``).
- problem: one (grid point, seed): the same system, profile, Ts, N, data sizes, noise and seed, so
  every competitor sees the same demonstrations. A grid point (``cell`` below) groups its seeds.
- ties: as the claims define them (:func:`iocbench.report.claims.stats.outcomes`): |a - b| <=
  TIE_RTOL max(a, b), or both below the rows' error floor (fit times have no floor).
- not applicable: a run whose method cannot run on the cell's data (status "not applicable", with the
  reason): left out of ranks and failures, listed by :func:`not_applicable`.
- failures: a run that failed, timed out, was skipped, has no finite value or (by default) did not
  converge. In a problem it ranks
  last (tied with the other failures); in a performance profile its ratio is infinite; in the
  wins/ties/losses it is a missing pair (as in the claims), counted in the ``missing`` column.

Ranks: within each problem, 1 = best, tied competitors share the mean of their places (a tie group is
every competitor tied with the group's best). A competitor's overall rank is its mean rank over grid
points (each grid point's rank the mean over its seeds), with a percentile bootstrap interval over
seeds (seeds resampled within each grid point; fixed generator seed). Friedman test and Nemenyi
critical difference as in Demšar, "Statistical comparisons of classifiers over multiple data sets",
JMLR 7 (2006): blocks are the grid points every competitor ran, each block's values its mean ranks.
Performance profiles as in Dolan and Moré, "Benchmarking optimization software with performance
profiles", Math. Programming 91 (2002): rho_s(tau) = fraction of problems where competitor s is
within a factor tau of the best, with errors floored at the rows' error floor (an exact fit and a
floor-level one are equally good). Floors by the metric's unit (:mod:`iocbench.scoring.columns`): the
rows' ``error_floor`` for trajectory errors, sqrt(eps) for relative ones (weight errors, regret), 0 for
times.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from iocbench.report.claims.stats import FALLBACK_FLOOR, outcomes
from iocbench.scoring import columns

#: grid axes that define a problem (with the seed); the ones a frame lacks are left out
CELL_AXES = ("system", "profile", "Ts", "N", "D_train", "D_val", "D_test", "noise", "scenario")
#: the metrics every study is ranked by (rank table, critical-difference diagram, performance profile):
#: column -> display name with unit
METRICS = {
    "weight_error_scale_free": "scale-free weight error [relative]",
    "regret": "regret [relative true cost]",
    "test_error": "test error e_v [state/input units]",
    "fit_wall_s": "fit time [s]",
}
#: columns whose medians the leaderboard shows: the ranked ones and the unscaled weight error
SHOWN = {**METRICS, "weight_error_max": "max weight error [relative]"}
#: the headline ranking where the truth is known, and where it is not
DEFAULT_PRIMARY = "weight_error_scale_free"
RANK_METRIC = "test_error"
#: ``[report] nonconverged`` values: non-converged fits rank as failures, or by their values
NONCONVERGED = ("failure", "ranked")
#: statuses counted as failures in the leaderboard (skipped is counted too, as not run)
BOOTSTRAP = 2000
ALPHA = 0.05
#: the status of a run whose method cannot run on the data (not a failure)
NOT_APPLICABLE = "not applicable"


def applicable(rows: pd.DataFrame) -> pd.DataFrame:
    """``rows`` without the not-applicable runs."""
    return rows[rows["status"] != NOT_APPLICABLE].reset_index(drop=True) if "status" in rows else rows


def not_applicable(df: pd.DataFrame | None) -> pd.DataFrame:
    """Per competitor: its not-applicable runs and their reasons ("; "-joined, each once)."""
    rows = training_rows(df)
    if rows.empty or "status" not in rows:
        return pd.DataFrame()
    rows = rows.assign(_who=competitors(rows))
    rows = rows[rows["status"] == NOT_APPLICABLE]
    out = [{"competitor": who, "runs": len(g), "reason": "; ".join(dict.fromkeys(g["reason"].astype(str)))}
           for who, g in rows.groupby("_who", sort=True)]  # fmt: skip
    return pd.DataFrame(out)


def training_rows(df: pd.DataFrame | None) -> pd.DataFrame:
    """One row per run: the training point's row (``evaluated_on == "test"``), any status."""
    if df is None or df.empty:
        return pd.DataFrame()
    if "evaluated_on" in df:
        df = df[df["evaluated_on"] == "test"]
    return df.reset_index(drop=True)


def competitors(df: pd.DataFrame) -> pd.Series:
    """The competitor name of each row: its label, plus ``k=v`` of the ``param_*`` columns that take
    more than one value under that label."""
    label = df["method_label"] if "method_label" in df else df["method"]
    label = label.where(label.notna() & (label.astype(str) != ""), df["method"]).astype(str)
    params = [c for c in df.columns if c.startswith("param_")]
    out = label.copy()
    for name, g in df.groupby(label, sort=True):
        counts = g[params].astype(str).nunique()
        varying = [c for c in params if counts[c] > 1]
        if varying:
            suffix = [", ".join(f"{c[6:]}={_short(v)}" for c, v in zip(varying, r)) for r in g[varying].to_numpy()]
            out.loc[g.index] = [f"{name} ({x})" for x in suffix]
    return out


def _short(v) -> str:
    if isinstance(v, float) and v.is_integer():
        return str(int(v))
    return f"{v:g}" if isinstance(v, float) else str(v)


def primary_metric(df: pd.DataFrame | None, report: dict | None = None) -> str:
    """The column the headline leaderboard ranks by: the study's ``[report] primary``, else
    :data:`DEFAULT_PRIMARY` when some run has a finite value of it (the truth is known), else the
    held-out test error."""
    chosen = (report or {}).get("primary")
    if chosen:
        return str(chosen)
    rows = training_rows(df)
    if DEFAULT_PRIMARY in rows and np.isfinite(pd.to_numeric(rows[DEFAULT_PRIMARY], errors="coerce")).any():
        return DEFAULT_PRIMARY
    return RANK_METRIC


def counts_nonconverged(report: dict | None = None) -> bool:
    """True (the default) when a non-converged fit ranks as a failure (``[report] nonconverged``)."""
    return (report or {}).get("nonconverged", "failure") == "failure"


def not_converged(rows: pd.DataFrame) -> np.ndarray:
    """(len(rows),) True where ``fit_converged`` is False (missing, None or NA: not known to have failed)."""
    if "fit_converged" not in rows:
        return np.zeros(len(rows), bool)
    return np.array([v is not None and v is not pd.NA and not bool(v) for v in rows["fit_converged"]], bool)


def metric_name(metric: str) -> str:
    """The display name of a metric column (with its unit)."""
    if metric in SHOWN:
        return SHOWN[metric]
    c = columns.column(metric)
    return f"{metric} [{c.unit}]" if c is not None and c.unit else metric


def _floor_kind(metric: str) -> str:
    """ "time", "error" (the rows' error floor applies) or "relative" (sqrt(eps)), by the column's unit."""
    c = columns.column(metric)
    unit = c.unit if c is not None else ""
    return "time" if unit == "s" else "error" if unit == columns.E9 else "relative"


def cell_axes(df: pd.DataFrame) -> list[str]:
    """The grid axes the rows carry (those of :data:`CELL_AXES`)."""
    return [c for c in CELL_AXES if c in df.columns]


def problem_table(df: pd.DataFrame, metric: str, nonconverged: bool = True) -> dict:
    """The runs as matrices over problems x competitors.

    Returns {"index": DataFrame of the problems' cell axes and seed, "names": competitor names (sorted),
    "value": (P, K) metric values (NaN where the run failed, has no finite value or, with
    ``nonconverged``, did not converge), "present": (P, K) a run exists (any status), "floor": (P,) the
    problem's floor (module docstring), "method": {competitor: method id}}."""
    rows = applicable(training_rows(df))
    if rows.empty:
        return {"index": pd.DataFrame(), "names": [], "value": np.zeros((0, 0)), "present": np.zeros((0, 0), bool),
                "floor": np.zeros(0), "method": {}}  # fmt: skip
    rows = rows.assign(_who=competitors(rows))
    axes = [*cell_axes(rows), "seed"]
    value = pd.to_numeric(rows[metric], errors="coerce").astype(float) if metric in rows else np.nan
    ok = rows["status"].eq("ok") if "status" in rows else True
    if nonconverged:
        ok = ok & ~not_converged(rows)
    rows = rows.assign(_v=np.where(ok & np.isfinite(value), value, np.nan))
    kind = _floor_kind(metric)
    if kind == "time":
        rows = rows.assign(_f=0.0)
    elif kind == "relative":
        rows = rows.assign(_f=FALLBACK_FLOOR)
    elif "error_floor" in rows:
        f = pd.to_numeric(rows["error_floor"], errors="coerce").astype(float)
        rows = rows.assign(_f=np.where(np.isfinite(f) & (f > 0), f, FALLBACK_FLOOR))
    else:
        rows = rows.assign(_f=FALLBACK_FLOOR)
    keyed = rows.groupby([*axes, "_who"], sort=True, dropna=False).agg(_v=("_v", "first"), _f=("_f", "max"))
    wide = keyed["_v"].unstack("_who")
    present = keyed["_f"].unstack("_who").notna()
    floor = keyed["_f"].groupby(level=list(range(len(axes))), dropna=False).max().reindex(wide.index)
    names = sorted(wide.columns)
    return {
        "index": wide.index.to_frame(index=False),
        "names": names,
        "value": wide[names].to_numpy(float),
        "present": present[names].to_numpy(bool),
        "floor": floor.to_numpy(float),
        "method": rows.groupby("_who")["method"].first().to_dict(),
    }


def tie_ranks(values, floor: float = 0.0, present=None) -> np.ndarray:
    """Ranks (1 = smallest) of one problem's values; NaN values (failures) rank last, tied; competitors
    not ``present`` get NaN. Tied values (module docstring) share the mean of their places."""
    v = np.asarray(values, float)
    present = np.ones(v.shape, bool) if present is None else np.asarray(present, bool)
    ranks = np.full(v.shape, np.nan)
    good = [i for i in np.argsort(v, kind="stable") if present[i] and np.isfinite(v[i])]
    place, i = 0, 0
    while i < len(good):
        j = i + 1
        while j < len(good) and outcomes([v[good[i]]], [v[good[j]]], [floor])[0] == 0:
            j += 1
        ranks[good[i:j]] = place + (j - i + 1) / 2
        place, i = place + (j - i), j
    failed = present & ~np.isfinite(v)
    ranks[failed] = place + (failed.sum() + 1) / 2
    return ranks


def problem_ranks(table: dict) -> np.ndarray:
    """(P, K) ranks of every problem of :func:`problem_table` (NaN: competitor absent)."""
    return np.array([tie_ranks(v, f, p) for v, f, p in zip(table["value"], table["floor"], table["present"])]).reshape(
        table["value"].shape
    )


def _cells(table: dict) -> list[np.ndarray]:
    """Row indices of each grid point (the problems that differ only by seed)."""
    idx = table["index"]
    axes = [c for c in idx.columns if c != "seed"]
    if idx.empty:
        return []
    if not axes:
        return [np.arange(len(idx))]
    return [np.asarray(g, int) for g in idx.groupby(axes, sort=True, dropna=False).indices.values()]


def cell_ranks(table: dict, ranks: np.ndarray | None = None) -> np.ndarray:
    """(C, K) mean rank over seeds per grid point (NaN where a competitor never ran there)."""
    ranks = problem_ranks(table) if ranks is None else ranks
    k = len(table["names"])
    cells = _cells(table)
    if not cells or k == 0:
        return np.zeros((len(cells), k))
    with np.errstate(all="ignore"), _quiet():
        return np.array([np.nanmean(ranks[rows], axis=0) for rows in cells]).reshape(len(cells), k)


class _quiet:
    """Silence numpy's 'mean of empty slice' for all-NaN columns (they stay NaN)."""

    def __enter__(self):
        import warnings

        self._w = warnings.catch_warnings()
        self._w.__enter__()
        warnings.simplefilter("ignore", RuntimeWarning)

    def __exit__(self, *exc):
        self._w.__exit__(*exc)


def mean_rank(table: dict, n_boot: int = BOOTSTRAP, seed: int = 0) -> pd.DataFrame:
    """Per competitor: mean rank over grid points and its 95 % bootstrap interval over seeds.

    Columns competitor, rank, rank_low, rank_high; sorted best first."""
    ranks = problem_ranks(table)
    k = len(table["names"])
    cols = ["competitor", "rank", "rank_low", "rank_high"]
    if ranks.size == 0:
        return pd.DataFrame(columns=cols)
    rng = np.random.default_rng(seed)
    total, count = np.zeros((n_boot, k)), np.zeros((n_boot, k))
    with _quiet():
        for rows in _cells(table):
            sample = ranks[rows][rng.integers(0, len(rows), size=(n_boot, len(rows)))]  # (B, n, K)
            m = np.nanmean(sample, axis=1)
            total += np.nan_to_num(m)
            count += np.isfinite(m)
        boot = total / np.where(count > 0, count, np.nan)
        point = np.nanmean(cell_ranks(table, ranks), axis=0)
        lo, hi = np.nanpercentile(boot, 2.5, axis=0), np.nanpercentile(boot, 97.5, axis=0)
    out = pd.DataFrame({"competitor": table["names"], "rank": point, "rank_low": lo, "rank_high": hi})
    return out.sort_values(["rank", "competitor"], kind="stable").reset_index(drop=True)


def wins_ties_losses(table: dict) -> pd.DataFrame:
    """Paired outcomes of every competitor (rows) against every other (columns) over the problems both
    finished: a DataFrame of (wins, ties, losses, missing) tuples; the diagonal is None."""
    names, v, present = table["names"], table["value"], table["present"]
    out = pd.DataFrame(None, index=names, columns=names, dtype=object)
    for i, a in enumerate(names):
        for j, b in enumerate(names):
            if i == j:
                continue
            both = present[:, i] & present[:, j]
            done = both & np.isfinite(v[:, i]) & np.isfinite(v[:, j])
            o = outcomes(v[done, i], v[done, j], table["floor"][done])
            out.loc[a, b] = (int((o > 0).sum()), int((o == 0).sum()), int((o < 0).sum()), int((both & ~done).sum()))
    return out


def q_alpha(k: int, alpha: float = ALPHA) -> float:
    """Nemenyi critical value q_alpha for k competitors: the studentized range quantile / sqrt(2)
    (Demšar 2006, Table 5a: 1.960, 2.343, 2.569 for k = 2, 3, 4 at alpha = 0.05)."""
    from scipy.stats import studentized_range

    return float(studentized_range.ppf(1 - alpha, k, np.inf) / math.sqrt(2))


def friedman(table: dict, alpha: float = ALPHA) -> dict:
    """Friedman test over the grid points every competitor ran (blocks) and the Nemenyi critical
    difference CD = q_alpha sqrt(k (k + 1) / (6 N)) (Demšar 2006, eq. of Section 3.2.2).

    Returns {"k", "blocks", "statistic", "p", "cd", "ranks": {competitor: mean rank over those blocks},
    "note"}; statistic and p are NaN (with a note) for fewer than 3 competitors or 2 blocks."""
    names = table["names"]
    c = cell_ranks(table)
    complete = c[np.isfinite(c).all(axis=1)] if c.size else c.reshape(0, len(names))
    k, n = len(names), len(complete)
    out = {"k": k, "blocks": n, "statistic": math.nan, "p": math.nan, "cd": math.nan, "ranks": {}, "note": ""}
    if n:
        out["ranks"] = dict(zip(names, complete.mean(axis=0).tolist()))
        out["cd"] = q_alpha(k, alpha) * math.sqrt(k * (k + 1) / (6 * n)) if k >= 2 else math.nan
    if k < 3 or n < 2:
        out["note"] = f"Friedman test needs >= 3 competitors and >= 2 grid points ({k} and {n} here)"
        return out
    if np.all(complete == complete[:, :1]):
        out.update(statistic=0.0, p=1.0, note="every competitor has the same rank in every grid point")
        return out
    from scipy.stats import friedmanchisquare

    res = friedmanchisquare(*complete.T)
    out.update(statistic=float(res.statistic), p=float(res.pvalue))
    return out


def performance_ratios(table: dict) -> np.ndarray:
    """(P, K) Dolan-Moré ratios max(t, floor) / min over competitors of max(t, floor); inf for a failed
    run, NaN for an absent one; problems no competitor finished are dropped."""
    v = table["value"]
    if v.size == 0:
        return v
    t = np.maximum(v, table["floor"][:, None])
    t = np.where(np.isfinite(v), t, np.nan)
    keep = np.isfinite(t).any(axis=1)
    t, present = t[keep], table["present"][keep]
    best = np.nanmin(t, axis=1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(best > 0, t / best, np.where(t > 0, np.inf, 1.0))
    r = np.where(np.isfinite(t), r, np.inf)
    return np.where(present, r, np.nan)


def profile_curve(ratios, taus) -> np.ndarray:
    """(len(taus), K) fraction of the problems each competitor ran where its ratio is <= tau."""
    r = np.asarray(ratios, float)
    taus = np.asarray(taus, float)
    ran = np.isfinite(r) | np.isinf(r)
    n = np.maximum(ran.sum(axis=0), 1)
    return np.array([((r <= tau) & ran).sum(axis=0) / n for tau in taus]).reshape(len(taus), r.shape[1])


def _median_iqr(values) -> tuple[float, float]:
    x = np.asarray(values, float)
    x = x[np.isfinite(x)]
    if not x.size:
        return math.nan, math.nan
    q1, med, q3 = np.percentile(x, [25, 50, 75])
    return float(med), float(q3 - q1)


def leaderboard(
    df: pd.DataFrame, n_boot: int = BOOTSTRAP, metric: str | None = None, nonconverged: bool = True
) -> pd.DataFrame:
    """One row per competitor, best mean rank of ``metric`` (default :func:`primary_metric`) first: rank
    and its interval, median and IQR of each of :data:`SHOWN` over the runs that finished, runs, seeds,
    failures (runs not ``ok``) and non-converged runs (``fit_converged`` False)."""
    metric = metric or primary_metric(df)
    table = problem_table(df, metric, nonconverged)
    ranks = mean_rank(table, n_boot)
    if ranks.empty:
        return ranks
    rows = applicable(training_rows(df))
    rows = rows.assign(_who=competitors(rows))
    out = []
    for rec in ranks.itertuples(index=False):
        g = rows[rows["_who"] == rec.competitor]
        ok = g[g["status"] == "ok"] if "status" in g else g
        entry = {"competitor": rec.competitor, "method": table["method"].get(rec.competitor),
                 "rank": rec.rank, "rank_low": rec.rank_low, "rank_high": rec.rank_high}  # fmt: skip
        for m in SHOWN:
            vals = pd.to_numeric(ok[m], errors="coerce") if m in ok else pd.Series(dtype=float)
            entry[f"{m}_median"], entry[f"{m}_iqr"] = _median_iqr(vals)
        entry["runs"] = len(g)
        entry["seeds"] = int(g["seed"].nunique()) if "seed" in g else 0
        entry["failures"] = int((g["status"] != "ok").sum()) if "status" in g else 0
        entry["nonconverged"] = int(not_converged(ok).sum())
        out.append(entry)
    return pd.DataFrame(out)


def metric_ranks(df: pd.DataFrame, nonconverged: bool = True, n_boot: int = BOOTSTRAP) -> pd.DataFrame:
    """Per competitor (rows, sorted) and metric of :data:`METRICS`: its mean rank by that metric
    (columns ``{metric}_rank``, ``{metric}_low``, ``{metric}_high``)."""
    out = None
    for m in METRICS:
        r = mean_rank(problem_table(df, m, nonconverged), n_boot).set_index("competitor")
        r = r.rename(columns={"rank": f"{m}_rank", "rank_low": f"{m}_low", "rank_high": f"{m}_high"})
        out = r if out is None else out.join(r, how="outer")
    return pd.DataFrame() if out is None else out.sort_index()


def cell_table(df: pd.DataFrame, metric: str | None = None, nonconverged: bool = True) -> pd.DataFrame:
    """Per grid point and competitor: mean rank over seeds of ``metric`` (default
    :func:`primary_metric`), medians of :data:`SHOWN`, seeds and failures; grid axes that take one value
    in the whole study are left out."""
    table = problem_table(df, metric or primary_metric(df), nonconverged)
    if not table["names"]:
        return pd.DataFrame()
    crank = cell_ranks(table)
    idx = table["index"]
    axes = [c for c in idx.columns if c != "seed"]
    cells = _cells(table)
    rows = applicable(training_rows(df))
    rows = rows.assign(_who=competitors(rows))
    varying = [a for a in axes if rows[a].astype(str).nunique() > 1] or axes[:1]
    out = []
    for ci, members in enumerate(cells):
        point = idx.iloc[members[0]][axes].to_dict()
        sel = np.ones(len(rows), bool)
        for a in axes:
            sel &= (rows[a].astype(str) == str(point[a])).to_numpy()
        g_cell = rows[sel]
        for k, name in enumerate(table["names"]):
            g = g_cell[g_cell["_who"] == name]
            if g.empty:
                continue
            ok = g[g["status"] == "ok"]
            entry = {a: point[a] for a in varying}
            entry.update({"competitor": name, "mean rank": crank[ci, k]})
            for m in SHOWN:
                entry[f"{m}_median"] = float(pd.to_numeric(ok[m], errors="coerce").median()) if m in ok else math.nan
            entry["seeds"], entry["failures"] = int(g["seed"].nunique()), int((g["status"] != "ok").sum())
            out.append(entry)
    return pd.DataFrame(out)
