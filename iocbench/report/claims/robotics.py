"""Claims on the robot systems (study ``robotics_*``, role ``robotics``; docs/systems.md).

- ``robot_weights_recovered``: per robot system, spIOC recovers the constant weights from noise-free
  demonstrations (max relative weight error below :data:`RECOVERY_TOL` in every cell), the recovery
  that Jin, Kulić, Mou, Hirche, "Inverse optimal control from incomplete trajectory observations" (IJRR 2021)
  and Jin, Wang, Yang, Mou, "Pontryagin differentiable programming" (NeurIPS 2020) report on these tasks.
- ``robot_noise_robust``: per robot system and noise-robust method (bilevel, single-level: those the
  study runs), with observation noise its max relative weight error is below spIOC's: the suite's
  one-sided sign test over the pairs of cells with the same data, one pair per independent draw.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from iocbench.report.claims import fmt
from iocbench.report.claims import stats as S
from iocbench.report.claims.paper import _rows
from iocbench.report.registry import claim

#: the robot systems the claims are about (systems/cartpole.py, robotarm.py, quadrotor.py, rocket.py)
ROBOTS = ("cartpole", "robotarm", "quadrotor", "rocket")
#: threshold on weight_error_max (max |Theta_hat - Theta| / max |Theta|) for "recovers"
RECOVERY_TOL = 1e-3
#: the methods that fit the trajectories rather than a KKT residual (robust to observation noise)
ROBUST = ("bilevel", "single-level")
#: columns that identify the data of a cell: two methods' rows with equal values saw the same demos
DATA_KEYS = ("system", "profile", "Ts", "N", "D_train", "D_val", "D_test", "noise", "seed")


def _errors(df: pd.DataFrame) -> pd.Series:
    """weight_error_max of each row, NaN where the row is not "ok"."""
    err = pd.to_numeric(df.get("weight_error_max", pd.Series(np.nan, index=df.index)), errors="coerce")
    return err.where(df["status"] == "ok")


def claim_robot_weights_recovered(frames, role: str = "robotics", systems=ROBOTS) -> list[dict]:
    df = _rows(frames, role)
    out = []
    for system in systems:
        sel = df.iloc[0:0] if df.empty else df
        if not sel.empty:
            noise = pd.to_numeric(sel["noise"], errors="coerce")
            sel = sel[(sel["system"] == system) & (sel["method"] == "spioc") & (sel["profile"] == "constant")]
            sel = sel[noise.loc[sel.index] == 0]
        err = _errors(sel) if not sel.empty else pd.Series(dtype=float)
        flags = [bool(e < RECOVERY_TOL) for e in err]  # NaN (failed, skipped, no error): not recovered
        failed = int(err.isna().sum())
        measured = "-"
        if flags:
            seen = err.dropna()
            stats = f"median {fmt(float(seen.median()))}, max {fmt(float(seen.max()))}; " if len(seen) else ""
            measured = (
                f"spIOC max relative weight error: {stats}below {RECOVERY_TOL:g} in {sum(flags)} of {len(flags)} "
                "cells" + (f" ({failed} without a weight error)" if failed else "")
            )
        out.append(
            {
                "id": f"robot_weights_recovered_{system}",
                "claim": f"From noise-free demonstrations spIOC recovers the constant weights of {system} "
                f"(max relative weight error below {RECOVERY_TOL:g})",
                "measured": measured,
                "verdict": _verdict_of(flags),
                "basis": f"the {role} study's test rows of spIOC on {system}, profile constant, noise 0 (every "
                "D_train and seed); weight_error_max = max over the training instants of |Theta_hat - Theta| / "
                f"max |Theta|. holds: below {RECOVERY_TOL:g} in every cell; partly: in some; does not hold: in none "
                "(a failed or skipped cell counts as not recovered); no data: no such cell",
            }
        )
    return out


def _verdict_of(flags: list[bool]) -> str:
    if not flags:
        return S.NODATA
    return S.HOLDS if all(flags) else S.PARTLY if any(flags) else S.FAILS


def claim_robot_noise_robust(frames, role: str = "robotics", systems=ROBOTS) -> list[dict]:
    """Per noise-robust method and robot system: its weight error below spIOC's with noise, by the suite's
    paired sign test over independent draws (:func:`iocbench.report.claims.stats.below`)."""
    df = _rows(frames, role)
    noisy = df[pd.to_numeric(df["noise"], errors="coerce") > 0] if not df.empty else df
    robust = [m for m in ROBUST if not noisy.empty and m in set(noisy["method"])] or [ROBUST[0]]
    out = []
    for method in robust:
        for system in systems:
            g = noisy[noisy["system"] == system] if not noisy.empty else noisy
            keys = [k for k in DATA_KEYS if k in g and k != "system"]
            both = S.pair(_method_rows(g, method), _method_rows(g, "spioc"), "weight_error_max", keys)
            res = S.below(both)
            measured = "-"
            if res["n"]:
                measured = (
                    f"max relative weight error, {method} against spIOC: {res['text']}; medians "
                    f"{fmt(float(np.median(both['a'])))} vs {fmt(float(np.median(both['b'])))}"
                )
            out.append(
                {
                    "id": f"robot_noise_robust_{method}_{system}",
                    "claim": f"With observation noise, {method} has a lower weight error than spIOC on {system}",
                    "measured": measured,
                    "verdict": res["verdict"],
                    "p": res["p"],
                    "basis": f"the {role} study's test rows on {system} with noise > 0 (every profile, noise level, "
                    f"D_train and seed), {method} and spIOC paired on the same data ({', '.join(keys or DATA_KEYS)}), "
                    "one pair per independent draw of demonstrations; weight_error_max of the ok rows. One-sided "
                    f"sign test of wins against losses (a tie within a relative {S.TIE_RTOL:g}, or below both rows' "
                    f"error floor, is not a win). holds: p <= {S.ALPHA:g} and no pair missing; partly: more wins "
                    "than half the pairs but not significant, or a pair missing (failed, skipped); does not hold: "
                    "wins in at most half the pairs; no data: no complete pair",
                }
            )
    return out


def _method_rows(df: pd.DataFrame, method: str) -> pd.DataFrame:
    return df[df["method"] == method] if not df.empty else df


@claim("robot_weights_recovered")
def _recovered(ctx):
    return claim_robot_weights_recovered(ctx.frames, ctx.role or "robotics")


@claim("robot_noise_robust")
def _robust(ctx):
    return claim_robot_noise_robust(ctx.frames, ctx.role or "robotics")
