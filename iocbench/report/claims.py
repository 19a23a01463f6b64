"""The paper's claims (Results and Discussion), each checked against measured results.

Every verdict is computed from the result rows, never typed in. Input: a dict of DataFrames keyed
by study role ("compare", "E", "transfer", "sliding"), rows as written by the study runner
(columns method, system, profile, E, seed, status, val_error, test_error, eval_Ts, eval_N,
eval_error, evaluated_on, estimate). Errors are the paper's validation error (eq. validationerror);
held-out verdicts use ``test_error`` (demos that no model selection saw).

Verdicts: "holds", "partly", "does not hold", "no data".
"""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd

TTD, SP, SW = "ttd-ioc", "spioc", "sliding-window-kf"
#: an error below this (state/input units) counts as "exact" when judging degradation
FLOOR = 1e-6


def _ok(df: pd.DataFrame | None, evaluated_on: str = "test") -> pd.DataFrame:
    if df is None or df.empty:
        return pd.DataFrame()
    out = df[df["status"] == "ok"]
    if "evaluated_on" in out:
        out = out[out["evaluated_on"] == evaluated_on]
    return out


def _median(df, by, col):
    return df.groupby(by)[col].median()


def _verdict(flags: list[bool]) -> str:
    if not flags:
        return "no data"
    if all(flags):
        return "holds"
    return "partly" if any(flags) else "does not hold"


def _fmt(x) -> str:
    return "nan" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.3g}"


def claim_ttd_below_spioc(frames, system: str) -> dict:
    df = _ok(frames.get("compare"))
    df = df[df["system"] == system] if not df.empty else df
    flags, parts = [], []
    if not df.empty:
        med = _median(df[df["method"].isin([TTD, SP])], ["profile", "method"], "test_error")
        for profile in sorted(df["profile"].unique()):
            if (profile, TTD) in med and (profile, SP) in med:
                t, s = med[(profile, TTD)], med[(profile, SP)]
                flags.append(bool(t < s))
                parts.append(f"{profile}: TTD {_fmt(t)} vs spIOC {_fmt(s)}")
    return {
        "id": f"ttd_below_spioc_{system}",
        "claim": f"TTD-IOC has a lower validation error than spIOC on {system} for theta_m1..m3",
        "measured": "; ".join(parts) or "-",
        "verdict": _verdict(flags),
        "basis": "median held-out test error over seeds, per profile",
    }


def claim_sliding_window_degrades(frames) -> dict:
    df = _ok(frames.get("sliding"))
    df = df[df["method"] == SW] if not df.empty else df
    verdict, measured = "no data", "-"
    if not df.empty:
        order = df["profile"].str.extract(r"(\d+)$")[0].astype(float)
        mean = df.assign(order=order).groupby("order")["val_error"].mean().sort_index()
        if len(mean) >= 2:
            rho = pd.Series(mean.index).corr(pd.Series(mean.values), method="spearman")
            grows = mean.iloc[-1] > 2 * mean.iloc[0]
            verdict = "holds" if rho >= 0.8 and grows else ("partly" if rho > 0 or grows else "does not hold")
            measured = ", ".join(f"order {int(k)}: {_fmt(v)}" for k, v in mean.items()) + f"; Spearman rho {rho:.2f}"
    return {
        "id": "sliding_window_degrades",
        "claim": "The sliding-window Kalman approach degrades as the nonlinearity of Theta(t) increases",
        "measured": measured,
        "verdict": verdict,
        "basis": "mean validation error over seeds per order of the nonlin family (holds: Spearman "
        "rho >= 0.8 and last > 2x first)",
    }


def _by_E(frames):
    df = _ok(frames.get("E"))
    if df.empty:
        return None, None
    ttd = df[df["method"] == TTD].groupby("E")["test_error"].median()
    sp = df[df["method"] == SP]["test_error"].median() if (df["method"] == SP).any() else math.nan
    return ttd, sp


def claim_larger_E(frames) -> dict:
    ttd, _ = _by_E(frames)
    flags, parts = [], []
    if ttd is not None and 2 in ttd.index:
        ref = ttd[2]
        for E, err in ttd.items():
            if E > 2:
                flags.append(bool(err <= max(2 * ref, FLOOR)))
                parts.append(f"E={int(E)}: {_fmt(err)}")
        parts.insert(0, f"E=2: {_fmt(ref)}")
    return {
        "id": "larger_E_no_degradation",
        "claim": "A larger E than the truth's 2 features does not degrade the validation error",
        "measured": "; ".join(parts) or "-",
        "verdict": _verdict(flags),
        "basis": f"median test error; degraded = above 2x the E=2 error and above {FLOOR:g}",
    }


def claim_smaller_E(frames) -> dict:
    ttd, sp = _by_E(frames)
    flags, measured = [], "-"
    if ttd is not None and 1 in ttd.index and 2 in ttd.index:
        flags = [bool(ttd[1] > ttd[2]), bool(ttd[1] < sp)]
        measured = f"E=1: {_fmt(ttd[1])}, E=2: {_fmt(ttd[2])}, spIOC: {_fmt(sp)}"
    return {
        "id": "smaller_E_still_beats_spioc",
        "claim": "A smaller E degrades the validation error but still beats spIOC",
        "measured": measured,
        "verdict": _verdict(flags),
        "basis": "median test error: E=1 above E=2, and E=1 below spIOC",
    }


def claim_generalises(frames) -> dict:
    df = _ok(frames.get("transfer"), evaluated_on="eval")
    flags, parts = [], []
    if not df.empty:
        df = df[(df["eval_Ts"] != df["Ts"]) | (df["eval_N"] != df["N"])]
        med = df.groupby(["profile", "eval_Ts", "eval_N", "method"])["eval_error"].median()
        for (_profile, _ts, _n), grp in med.groupby(level=[0, 1, 2]):
            g = grp.droplevel([0, 1, 2])
            if TTD in g and SP in g:
                flags.append(bool(g[TTD] < g[SP]))
        n_pts = len(flags)
        parts.append(
            f"TTD-IOC below spIOC at {sum(flags)} of {n_pts} (profile, Ts, N) points away "
            f"from the training Ts = 0.1 s, N = 60"
        )
        if n_pts:
            t = df[df["method"] == TTD]["eval_error"].median()
            s = df[df["method"] == SP]["eval_error"].median()
            parts.append(f"median TTD {_fmt(t)} vs spIOC {_fmt(s)}")
    return {
        "id": "generalises_Ts_N",
        "claim": "TTD-IOC estimates trained at Ts = 0.1, N = 60 generalise to other Ts and N",
        "measured": "; ".join(parts) or "-",
        "verdict": _verdict(flags),
        "basis": "eval error on new demonstrations at each other Ts / N, TTD-IOC vs spIOC",
    }


def unused_coefficient_ratios(estimate: dict, weight: str, used: int = 2) -> list[float]:
    """For a TTD-IOC estimate: the norms of the E - used smallest frequency pairs (cos, sin rows of A)
    in the column of ``weight``, relative to the largest pair."""
    A = np.asarray(estimate["model"]["A"], dtype=float)
    j = estimate["weight_names"].index(weight)
    E = (A.shape[0] - 1) // 2
    pairs = np.sort([math.hypot(A[1 + 2 * e, j], A[2 + 2 * e, j]) for e in range(E)])
    top = pairs[-1] if pairs.size and pairs[-1] > 0 else 1.0
    return [float(p / top) for p in pairs[: max(E - used, 0)]]


def claim_unused_coefficients(frames, threshold: float = 1e-2) -> dict:
    df = _ok(frames.get("E"))
    ratios = []
    if not df.empty:
        for _, row in df[(df["method"] == TTD) & (df["E"] > 2)].iterrows():
            est = json.loads(row["estimate"])
            varying = est["system"].get("varying")
            ratios += unused_coefficient_ratios(est, varying)
    flags = [r < threshold for r in ratios]
    verdict = _verdict(flags) if flags else "no data"
    if flags and not all(flags) and max(ratios) < 10 * threshold:
        verdict = "partly"
    return {
        "id": "unused_coefficients_zero",
        "claim": "Coefficients of unused basis functions are close to zero",
        "measured": (
            f"largest unused/used coefficient ratio {_fmt(max(ratios))} over {len(ratios)} unused "
            f"frequencies (E = 3, 4)"
        )
        if ratios
        else "-",
        "verdict": verdict,
        "basis": f"ratio of unused to largest frequency-pair norm in A below {threshold:g}",
    }


def paper_claims(frames: dict) -> pd.DataFrame:
    """The claims table: one row per claim with the measured numbers and a verdict."""
    rows = [
        claim_ttd_below_spioc(frames, "sys1"),
        claim_ttd_below_spioc(frames, "sys2"),
        claim_sliding_window_degrades(frames),
        claim_larger_E(frames),
        claim_smaller_E(frames),
        claim_generalises(frames),
        claim_unused_coefficients(frames),
    ]
    return pd.DataFrame(rows, columns=["id", "claim", "measured", "verdict", "basis"])


def claims_markdown(claims: pd.DataFrame) -> str:
    """The claims table as GitHub markdown (claim | measured | verdict), for the README."""

    def cell(text) -> str:
        return str(text).replace("|", "\\|").replace("\n", " ")

    lines = ["| Claim (paper, Results and Discussion) | Measured | Verdict |", "|---|---|---|"]
    lines += [f"| {cell(r.claim)} | {cell(r.measured)} | **{cell(r.verdict)}** |" for r in claims.itertuples()]
    return "\n".join(lines)
