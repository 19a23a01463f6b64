"""Claims on the single-level reformulation of bilevel IOC (Bečanović, Jovanović, Bonnet, "Reliability
of Single-Level Equality-Constrained Inverse Optimal Control", IEEE-RAS Humanoids 2024: the inner
problem's KKT conditions as constraints, reported equivalent to bilevel under noise and about 15x
faster than a classical bilevel implementation).

Computed on the noisy cells (noise > 0) of the "bilevel" study's rows, paired per (D_train, seed) as
in :mod:`iocbench.report.claims.trajectory` (same demonstrations for both methods; a grid point where
one of them lacks an "ok" row is incomplete: at best "partly").

- ``single_level_accuracy``: per (system, noise), the median paired ratio single-level / bilevel of
  ``weight_error_max`` (floored at 1e-9) is at most 1.5.
- ``single_level_speed``: per system, at matched stopping criteria (the same ``tol`` for both methods,
  and only the pairs whose fits end at the same value of bilevel's objective F), the speed-up bilevel /
  single-level of ``fit_wall_s`` (both include their residual-method start) exceeds the paper's factor
  SPEEDUP in significantly more pairs than not (one-sided sign test, Holm-adjusted across the table).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from iocbench.report.claims import fmt, largest_p
from iocbench.report.claims import stats as S
from iocbench.report.claims.trajectory import (
    POINT,
    ROLE,
    _missing_note,
    median_ratio,
    noisy_rows,
    once,
    paired,
    verdict,
)
from iocbench.report.claims.types import Claim
from iocbench.report.registry import claim

SINGLE, BILEVEL = "single-level", "bilevel"
#: single-level's weight error may exceed bilevel's by at most this factor (median paired ratio)
ACCURACY_FACTOR = 1.5
#: the speed-up the paper reports for single-level over a classical bilevel implementation ("about 15x")
SPEEDUP = 15.0
#: two fits stopped at the same optimum when their objective values differ by at most this, relative
#: (the suite's rerun tolerance of an error, TIE_RTOL of :mod:`iocbench.report.claims.stats`)
OBJECTIVE_RTOL = 1e-3


def claim_accuracy(frames) -> Claim:
    """Single-level's weight error is within ACCURACY_FACTOR of bilevel's at every noisy point."""
    df = noisy_rows(frames.get(ROLE))
    flags: list[bool] = []
    parts: list[str] = []
    incomplete: list = []
    if not df.empty:
        pairs, incomplete = paired(df, SINGLE, BILEVEL, "weight_error_max")
        for (system, noise), g in pairs.groupby(POINT):
            g = once(g, SINGLE, BILEVEL)
            r = median_ratio(g[SINGLE], g[BILEVEL])
            flags.append(bool(r <= ACCURACY_FACTOR))
            parts.append(
                f"{system} @ {noise:g}: {fmt(g[SINGLE].median())} vs {fmt(g[BILEVEL].median())} "
                f"(ratio {fmt(r)}, {len(g)} pairs)"
            )
    return Claim(
        id="single_level_accuracy",
        claim=f"Single-level is as accurate as bilevel under noise (weight error within {ACCURACY_FACTOR:g}x)",
        measured=("; ".join(parts) or "-") + _missing_note(incomplete),
        verdict=verdict(flags, incomplete),
        basis="per (system, noise > 0): median over (D_train, seed), one pair per independent draw, of the paired "
        f"ratio single-level / bilevel weight_error_max at most {ACCURACY_FACTOR:g}; measured: the medians of both; "
        "holds: every point",
    )


def _tolerances(df: pd.DataFrame, method: str) -> list:
    """The stopping tolerances (``param_tol``) of ``method``'s rows, sorted; [] without the column."""
    if "param_tol" not in df:
        return []
    return sorted(set(pd.to_numeric(df.loc[df["method"] == method, "param_tol"], errors="coerce").dropna()))


def same_optimum(a, b, rtol: float = OBJECTIVE_RTOL) -> np.ndarray:
    """Per pair: both fits ended at the same objective value (relative difference <= ``rtol``)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return np.isfinite(a) & np.isfinite(b) & (np.abs(a - b) <= rtol * np.maximum(np.abs(a), np.abs(b)))


def claim_speed(frames) -> Claim:
    """Single-level fits at least SPEEDUP x faster than bilevel at matched stopping criteria."""
    df = noisy_rows(frames.get(ROLE))
    verdicts, parts, incomplete, pvalues, left_out = [], [], [], [], 0
    if not df.empty:
        for system in sorted(df["system"].unique()):
            here = df[df["system"] == system]
            tols = {m: _tolerances(here, m) for m in (SINGLE, BILEVEL)}
            if len(tols[SINGLE]) != 1 or tols[SINGLE] != tols[BILEVEL]:
                verdicts.append(S.NODATA)
                parts.append(
                    f"{system}: stopping criteria not matched (tol {tols[SINGLE] or '?'} vs bilevel "
                    f"{tols[BILEVEL] or '?'}): not compared"
                )
                continue
            cost, missing = paired(here, SINGLE, BILEVEL, "fit_wall_s")
            value, missing_o = paired(here, SINGLE, BILEVEL, "objective")
            incomplete += sorted(set(missing) | set(missing_o))
            keys = [c for c in cost.columns if c not in (SINGLE, BILEVEL)]
            both = cost.merge(value, on=keys, how="inner", suffixes=("", "_objective"))
            same = same_optimum(both[SINGLE + "_objective"], both[BILEVEL + "_objective"])
            other = int((~same).sum())
            both = once(both[same], SINGLE, BILEVEL)
            left_out += other
            if both.empty:
                verdicts.append(S.NODATA)
                parts.append(f"{system}: no pair at the same optimum ({other} at different objectives)")
                continue
            speedup = np.asarray(both[BILEVEL], float) / np.asarray(both[SINGLE], float)
            wins, losses = int((speedup > SPEEDUP).sum()), int((speedup < SPEEDUP).sum())
            p = S.sign_test(wins, losses)
            pvalues.append(p)
            verdicts.append(S.HOLDS if p <= S.ALPHA else S.FAILS if wins <= len(speedup) / 2 else S.PARTLY)
            med, lo, hi = S.median_interval(speedup)
            parts.append(
                f"{system}: speed-up bilevel / single-level {fmt(med)} [{fmt(lo)}, {fmt(hi)}] over {len(speedup)} "
                f"pairs at tol {tols[SINGLE][0]:g}, {wins} above {SPEEDUP:g}x, {losses} below, sign test p = {p:.2g}"
                + (f"; {other} pairs at different objectives left out" if other else "")
            )
    verdict = S.combine(verdicts)
    if (incomplete or left_out) and verdict == S.HOLDS:
        verdict = S.PARTLY
    return Claim(
        id="single_level_speed",
        claim=f"Single-level fits at least {SPEEDUP:g}x faster than bilevel at matched stopping criteria "
        f"(Bečanović et al. report about {SPEEDUP:g}x against a classical bilevel loop; the suite's bilevel "
        "has exact sensitivities and an LQ fast path)",
        measured=("; ".join(parts) or "-") + _missing_note(sorted(set(incomplete))),
        verdict=verdict,
        basis="per system over its noisy cells, paired per (noise, D_train, seed), one pair per independent draw: "
        "compared only when both methods run with the same stopping tolerance (param_tol) and only the pairs "
        f"whose fits end at the same objective (bilevel's F, relative difference <= {OBJECTIVE_RTOL:g}); the "
        f"speed-up bilevel / single-level fit_wall_s (each with its residual-method start) above {SPEEDUP:g} in "
        f"more pairs than below by a one-sided sign test at {S.ALPHA:g} (Holm-adjusted across the table); does "
        f"not hold: at most half the pairs above {SPEEDUP:g}; unmatched tolerances: no data; pairs left out or "
        "missing: at best partly; holds: every system",
        p=largest_p(pvalues),
    )


@claim("single_level_accuracy")
def _accuracy(ctx):
    """Single-level's weight error against bilevel's under noise."""
    return claim_accuracy(ctx.frames)


@claim("single_level_speed")
def _speed(ctx):
    """Single-level's fit time against bilevel's."""
    return claim_speed(ctx.frames)
