"""Claims on the single-level reformulation of bilevel IOC (Bečanović, Jovanović, Bonnet, "Reliability
of Single-Level Equality-Constrained Inverse Optimal Control", IEEE-RAS Humanoids 2024: the inner
problem's KKT conditions as constraints, reported equivalent to bilevel under noise and about 15x
faster than a classical bilevel implementation).

Computed on the noisy cells (noise > 0) of the "bilevel" study's rows, paired per (D_train, seed) as
in :mod:`iocbench.report.claims.trajectory` (same demonstrations for both methods; a grid point where
one of them lacks an "ok" row is incomplete: at best "partly").

- ``single_level_accuracy``: per (system, noise), the median paired ratio single-level / bilevel of
  ``weight_error_max`` (floored at 1e-9) is at most 1.5.
- ``single_level_speed``: per system, the median paired ratio single-level / bilevel of ``fit_wall_s``
  is below 1 (both include their residual-method start); the ratio is the finding either way.
"""

from __future__ import annotations

from iocbench.report.claims import fmt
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
from iocbench.report.registry import claim

SINGLE, BILEVEL = "single-level", "bilevel"
#: single-level's weight error may exceed bilevel's by at most this factor (median paired ratio)
ACCURACY_FACTOR = 1.5


def claim_accuracy(frames) -> dict:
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
    return {
        "id": "single_level_accuracy",
        "claim": f"Single-level is as accurate as bilevel under noise (weight error within {ACCURACY_FACTOR:g}x)",
        "measured": ("; ".join(parts) or "-") + _missing_note(incomplete),
        "verdict": verdict(flags, incomplete),
        "basis": "per (system, noise > 0): median over (D_train, seed) of the paired ratio single-level / "
        f"bilevel weight_error_max at most {ACCURACY_FACTOR:g}; measured: the medians of both; holds: every point",
    }


def claim_speed(frames) -> dict:
    """Single-level fits faster than bilevel on every system (median paired fit-time ratio below 1)."""
    df = noisy_rows(frames.get(ROLE))
    flags, parts, incomplete = [], [], []
    if not df.empty:
        for system in sorted(df["system"].unique()):
            cost, missing = paired(df[df["system"] == system], SINGLE, BILEVEL, "fit_wall_s")
            incomplete += missing
            if cost.empty:
                continue
            r = median_ratio(cost[SINGLE], cost[BILEVEL])
            flags.append(bool(r < 1))
            parts.append(f"{system}: fit-time ratio {fmt(r)} ({len(cost)} pairs)")
    return {
        "id": "single_level_speed",
        "claim": "Single-level is faster than bilevel (Bečanović et al. measured ~15x against a "
        "classical bilevel loop; the suite's bilevel has exact sensitivities and an LQ fast path)",
        "measured": ("; ".join(parts) or "-") + _missing_note(incomplete),
        "verdict": verdict(flags, incomplete),
        "basis": "per system over its noisy cells, paired per (noise, D_train, seed): median of single-level / "
        "bilevel fit_wall_s (each with its residual-method start) below 1; holds: every system",
    }


@claim("single_level_accuracy")
def _accuracy(ctx):
    """Single-level's weight error against bilevel's under noise."""
    return claim_accuracy(ctx.frames)


@claim("single_level_speed")
def _speed(ctx):
    """Single-level's fit time against bilevel's."""
    return claim_speed(ctx.frames)
