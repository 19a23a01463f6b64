"""Verdict rules that can fail: paired comparisons over independent draws, ties, floors and missing cells.

Every comparison pairs two methods (or two settings) on the SAME data: rows with the same system,
profile, seed and data parameters see the same demonstrations (seeds derive from the data only).
A paired test counts independent draws only: pairs whose rows share the draw of their demonstrations
(the same ``seed_train``, ``seed_val``, ``seed_test``: a study with ``pairing = "common"``, where every
cell at one seed has the same draw) are one pair, the median of theirs (:func:`independent`).

- Ties: two errors a, b are tied when |a - b| <= TIE_RTOL max(a, b), or when both are below the
  error floor. TIE_RTOL = 1e-3 is the tolerance within which a rerun of the same cell on another
  machine reproduces its errors (BLAS and solver-tolerance differences; tests/test_reference.py):
  a smaller difference is not a result. A tie is not a win.
- Floor: the row's ``error_floor`` (max(10 x the error of the TRUE weights on the same demos,
  sqrt(eps) x RMS of the trajectories); an estimate fitted by least squares of the KKT residual is
  located only to ~sqrt(eps) relative). Rows without it use FALLBACK_FLOOR = sqrt(eps) (unit-scale
  trajectories).
- "A below B" for a group of pairs (one pair per seed): one-sided sign test of wins against losses
  (ties dropped, scipy ``binomtest``). holds: p <= ALPHA; does not hold: wins <= half the pairs;
  partly: otherwise (favourable, too few seeds to be significant: with 5 seeds all must win, p = 1/32).
  With the median of the ratios max(a, floor) / max(b, floor) and a distribution-free interval.
- Multiplicity: a claim states the raw p of the test deciding it (``p``); the claims table adjusts
  them by :func:`holm` across the table (each kind: the paper's claims, the suite's checks), and a
  "holds" decided at ALPHA stands only if the adjusted p is at most ALPHA
  (:meth:`iocbench.report.claims.types.Claim.adjusted`).
- Missing: a pair whose other half is missing, failed, skipped or NaN counts as missing; a group
  or claim with missing pairs is never "holds" (at best "partly"), one without any pair "no data".
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pandas as pd

from iocbench.report.claims.types import Verdict

ALPHA = 0.05
TIE_RTOL = 1e-3
FALLBACK_FLOOR = float(np.sqrt(np.finfo(float).eps))
HOLDS, PARTLY, FAILS, NODATA = Verdict.HOLDS, Verdict.PARTLY, Verdict.FAILS, Verdict.NODATA


def holm(pvalues) -> np.ndarray:
    """Holm's step-down adjusted p-values (S. Holm, "A simple sequentially rejective multiple test
    procedure", Scandinavian Journal of Statistics, 1979): with the m finite p-values sorted ascending,
    p~_(i) = max_{j <= i} min(1, (m - j + 1) p_(j)); rejecting where p~ <= alpha controls the
    family-wise error rate at alpha. NaN entries are no hypothesis: they stay NaN and do not count in m."""
    p = np.asarray(pvalues, float).ravel()
    out = np.full(p.shape, math.nan)
    idx = np.flatnonzero(np.isfinite(p))
    m = idx.size
    if m:
        order = idx[np.argsort(p[idx], kind="stable")]
        steps = np.minimum(1.0, (m - np.arange(m)) * p[order])
        out[order] = np.maximum.accumulate(steps)
    return out


def floors(df: pd.DataFrame) -> np.ndarray:
    if df is None or df.empty:
        return np.zeros(0)
    if "error_floor" not in df:
        return np.full(len(df), FALLBACK_FLOOR)
    f = pd.to_numeric(df["error_floor"], errors="coerce").to_numpy(float)
    return np.where(np.isfinite(f) & (f > 0), f, FALLBACK_FLOOR)


def usable(df: pd.DataFrame, metric: str) -> pd.Series:
    """Rows that finished with a finite ``metric``."""
    ok = df["status"] == "ok" if "status" in df else pd.Series(True, index=df.index)
    return ok & np.isfinite(pd.to_numeric(df[metric], errors="coerce").astype(float))


#: the row columns that identify a cell's draw of demonstrations
DRAWS = ("seed_train", "seed_val", "seed_test")


def independent(
    pairs: pd.DataFrame, draws: Sequence[str], values: Sequence[str], floor: str | None = None
) -> pd.DataFrame:
    """One row per independent draw: the rows of ``pairs`` with equal ``draws`` columns (which share
    their demonstrations) collapsed to the median of each ``values`` column (the largest ``floor``, the
    first row's other columns); ``pairs`` unchanged without draw columns (rows from before the seeds
    were stored) or when no two rows share a draw."""
    draws = [d for d in draws if d in pairs]
    if not draws or pairs.empty or not pairs.duplicated(subset=draws).any():
        return pairs
    agg: dict = {c: "first" for c in pairs.columns if c not in draws}  # the first row's other columns
    agg.update({v: "median" for v in values})
    if floor is not None:
        agg[floor] = "max"
    return pairs.groupby(draws, sort=False, dropna=False).agg(agg).reset_index()[list(pairs.columns)]


def pair(a: pd.DataFrame, b: pd.DataFrame, metric: str, keys=("seed",), metric_b: str | None = None) -> dict:
    """Pair rows of ``a`` and ``b`` on ``keys``: {"a", "b", "floor" arrays over complete pairs of
    independent draws (:func:`independent`), "rows": the complete pairs before that, "missing": keys
    present in either side (any status) without a usable partner}."""
    metric_b = metric_b or metric
    keys = list(keys)
    draws = [d for d in DRAWS if d not in keys and a is not None and d in a and b is not None and d in b]

    def side(df, m):
        if df is None or df.empty:
            return pd.DataFrame(columns=[*keys, *draws, "v", "f", "ok"])
        return pd.DataFrame(
            {
                **{k: df[k].to_numpy() for k in keys},
                **{d: df[d].to_numpy() for d in draws},
                "v": pd.to_numeric(df[m], errors="coerce").to_numpy(float),
                "f": floors(df),
                "ok": usable(df, m).to_numpy(bool),
            }
        ).drop_duplicates(subset=keys)

    both = side(a, metric).merge(side(b, metric_b), on=keys, how="outer", suffixes=("_a", "_b"))
    good = both["ok_a"].eq(True) & both["ok_b"].eq(True)
    done = both[good].assign(f=lambda d: np.maximum(d["f_a"].to_numpy(float), d["f_b"].to_numpy(float)))
    missing = [tuple(r) for r in both.loc[~good, keys].itertuples(index=False)]
    ids = [f"{d}_{side}" for d in draws for side in ("a", "b")]
    free = independent(done, ids, ["v_a", "v_b"], "f")
    return {
        "a": free["v_a"].to_numpy(float),
        "b": free["v_b"].to_numpy(float),
        "floor": free["f"].to_numpy(float),
        "rows": len(done),
        "missing": missing,
    }


def outcomes(a, b, floor) -> np.ndarray:
    """Per pair: +1 a below b, -1 a above b, 0 tie (module docstring)."""
    a, b, floor = (np.asarray(v, float) for v in (a, b, floor))
    tie = (np.abs(a - b) <= TIE_RTOL * np.maximum(a, b)) | (np.maximum(a, b) <= floor)
    return np.where(tie, 0, np.where(a < b, 1, -1))


def sign_test(wins: int, losses: int) -> float:
    """One-sided sign-test p-value for wins > losses (ties dropped); 1 without informative pairs."""
    from scipy.stats import binomtest

    n = wins + losses
    return float(binomtest(wins, n, 0.5, alternative="greater").pvalue) if n else 1.0


def median_interval(values, level: float = 0.9) -> tuple[float, float, float]:
    """Median and distribution-free interval [x_(k), x_(n-k+1)] of coverage >= level, or (min, max)."""
    from scipy.stats import binom

    x = np.sort(np.asarray(values, float))
    n = x.size
    if n == 0:
        return math.nan, math.nan, math.nan
    k = 1
    while k + 1 <= (n + 1) // 2 and 1 - 2 * binom.cdf(k, n, 0.5) >= level:
        k += 1
    return float(np.median(x)), float(x[k - 1]), float(x[n - k])


def below(p: dict) -> dict:
    """Verdict of "a below b" over the pairs of :func:`pair` (module docstring)."""
    n = len(p["a"])
    out = {"n": n, "missing": len(p["missing"]), "wins": 0, "losses": 0, "ties": 0, "p": math.nan}
    if n == 0:
        return {**out, "verdict": NODATA, "text": f"no complete pair ({len(p['missing'])} missing)"}
    o = outcomes(p["a"], p["b"], p["floor"])
    wins, losses, ties = int((o > 0).sum()), int((o < 0).sum()), int((o == 0).sum())
    pv = sign_test(wins, losses)
    ratio = np.maximum(p["a"], p["floor"]) / np.maximum(p["b"], p["floor"])
    med, lo, hi = median_interval(ratio)
    if pv <= ALPHA:
        verdict = HOLDS
    elif wins <= n / 2:
        verdict = FAILS
    else:
        verdict = PARTLY
    if p["missing"] and verdict == HOLDS:
        verdict = PARTLY
    shared = p.get("rows", n) - n
    text = (
        f"{wins} wins, {ties} ties, {losses} losses of {n} pairs"
        + (f" of independent draws ({p['rows']} paired rows, {shared} sharing a draw)" if shared else "")
        + (f", {len(p['missing'])} missing" if p["missing"] else "")
        + f", sign test p = {pv:.2g}; median ratio {med:.3g} [{lo:.3g}, {hi:.3g}]"
    )
    return {**out, "wins": wins, "losses": losses, "ties": ties, "p": pv, "verdict": verdict, "text": text}


def combine(verdicts: Sequence[str], missing_groups: int = 0) -> Verdict:
    """One verdict from group verdicts: holds if all hold, does not hold if more than half do not,
    else partly; a missing group (or a "no data" one) is never "holds"."""
    have = [v for v in verdicts if v != NODATA]
    missing = missing_groups + (len(verdicts) - len(have))
    if not have:
        return NODATA
    if all(v == HOLDS for v in have):
        return HOLDS if not missing else PARTLY
    if sum(v == FAILS for v in have) > len(have) / 2:
        return FAILS
    return PARTLY


def spearman(x, y) -> tuple[float, float]:
    """Spearman rho and its one-sided p-value for rho > 0 (scipy); (nan, 1) with < 3 points."""
    from scipy.stats import spearmanr

    x, y = np.asarray(x, float), np.asarray(y, float)
    if x.size < 3 or np.all(x == x[0]) or np.all(y == y[0]):
        return math.nan, 1.0
    res = spearmanr(x, y, alternative="greater")
    return float(res.statistic), float(res.pvalue)
