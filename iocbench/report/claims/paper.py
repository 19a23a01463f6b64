"""The paper's claims (Results and Discussion), each a registered claim function over result rows.

Every verdict is computed from the rows, never typed in, by a rule that can fail, stated in the
claim's ``basis`` (:mod:`iocbench.report.claims.stats`: paired over seeds on the same data, ties
within a stated tolerance, floors from the error's own precision, missing cells never "holds").
Each function takes the report context (``ctx.frames``: rows by study role, e.g. "compare", "E",
"transfer", "sliding") and returns one claim dict or a list of them. Errors are the paper's
validation error (eq. (9)); held-out verdicts use ``test_error`` (noise-free test demos that no
model selection saw).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd

from iocbench.report.claims import fmt, largest_p
from iocbench.report.claims import stats as S
from iocbench.report.registry import claim

TTD, SP, SW = "ttd-ioc", "spioc", "sliding-window-kf"
PROFILES = ("theta_m1", "theta_m2", "theta_m3")
PAIR_BASIS = (
    f"paired over seeds on the same data; ties: relative difference <= {S.TIE_RTOL:g} or both below the "
    f"error floor; one-sided sign test at {S.ALPHA:g}: holds if significant, does not hold if at most half "
    "the pairs are wins, else partly; a missing/failed pair or profile is never 'holds'"
)


def _rows(frames, role, estimates: bool = False) -> pd.DataFrame:
    """The role's training-point rows (``estimates``: keep the large estimate column)."""
    df = frames.get(role)
    if df is None or df.empty:
        return pd.DataFrame()
    if not estimates:
        df = df.drop(columns=[c for c in ("estimate", "traceback") if c in df])
    return df[df["evaluated_on"] == "test"] if "evaluated_on" in df else df


def noise_free(df: pd.DataFrame) -> pd.DataFrame:
    """The rows without observation noise: the paper's setting (every paper experiment is noise-free)."""
    if df is None or df.empty or "noise" not in df:
        return df if df is not None else pd.DataFrame()
    return df[pd.to_numeric(df["noise"], errors="coerce") == 0]


def only(df: pd.DataFrame, **eq) -> pd.DataFrame:
    """Rows of ``df`` whose columns equal the given values (a missing column selects nothing)."""
    for col, val in eq.items():
        if df.empty:
            return df
        df = df[df[col] == val] if col in df else df.iloc[0:0]
    return df


NOISE_FREE = "noise-free cells only (the paper's setting)"


def _method(df, method, **eq) -> pd.DataFrame:
    if df.empty or "method" not in df:
        return pd.DataFrame()
    out = df[df["method"] == method]
    for col, val in eq.items():
        out = out[out[col] == val] if col in out else out.iloc[0:0]
    return out


def below_by_group(a: pd.DataFrame, b: pd.DataFrame, groups: list, by: list, metric="test_error") -> tuple:
    """Group verdicts of "a below b" for each required group (values of ``by``); missing groups
    give "no data". Returns (verdicts, texts, per-group results)."""
    verdicts, texts, results = [], [], []
    for g in groups:
        key = dict(zip(by, g if isinstance(g, tuple) else (g,)))
        ga, gb = a, b
        for col, val in key.items():
            ga = ga[ga[col] == val] if not ga.empty else ga
            gb = gb[gb[col] == val] if not gb.empty else gb
        res = S.below(S.pair(ga, gb, metric))
        med_a = ga[metric].median() if not ga.empty else math.nan
        med_b = gb[metric].median() if not gb.empty else math.nan
        label = "/".join(str(v) for v in key.values())
        texts.append(f"{label}: {fmt(med_a)} vs {fmt(med_b)} ({res['verdict']}: {res['text']})")
        verdicts.append(res["verdict"])
        results.append(res)
    return verdicts, texts, results


def claim_ttd_below_spioc(frames, system: str, role: str = "compare", profiles=PROFILES) -> dict:
    """``profiles``: the profiles the claim needs (None: those the rows have)."""
    df = only(noise_free(_rows(frames, role)), system=system)
    ttd, sp = _method(df, TTD), _method(df, SP)
    if profiles is None:
        profiles = sorted(df["profile"].unique()) if not df.empty else []
    verdicts, texts, results = below_by_group(ttd, sp, list(profiles), ["profile"])
    return {
        "id": f"ttd_below_spioc_{system}",
        "p": largest_p(r["p"] for r in results),
        "claim": f"TTD-IOC has a lower validation error than spIOC on {system} for theta_m1..m3",
        "measured": "median TTD vs spIOC; " + "; ".join(texts),
        "verdict": S.combine(verdicts),
        "basis": f"{NOISE_FREE}, system {system}, profiles {', '.join(map(str, profiles))}; held-out test error "
        f"per profile, {PAIR_BASIS}; holds if every profile holds, does not hold if more than half do not, else "
        "partly",
    }


def _order(profile: str) -> float:
    digits = "".join(ch for ch in str(profile)[::-1] if ch.isdigit())[::-1]
    return float(digits) if digits else math.nan


def claim_sliding_window_degrades(frames, method: str = SW, baseline: str = SP, metric: str = "test_error") -> dict:
    """The window's error grows with the order k AND its advantage over constant weights shrinks.
    ``metric``: the held-out test error (the validation demos chose the window, overlap and noise)."""
    df = only(noise_free(_rows(frames, "sliding")), system="spring1")
    sw, base = _method(df, method), _method(df, baseline)
    verdict, measured, p_claim = S.NODATA, "-", math.nan
    ok = sw[S.usable(sw, metric)] if not sw.empty else sw
    orders = sorted({_order(p) for p in df["profile"]}) if not df.empty else []
    if len(ok) and ok["profile"].nunique() >= 2:
        order = ok["profile"].map(_order)
        rho, p_rho = S.spearman(order, ok[metric])
        med = ok.assign(order=order).groupby("order")[metric].median().sort_index()
        floor = float(np.median(S.floors(ok)))
        grows = med.iloc[-1] > 2 * max(med.iloc[0], floor)
        trend = bool(rho > 0 and p_rho <= S.ALPHA and grows)
        # relative to the constant-weight baseline on the same data (paired by profile and seed)
        ratios, r_order = [], []
        if not base.empty:
            for prof in sorted(ok["profile"].unique()):
                pr = S.pair(_method(sw, method, profile=prof), _method(base, baseline, profile=prof), metric)
                ratios += list(np.maximum(pr["a"], pr["floor"]) / np.maximum(pr["b"], pr["floor"]))
                r_order += [_order(prof)] * len(pr["a"])
        rho_r, p_r = S.spearman(r_order, ratios)
        relative = bool(rho_r > 0 and p_r <= S.ALPHA)
        p_claim = largest_p([p_rho, p_r])
        missing = (sw["profile"].nunique() < len(orders)) or (len(ok) < len(sw))
        verdict = S.HOLDS if trend and relative else S.FAILS if not (trend or relative) else S.PARTLY
        if missing and verdict == S.HOLDS:
            verdict = S.PARTLY
        measured = (
            ", ".join(f"order {int(k)}: {fmt(v)}" for k, v in med.items())
            + f"; Spearman rho {rho:.2f} (p = {p_rho:.2g}) over {len(ok)} cells; ratio to {baseline} vs order: "
            + (
                f"rho {rho_r:.2f} (p = {p_r:.2g}), median ratio {fmt(float(np.median(ratios)))}"
                if ratios
                else "no paired rows"
            )
            + (f"; selected windows {_windows(ok)}" if "sel_value" in ok else "")
        )
    return {
        "id": "sliding_window_degrades",
        "claim": "The sliding-window Kalman approach degrades as the nonlinearity of Theta(t) increases",
        "measured": measured,
        "p": p_claim,
        "verdict": verdict,
        "basis": f"{NOISE_FREE}, spring1, profiles nonlin0..4 (3 + 1.5 sin(k t)); held-out test error (the "
        "validation demos chose the window, overlap, smoother and process noise) of every cell against the order k: "
        f"holds iff (a) Spearman rho > 0 with one-sided p <= {S.ALPHA:g} and the median at the highest order > 2x "
        "the lowest (floor from the error's precision) and (b) the ratio to constant weights (spIOC, same data) also "
        "grows (Spearman, same test): a constant model degrades too, so (b) is what the window adds; one of the "
        "two: partly; a missing order or failed cell is never 'holds'",
    }


def _windows(df) -> str:
    vals = df.dropna(subset=["sel_value"]) if "sel_value" in df else df.iloc[0:0]
    if vals.empty:
        return "-"
    g = vals.groupby(vals["profile"].map(_order))["sel_value"].agg(lambda v: "/".join(sorted(set(map(str, v)))))
    return ", ".join(f"k={int(k)}: {v}" for k, v in g.items())


E_CELLS = f"{NOISE_FREE}, sys1, theta_m1 (the paper's E study)"


def _E_rows(frames):
    df = only(noise_free(_rows(frames, "E")), system="sys1", profile="theta_m1")
    if df.empty or "param_E" not in df:
        return pd.DataFrame(), pd.DataFrame()
    return _method(df, TTD), _method(df, SP)


def claim_larger_E(frames, factor: float = 2.0) -> dict:
    ttd, _ = _E_rows(frames)
    verdicts, parts = [], []
    ref = ttd[ttd["param_E"] == 2] if not ttd.empty else ttd
    for E in (3, 4):
        big = ttd[ttd["param_E"] == E] if not ttd.empty else ttd
        pr = S.pair(big, ref, "test_error")
        if not len(pr["a"]):
            verdicts.append(S.NODATA)
            parts.append(f"E={E}: no data")
            continue
        degraded = (pr["a"] > factor * np.maximum(pr["b"], pr["floor"])) & (pr["a"] > pr["floor"])
        nd = int(degraded.sum())
        v = S.FAILS if nd > len(degraded) / 2 else S.PARTLY if nd or pr["missing"] else S.HOLDS
        verdicts.append(v)
        ratio = np.maximum(pr["a"], pr["floor"]) / np.maximum(pr["b"], pr["floor"])
        med, lo, hi = S.median_interval(ratio)
        parts.append(
            f"E={E}: median {fmt(float(np.median(pr['a'])))} vs E=2 {fmt(float(np.median(pr['b'])))}, "
            f"{nd} of {len(degraded)} seeds degraded"
            + (f", {len(pr['missing'])} missing" if pr["missing"] else "")
            + f", ratio {med:.3g} [{lo:.3g}, {hi:.3g}]"
        )
    return {
        "id": "larger_E_no_degradation",
        "claim": "A larger E than the truth's 2 features does not degrade the validation error",
        "measured": "; ".join(parts),
        "verdict": S.combine(verdicts),
        "basis": f"{E_CELLS}; held-out test error paired over seeds with E = 2; a seed is degraded when its "
        f"error exceeds {factor:g}x the E = 2 error and the error floor (10x the true weights' error, at least "
        "sqrt(eps) x trajectory RMS); holds: no degraded seed at E = 3 and E = 4; does not hold: more than half "
        "degraded at some E; a missing E or seed is never 'holds'",
    }


def claim_smaller_E(frames) -> dict:
    ttd, sp = _E_rows(frames)
    e1 = ttd[ttd["param_E"] == 1] if not ttd.empty else ttd
    e2 = ttd[ttd["param_E"] == 2] if not ttd.empty else ttd
    worse = S.below(S.pair(e2, e1, "test_error"))  # E = 2 below E = 1: E = 1 degrades
    beats = S.below(S.pair(e1, sp, "test_error"))  # E = 1 below spIOC
    med = lambda d: fmt(d["test_error"].median()) if not d.empty else "nan"  # noqa: E731
    return {
        "id": "smaller_E_still_beats_spioc",
        "claim": "A smaller E degrades the validation error but still beats spIOC",
        "measured": f"median E=1: {med(e1)}, E=2: {med(e2)}, spIOC: {med(sp)}; E=2 below E=1: {worse['verdict']} "
        f"({worse['text']}); E=1 below spIOC: {beats['verdict']} ({beats['text']})",
        "verdict": S.combine([worse["verdict"], beats["verdict"]]),
        "p": largest_p([worse["p"], beats["p"]]),
        "basis": f"{E_CELLS}; two paired comparisons of the held-out test error (E = 2 below E = 1, and E = 1 "
        f"below spIOC), {PAIR_BASIS}",
    }


def claim_generalises(frames) -> dict:
    df = frames.get("transfer")
    verdicts, parts, p_claim = [], [], math.nan
    if df is not None and not df.empty:
        df = only(noise_free(df.drop(columns=[c for c in ("estimate", "traceback") if c in df])), system="sys1")
        ev = df[(df["evaluated_on"] == "eval") & ((df["eval_Ts"] != df["Ts"]) | (df["eval_N"] != df["N"]))]
        points = sorted({(p, ts, n) for p in PROFILES for ts, n in zip(ev["eval_Ts"], ev["eval_N"])})
        ttd, sp = _method(ev, TTD), _method(ev, SP)
        verdicts, texts, results = below_by_group(ttd, sp, points, ["profile", "eval_Ts", "eval_N"], "eval_error")
        p_claim = largest_p(r["p"] for r in results)
        n_hold = sum(v == S.HOLDS for v in verdicts)
        parts.append(f"TTD-IOC below spIOC (significant) at {n_hold} of {len(points)} (profile, Ts, N) points")
        if len(ttd) and len(sp):
            parts.append(f"median TTD {fmt(ttd['eval_error'].median())} vs spIOC {fmt(sp['eval_error'].median())}")
        weak = [t for t, v in zip(texts, verdicts) if v != S.HOLDS]
        if weak:
            parts.append("not holding: " + "; ".join(weak[:6]) + (" ..." if len(weak) > 6 else ""))
    return {
        "id": "generalises_Ts_N",
        "p": p_claim,
        "claim": "TTD-IOC estimates trained at Ts = 0.1, N = 60 generalise to other Ts and N",
        "measured": "; ".join(parts) or "-",
        "verdict": S.combine(verdicts),
        "basis": f"{NOISE_FREE}, sys1 estimates trained at Ts = 0.1, N = 60; error on new noise-free "
        "demonstrations at every other (Ts, N) and profile, TTD-IOC vs spIOC, "
        f"{PAIR_BASIS}; holds if every point holds, does not hold if more than half do not, else partly",
    }


#: true frequencies of the time-varying weight under each profile (absent: not trigonometric, so every
#: estimated frequency of the varying weight may be in use and only the constant weights are checked)
TRUE_FREQUENCIES = {"theta_m1": 2, "constant": 0, "nonlin0": 0}


def unused_ratios(estimate: dict, profile: str) -> list[tuple[str, float]]:
    """(weight, ratio) for every frequency pair that the truth does not use: its (cos, sin) norm relative
    to the weight's amplitude bound (the method's ``quantities``: |A[0, j]| + the sum of its pair norms).
    Constant weights use no frequency; the time-varying one uses TRUE_FREQUENCIES[profile]. The
    normalised weight is fixed (zero pairs by construction) and not counted."""
    from iocbench import plugins

    model = estimate.get("model") or {}
    if "A" not in model:
        return []
    qty = plugins.by_name("method", estimate["method"]).quantities(model)
    names = estimate["weight_names"]
    norm = (estimate.get("normalization") or {}).get("weight")
    varying = (estimate.get("system") or {}).get("varying")
    out = []
    for w, col, scale in zip(names, qty["pair_norms"], qty["amplitude_bounds"]):
        used = TRUE_FREQUENCIES.get(profile) if w == varying else 0
        if w == norm or used is None:
            continue
        out += [(w, float(r / scale) if scale > 0 else 0.0) for r in col[: max(len(col) - used, 0)]]
    return out


def claim_unused_coefficients(
    frames, role: str = "E", threshold: float = 1e-2, E_min: int = 3, cells: str = E_CELLS, suffix: str | None = None
) -> dict:
    """``cells``: the selection stated in the basis; for role "E" the rows are narrowed to it here (the
    literal study's caller passes rows already narrowed to the paper's settings on their own system)."""
    df = _method(noise_free(_rows(frames, role, estimates=True)), TTD)
    if role == "E":
        df = only(df, system="sys1", profile="theta_m1")
    ratios, failed, n_rows = [], 0, 0
    if not df.empty:
        if "param_E" in df:
            df = df[df["param_E"] >= E_min]
        n_rows = len(df)
        for _, row in df.iterrows():
            if row.get("status", "ok") != "ok" or not isinstance(row.get("estimate"), str):
                failed += 1
                continue
            ratios += unused_ratios(json.loads(row["estimate"]), row["profile"])
    vals = np.array([r for _, r in ratios])
    if not vals.size:
        verdict = S.NODATA
    elif vals.max() < threshold:
        verdict = S.HOLDS if not failed else S.PARTLY
    else:
        verdict = S.FAILS if vals.max() >= 10 * threshold else S.PARTLY
    worst = max(ratios, key=lambda r: r[1]) if ratios else None
    return {
        "id": f"unused_coefficients_zero{'' if role == 'E' else '_' + (suffix or role)}",
        "claim": "Coefficients of unused basis functions are close to zero"
        + ("" if role == "E" else f" ({suffix or role})"),
        "measured": (
            f"largest unused coefficient ratio {fmt(worst[1])} (weight {worst[0]}) over {len(ratios)} unused "
            f"frequency pairs of every column in {n_rows} estimates"
            + (f"; {failed} failed" if failed else "")
            + f"; {int((vals >= threshold).sum())} pairs at or above {threshold:g}"
        )
        if worst is not None  # i.e. ratios is not empty
        else "-",
        "verdict": verdict,
        "basis": f"{cells}, E >= {E_min}; every column of A except the fixed one: the frequency pairs the truth "
        "does not use (all of a "
        f"constant weight's, E - 2 of theta_m1's varying weight) relative to the column's scale; holds: all "
        f"below {threshold:g}; does not hold: some >= {10 * threshold:g}; partly otherwise or with failed cells",
    }


def claim_validation_predicts_transfer(frames, min_seeds: int = 3) -> dict:
    """The paper: "a better estimate in terms of validation error results in better generalization".

    Judged where the question makes sense, within one method and one profile (the seeds give estimates
    of different quality on the same task): Spearman rho over seeds of the validation error and the
    median error at the other (Ts, N). Pooled by the sign of the within-group correlations: holds if
    more groups have rho > 0 than rho < 0 by a one-sided sign test at ALPHA and the median rho is > 0;
    does not hold if the median rho is <= 0; partly otherwise, or with a failed cell or a group of too
    few seeds. (Across methods the rank correlation only says that methods differ.)"""
    df = frames.get("transfer")
    verdict, measured, p = S.NODATA, "-", math.nan
    if df is not None and not df.empty:
        df = only(noise_free(df.drop(columns=[c for c in ("estimate", "traceback") if c in df])), system="sys1")
        first = df[df["evaluated_on"] == "test"].set_index("cell_id")
        ev = df[(df["evaluated_on"] == "eval") & ((df["eval_Ts"] != df["Ts"]) | (df["eval_N"] != df["N"]))]
        bad = set(first.index[first["status"] != "ok"]) | set(ev["cell_id"][~S.usable(ev, "eval_error")])
        good = ev[~ev["cell_id"].isin(bad)]
        transfer = good.groupby("cell_id")["eval_error"].median()
        cells = first.loc[first.index.intersection(transfer.index)].assign(transfer=transfer)
        cells = cells[np.isfinite(pd.to_numeric(cells["val_error"], errors="coerce").astype(float))]
        rhos, parts, short = [], [], 0
        for (method, profile), g in cells.groupby(["method", "profile"]) if not cells.empty else []:
            if len(g) < min_seeds:
                short += 1
                continue
            rho, _ = S.spearman(g["val_error"], g["transfer"])
            rhos.append(rho)
            parts.append(f"{method}/{profile} {rho:.2f}" if np.isfinite(rho) else f"{method}/{profile} -")
        r = np.asarray(rhos, float)
        fin = r[np.isfinite(r)]
        if fin.size:
            pos, neg = int((fin > 0).sum()), int((fin < 0).sum())
            p = S.sign_test(pos, neg)
            med = float(np.median(fin))
            verdict = S.HOLDS if p <= S.ALPHA and med > 0 else S.FAILS if med <= 0 else S.PARTLY
            if (bad or short) and verdict == S.HOLDS:
                verdict = S.PARTLY
            measured = (
                f"within-group Spearman rho over seeds: median {med:.2f}, {pos} groups > 0, {neg} < 0 of {fin.size} "
                f"(sign test p = {p:.2g}); " + ", ".join(parts)
            )
            if bad or short:
                measured += f"; {len(bad)} cells failed or unscored, {short} groups with < {min_seeds} seeds"
        elif len(cells):
            measured = f"{len(cells)} cells, no (method, profile) group with {min_seeds} seeds"
    return {
        "id": "validation_predicts_transfer",
        "p": p,
        "claim": "A better estimate in terms of validation error results in better generalisation",
        "measured": measured,
        "verdict": verdict,
        "basis": f"{NOISE_FREE}, sys1 transfer study; within each (method, profile), over its seeds (>= {min_seeds}): "
        "Spearman rho of the validation error and the median error at the other (Ts, N); pooled by the sign of "
        f"the group correlations: holds if the groups with rho > 0 outnumber those with rho < 0 (one-sided sign "
        f"test p <= {S.ALPHA:g}) and the median rho > 0; does not hold: median rho <= 0; partly otherwise or with "
        "failed cells (a correlation across methods only says the methods differ, so groups are not pooled)",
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


@claim("validation_predicts_transfer")
def _val_transfer(ctx):
    return claim_validation_predicts_transfer(ctx.frames)
