"""Claims of the study "residual methods vs trajectory matching under observation noise" (role "bilevel").

Every KKT-residual method (TTD-IOC, spIOC, per-step KKT, sliding-window KF) is fast and exact on clean
data but biased under observation noise; ``bilevel`` (trajectory matching with the forward problem in
the loop) is not, at the price of forward solves. The claims compare them on the noisy cells
(noise > 0) of the study's rows, paired per (D_train, seed): the same demonstrations for every method.

Errors: ``test_error`` (prediction error on the test demonstrations, state/input units) and
``weight_error_max`` (max |Theta_hat - Theta| relative to max |Theta|, dimensionless); cost:
``fit_wall_s`` [s]. Completeness: the study's grid points are the (system, noise, D_train, seed) of
every row it stored; a needed method without an "ok" row with a finite value at one of them (missing,
failed, or an estimate that could not be scored, e.g. no forward solve succeeded) makes that point
incomplete, and a claim with an incomplete point is at best "partly", with none complete "no data".
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from scipy.stats import binomtest

from iocbench.report.claims import fmt, largest_p, verdict_of
from iocbench.report.claims.stats import DRAWS, independent
from iocbench.report.claims.types import Claim, Verdict
from iocbench.report.registry import claim

ROLE = "bilevel"
BILEVEL, TTD, SP = "bilevel", "ttd-ioc", "spioc"
RESIDUAL = ("ttd-ioc", "spioc", "per-step-kkt", "sliding-window-kf")
POINT = ["system", "noise"]
PAIR = ["D_train", "seed"]
#: relative tolerance of a tie: |a - b| <= RTOL max(|a|, |b|) is neither a win nor a loss
RTOL = 0.01
#: one-sided significance level of the sign test
ALPHA = 0.05
#: errors below this (state/input units, or relative for weights) count as exact; ratios use it as floor
FLOOR = 1e-9
#: (c): bilevel's weight error may exceed TTD-IOC's by at most this factor (median paired ratio)
WEIGHT_FACTOR = 1.5
#: (b): bilevel's fit may cost at most this many TTD-IOC fits (median paired fit-time ratio)
COST_FACTOR = 10.0


def noisy_rows(df: pd.DataFrame | None) -> pd.DataFrame:
    """The study's rows scored on its test demonstrations (every status), noisy grid points only."""
    if df is None or df.empty or "method" not in df:
        return pd.DataFrame()
    out = df[df["evaluated_on"] == "test"] if "evaluated_on" in df else df
    return out[out["noise"] > 0]


def paired(df: pd.DataFrame, a: str, b: str, column: str) -> tuple[pd.DataFrame, list]:
    """Per (system, noise): ``column`` of methods ``a`` and ``b`` side by side, one row per
    (D_train, seed) where both have a finite value in an "ok" row, with its draw's seed columns (a
    test counts pairs sharing a draw once: :func:`once`); and the (system, noise) points where a grid
    (D_train, seed) of the study lacks one of them (missing, failed or not scored)."""
    keys = POINT + [k for k in ("profile",) if k in df] + PAIR  # one profile per study here; pair within it
    grid = df[keys].drop_duplicates()
    ok = df[(df["status"] == "ok") & df["method"].isin([a, b]) & np.isfinite(df[column].astype(float))]
    wide = grid.copy()
    for m in (a, b):
        vals = ok[ok["method"] == m].groupby(keys)[column].first().rename(m)
        wide = wide.merge(vals.reset_index(), on=keys, how="left") if m not in wide else wide
    incomplete = sorted(set(map(tuple, wide[wide[[a, b]].isna().any(axis=1)][POINT].to_numpy().tolist())))
    done = wide.dropna(subset=[a, b])
    draws = [d for d in DRAWS if d in df]
    if draws and not done.empty:  # which draw of demonstrations each pair saw (see :func:`once`)
        done = done.merge(ok.groupby(keys)[draws].first().reset_index(), on=keys, how="left")
    return done, incomplete


def once(pairs: pd.DataFrame, a: str, b: str) -> pd.DataFrame:
    """The pairs of one test with those sharing a draw of demonstrations (a study with
    ``pairing = "common"``) counted once, their median (:func:`iocbench.report.claims.stats.independent`)."""
    return independent(pairs, DRAWS, [a, b])


def gaps(df: pd.DataFrame, methods, column: str) -> list:
    """The (system, noise) points where one of ``methods`` lacks a finite ``column`` in an "ok" row
    at a grid (D_train, seed) of the study (missing, failed or not scored)."""
    out: set = set()
    for m in methods:
        out |= set(paired(df, m, m, column)[1])
    return sorted(out)


def sign_test(a: np.ndarray, b: np.ndarray, rtol: float = RTOL) -> tuple[int, int, int, float]:
    """(wins of a, losses, ties, one-sided p-value that a wins more often than it loses); a "win" is
    a < b beyond the relative tolerance, ties are dropped (scipy.stats.binomtest, p = 1/2)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    tie = np.abs(a - b) <= rtol * np.maximum(np.abs(a), np.abs(b))
    wins, losses = int(np.sum((a < b) & ~tie)), int(np.sum((a > b) & ~tie))
    p = binomtest(wins, wins + losses, 0.5, alternative="greater").pvalue if wins + losses else 1.0
    return wins, losses, int(tie.sum()), float(p)


def median_ratio(a, b) -> float:
    """Median over pairs of a / b, both floored at FLOOR (exact fits have errors ~1e-14)."""
    a, b = np.maximum(np.asarray(a, float), FLOOR), np.maximum(np.asarray(b, float), FLOOR)
    return float(np.median(a / b)) if a.size else math.nan


def verdict(flags: list[bool], incomplete: list) -> Verdict:
    """verdict_of(flags), but never "holds" while a needed cell is missing, failed or not scored."""
    v = verdict_of(flags)
    return Verdict.PARTLY if v == Verdict.HOLDS and incomplete else v


def best_residual(df: pd.DataFrame) -> dict:
    """{(system, noise): the residual method with the lowest median test_error there ("ok" rows)}."""
    ok = df[(df["status"] == "ok") & df["method"].isin(RESIDUAL)]
    med = ok.groupby(POINT + ["method"])["test_error"].median().dropna()
    return {pt: g.droplevel([0, 1]).idxmin() for pt, g in med.groupby(level=[0, 1])}


def _missing_note(incomplete: list) -> str:
    if not incomplete:
        return ""
    points = ", ".join(f"{s} @ {n:g}" for s, n in incomplete)
    return f"; incomplete (a needed cell missing, failed or not scored): {points}"


def claim_beats_best_residual(frames) -> Claim:
    """(a) Where trajectory matching beats the best residual method in prediction error."""
    df = noisy_rows(frames.get(ROLE))
    flags, parts, incomplete, pvalues = [], [], [], []
    if not df.empty:
        best = best_residual(df)
        residual = [m for m in RESIDUAL if m in set(df["method"])]
        points = df[POINT].drop_duplicates().sort_values(POINT).itertuples(index=False)
        for system, noise in points:
            here = df[(df["system"] == system) & (df["noise"] == noise)]
            rival = best.get((system, noise))
            if rival is None:
                incomplete.append((system, noise))
                continue
            pairs, missing = paired(here, BILEVEL, rival, "test_error")
            pairs = once(pairs, BILEVEL, rival)
            incomplete += sorted(set(missing) | set(gaps(here, residual, "test_error")))
            if pairs.empty:
                continue
            wins, losses, ties, p = sign_test(pairs[BILEVEL], pairs[rival])
            ratio = median_ratio(pairs[BILEVEL], pairs[rival])
            flags.append(bool(p < ALPHA and ratio < 1))
            pvalues.append(p)
            parts.append(
                f"{system} @ {noise:g}: vs {rival} {wins} wins / {losses} losses / {ties} ties, "
                f"p {fmt(p)}, median ratio {fmt(ratio)}"
            )
    return Claim(
        id="bilevel_beats_best_residual",
        p=largest_p(pvalues),
        claim="Trajectory matching (bilevel) predicts the test demonstrations better than the best "
        "KKT-residual method under observation noise",
        measured=("; ".join(parts) or "-") + _missing_note(incomplete),
        verdict=verdict(flags, incomplete),
        basis=f"per (system, noise > 0): best residual method = lowest median test_error there; "
        f"paired over (D_train, seed), a win is bilevel below it by more than {RTOL:g} relative (closer "
        f"is a tie, dropped); beats = one-sided sign test p < {ALPHA:g} (scipy.stats.binomtest) and "
        f"median ratio < 1; holds: beats at every point",
    )


def claim_gain_and_cost(frames) -> Claim:
    """(b) By how much trajectory matching lowers TTD-IOC's prediction error, and at what fit-time cost."""
    df = noisy_rows(frames.get(ROLE))
    flags, parts, incomplete = [], [], []
    if not df.empty:
        for system in sorted(df["system"].unique()):
            here = df[df["system"] == system]
            err, miss_e = paired(here, BILEVEL, TTD, "test_error")
            cost, miss_c = paired(here, BILEVEL, TTD, "fit_wall_s")
            err, cost = once(err, BILEVEL, TTD), once(cost, BILEVEL, TTD)
            incomplete += sorted(set(miss_e) | set(miss_c))
            if err.empty or cost.empty:
                continue
            r_err, r_cost = median_ratio(err[BILEVEL], err[TTD]), median_ratio(cost[BILEVEL], cost[TTD])
            flags.append(bool(r_err < 1 - RTOL and r_cost <= COST_FACTOR))
            parts.append(f"{system}: error ratio {fmt(r_err)}, fit-time ratio {fmt(r_cost)} ({len(err)} pairs)")
    return Claim(
        id="bilevel_gain_and_cost",
        claim=f"Under noise, bilevel lowers TTD-IOC's prediction error for at most {COST_FACTOR:g}x its fit time",
        measured=("; ".join(parts) or "-") + _missing_note(incomplete),
        verdict=verdict(flags, incomplete),
        basis="per system over its noisy cells, paired per (noise, D_train, seed): median of "
        f"bilevel / TTD-IOC test_error below 1 - {RTOL:g} (closer is a tie, as in the sign test) and "
        "median of bilevel / TTD-IOC fit_wall_s at most "
        f"{COST_FACTOR:g} (bilevel's fit time includes its TTD-IOC start); holds: every system",
    )


def claim_weight_error(frames) -> Claim:
    """(c) Trajectory matching's weight error is no worse than TTD-IOC's by more than WEIGHT_FACTOR."""
    df = noisy_rows(frames.get(ROLE))
    flags: list[bool] = []
    parts: list[str] = []
    incomplete: list = []
    if not df.empty:
        pairs, incomplete = paired(df, BILEVEL, TTD, "weight_error_max")
        for (system, noise), g in pairs.groupby(POINT):
            g = once(g, BILEVEL, TTD)
            r = median_ratio(g[BILEVEL], g[TTD])
            flags.append(bool(r <= WEIGHT_FACTOR))
            parts.append(f"{system} @ {noise:g}: {fmt(g[BILEVEL].median())} vs {fmt(g[TTD].median())} (ratio {fmt(r)})")
    return Claim(
        id="bilevel_weight_error",
        claim=f"Bilevel's weight error is no worse than TTD-IOC's by more than {WEIGHT_FACTOR:g}x under noise",
        measured=("; ".join(parts) or "-") + _missing_note(incomplete),
        verdict=verdict(flags, incomplete),
        basis="per (system, noise > 0): median over (D_train, seed) of the paired ratio bilevel / "
        f"TTD-IOC weight_error_max (floored at {FLOOR:g}) at most {WEIGHT_FACTOR:g}; measured: the "
        "medians of bilevel vs TTD-IOC; holds: every point",
    )


@claim("bilevel_beats_residual")
def _beats(ctx):
    """Where trajectory matching beats the best residual method in prediction error."""
    return claim_beats_best_residual(ctx.frames)


@claim("bilevel_gain_and_cost")
def _gain(ctx):
    """By how much and at what fit-time cost trajectory matching improves on TTD-IOC."""
    return claim_gain_and_cost(ctx.frames)


@claim("bilevel_weight_error")
def _weights(ctx):
    """Bilevel's weight error against TTD-IOC's."""
    return claim_weight_error(ctx.frames)
