"""The paper's claims (Results and Discussion), each a registered claim function over result rows.

Every verdict is computed from the rows, never typed in. Each function takes the report context
(``ctx.frames``: rows by study role, e.g. "compare", "E", "transfer", "sliding") and returns one claim
dict or a list of them. Errors are the paper's validation error (eq. (9)); held-out verdicts use
``test_error`` (demos that no model selection saw).
"""

from __future__ import annotations

import json
import math

import pandas as pd

from iocbench import plugins
from iocbench.report.claims import FLOOR, fmt, verdict_of
from iocbench.report.registry import claim
from iocbench.report.rows import ok_rows

TTD, SP, SW = "ttd-ioc", "spioc", "sliding-window-kf"


def claim_ttd_below_spioc(frames, system: str) -> dict:
    df = ok_rows(frames.get("compare"))
    df = df[df["system"] == system] if not df.empty else df
    flags, parts = [], []
    if not df.empty:
        med = df[df["method"].isin([TTD, SP])].groupby(["profile", "method"])["test_error"].median()
        for profile in sorted(df["profile"].unique()):
            if (profile, TTD) in med and (profile, SP) in med:
                t, s = med[(profile, TTD)], med[(profile, SP)]
                flags.append(bool(t < s))
                parts.append(f"{profile}: TTD {fmt(t)} vs spIOC {fmt(s)}")
    return {
        "id": f"ttd_below_spioc_{system}",
        "claim": f"TTD-IOC has a lower validation error than spIOC on {system} for theta_m1..m3",
        "measured": "; ".join(parts) or "-",
        "verdict": verdict_of(flags),
        "basis": "median held-out test error over seeds, per profile",
    }


def claim_sliding_window_degrades(frames) -> dict:
    df = ok_rows(frames.get("sliding"))
    df = df[df["method"] == SW] if not df.empty else df
    verdict, measured = "no data", "-"
    if not df.empty:
        order = df["profile"].str.extract(r"(\d+)$")[0].astype(float)
        mean = df.assign(order=order).groupby("order")["val_error"].mean().sort_index()
        if len(mean) >= 2:
            rho = pd.Series(mean.index).corr(pd.Series(mean.values), method="spearman")
            grows = mean.iloc[-1] > 2 * mean.iloc[0]
            verdict = "holds" if rho >= 0.8 and grows else ("partly" if rho > 0 or grows else "does not hold")
            measured = ", ".join(f"order {int(k)}: {fmt(v)}" for k, v in mean.items()) + f"; Spearman rho {rho:.2f}"
    return {
        "id": "sliding_window_degrades",
        "claim": "The sliding-window Kalman approach degrades as the nonlinearity of Theta(t) increases",
        "measured": measured,
        "verdict": verdict,
        "basis": "mean validation error over seeds per order of the nonlin family (holds: Spearman "
        "rho >= 0.8 and last > 2x first)",
    }


def _by_E(frames):
    df = ok_rows(frames.get("E"))
    if df.empty:
        return None, None
    ttd = df[df["method"] == TTD].groupby("param_E")["test_error"].median()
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
                parts.append(f"E={int(E)}: {fmt(err)}")
        parts.insert(0, f"E=2: {fmt(ref)}")
    return {
        "id": "larger_E_no_degradation",
        "claim": "A larger E than the truth's 2 features does not degrade the validation error",
        "measured": "; ".join(parts) or "-",
        "verdict": verdict_of(flags),
        "basis": f"median test error; degraded = above 2x the E=2 error and above {FLOOR:g}",
    }


def claim_smaller_E(frames) -> dict:
    ttd, sp = _by_E(frames)
    flags, measured = [], "-"
    if ttd is not None and 1 in ttd.index and 2 in ttd.index:
        flags = [bool(ttd[1] > ttd[2]), bool(ttd[1] < sp)]
        measured = f"E=1: {fmt(ttd[1])}, E=2: {fmt(ttd[2])}, spIOC: {fmt(sp)}"
    return {
        "id": "smaller_E_still_beats_spioc",
        "claim": "A smaller E degrades the validation error but still beats spIOC",
        "measured": measured,
        "verdict": verdict_of(flags),
        "basis": "median test error: E=1 above E=2, and E=1 below spIOC",
    }


def claim_generalises(frames) -> dict:
    df = ok_rows(frames.get("transfer"), evaluated_on="eval")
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
            parts.append(f"median TTD {fmt(t)} vs spIOC {fmt(s)}")
    return {
        "id": "generalises_Ts_N",
        "claim": "TTD-IOC estimates trained at Ts = 0.1, N = 60 generalise to other Ts and N",
        "measured": "; ".join(parts) or "-",
        "verdict": verdict_of(flags),
        "basis": "eval error on new demonstrations at each other Ts / N, TTD-IOC vs spIOC",
    }


def unused_coefficient_ratios(estimate: dict, weight: str, used: int = 2) -> list[float]:
    """The E - used smallest frequency-pair norms of ``weight``'s column relative to its largest,
    from the method's own ``quantities`` hook (empty for methods without frequency pairs)."""
    cls = plugins.method_class(estimate["method"])
    norms = cls.quantities(estimate["model"]).get("relative_pair_norms")
    if norms is None:
        return []
    col = norms[estimate["weight_names"].index(weight)]
    return [float(r) for r in col[: max(len(col) - used, 0)]]


def claim_unused_coefficients(frames, threshold: float = 1e-2) -> dict:
    df = ok_rows(frames.get("E"))
    ratios = []
    if not df.empty:
        for _, row in df[(df["method"] == TTD) & (df["param_E"] > 2)].iterrows():
            est = json.loads(row["estimate"])
            varying = est["system"].get("varying")
            ratios += unused_coefficient_ratios(est, varying)
    flags = [r < threshold for r in ratios]
    verdict = verdict_of(flags) if flags else "no data"
    if flags and not all(flags) and max(ratios) < 10 * threshold:
        verdict = "partly"
    return {
        "id": "unused_coefficients_zero",
        "claim": "Coefficients of unused basis functions are close to zero",
        "measured": (
            f"largest unused/used coefficient ratio {fmt(max(ratios))} over {len(ratios)} unused frequencies (E = 3, 4)"
        )
        if ratios
        else "-",
        "verdict": verdict,
        "basis": f"ratio of unused to largest frequency-pair norm in A below {threshold:g}",
    }


@claim("ttd_below_spioc")
def _ttd_below_spioc(ctx):
    """TTD-IOC below spIOC on sys1 and on sys2."""
    return [claim_ttd_below_spioc(ctx.frames, system) for system in ("sys1", "sys2")]


@claim("sliding_window_degrades")
def _sliding(ctx):
    return claim_sliding_window_degrades(ctx.frames)


@claim("larger_E")
def _larger_E(ctx):
    return claim_larger_E(ctx.frames)


@claim("smaller_E")
def _smaller_E(ctx):
    return claim_smaller_E(ctx.frames)


@claim("generalises")
def _generalises(ctx):
    return claim_generalises(ctx.frames)


@claim("unused_coefficients")
def _unused(ctx):
    return claim_unused_coefficients(ctx.frames)
