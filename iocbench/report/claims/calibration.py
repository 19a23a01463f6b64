"""Claim of the study "are the standard errors calibrated?" (role "calibration").

Every method writes standard errors of its weights (:mod:`iocbench.core.uncertainty`); the study's rows
carry, per cell, the fraction ``unc_coverage`` of its ``unc_n`` (training instant, free weight) pairs
whose true weight lies inside Theta_hat +- 1.96 std (:func:`iocbench.study.cell.uncertainty_columns`).
Calibrated 95 % intervals cover the truth in about 95 % of the pairs over seeds, noise levels and
systems. Pooled per method: sum(unc_coverage x unc_n) / sum(unc_n) over its "ok" noisy rows
(noise > 0) scored on the test demonstrations; the pairs of one cell are not independent, so the
band is wide rather than a binomial interval. Only pairs with a finite interval count; the pairs without
one (standard error missing or infinite: ``unc_no_interval``) are their own count, never covering.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd

from iocbench.report.claims import fmt, verdict_of
from iocbench.report.claims.types import Claim
from iocbench.report.registry import claim

ROLE = "calibration"
#: coverage of nominal 95 % intervals counted as calibrated
BAND = (0.90, 0.99)


def coverage_table(df: pd.DataFrame | None) -> pd.DataFrame:
    """Per method: pooled coverage, number of cells, and its min / max over (system, noise) points."""
    cols = ["method", "coverage", "cells", "low", "high", "intervals", "no_interval"]
    if df is None or df.empty or "unc_coverage" not in df:
        return pd.DataFrame(columns=cols)
    d = df[df["evaluated_on"] == "test"] if "evaluated_on" in df else df
    d = d[(d["status"] == "ok") & (d["noise"] > 0)]
    none = d["unc_no_interval"].astype(float).fillna(0) if "unc_no_interval" in d else pd.Series(0.0, index=d.index)
    labels = setting_labels(d)
    no_interval = none.groupby(labels.to_numpy()).sum()
    keep = np.isfinite(d["unc_coverage"].astype(float)) & (d["unc_n"].astype(float) > 0)
    d = d[keep]
    rows = []
    for method, g in d.groupby(labels[keep].to_numpy()):
        w = g["unc_n"].astype(float)
        hits = g["unc_coverage"].astype(float) * w
        pts = g.assign(h=hits, w=w).groupby(["system", "noise"])[["h", "w"]].sum()
        per = pts["h"] / pts["w"]
        gone = int(no_interval.get(method, 0))
        rows.append(
            [method, float(hits.sum() / w.sum()), len(g), float(per.min()), float(per.max()), int(w.sum()), gone]
        )
    return pd.DataFrame(rows, columns=cols)


def setting_labels(d: pd.DataFrame) -> pd.Series:
    """The method name, with the parameters that differ (``key=value``) where the study runs it in
    several settings (``method_params``, JSON)."""
    if "method_params" not in d:
        return d["method"]
    params = d["method_params"].map(lambda v: json.loads(v) if isinstance(v, str) else {})
    out = d["method"].copy()
    for method in d["method"].unique():
        here = d["method"] == method
        settings = params[here]
        keys = sorted({k for p in settings for k in p})
        varying = [k for k in keys if len({json.dumps(p.get(k), sort_keys=True) for p in settings}) > 1]
        if varying:
            out[here] = [method + " " + ",".join(f"{k}={p.get(k)}" for k in varying) for p in settings]
    return out


def claim_calibrated(frames) -> Claim:
    """Pooled coverage of every method's 95 % intervals within BAND."""
    df = frames.get(ROLE)
    tab = coverage_table(df)
    flags = [bool(BAND[0] <= c <= BAND[1]) for c in tab["coverage"]]
    parts = [
        f"{r.method} {fmt(r.coverage)} ({r.cells} cells, {r.intervals} intervals, {r.no_interval} pairs without "
        f"one; {fmt(r.low)}-{fmt(r.high)} over system x noise)"
        for r in tab.itertuples()
    ]
    without = []
    if df is not None and not df.empty and "method" in df:
        without = sorted(set(df["method"]) - {str(m).split(" ")[0] for m in tab["method"]})
    note = f"; no finite interval: {', '.join(without)}" if without else ""
    return Claim(
        id="intervals_calibrated",
        claim=f"The 95 % intervals of the weights are calibrated: coverage within [{BAND[0]:g}, {BAND[1]:g}]",
        measured=("; ".join(parts) or "-") + note,
        verdict=verdict_of(flags),
        basis="per method, the fraction of (training instant, free weight) pairs of its noisy cells "
        "(noise > 0, status ok) with a finite standard error whose true weight lies in estimate +- 1.96 standard "
        "errors, pooled over "
        f"seeds, noise levels and systems; holds when every method is within [{BAND[0]:g}, {BAND[1]:g}], "
        "partly when some are",
    )


@claim("intervals_calibrated")
def _calibrated(ctx):
    """Coverage of every method's 95 % weight intervals over seeds, noise levels and systems."""
    return claim_calibrated(ctx.frames)
