"""Breakdown curves of the robustness study: each metric against severity, per method, one panel per
axis (:mod:`iocbench.report.severity`). The x axis of a panel is the axis's severities in order (the
nominal cell first), labelled by what they are; every method a line through its medians over seeds, in
its colour and marker, one line style per system; a method not applicable at a severity has no point
there (the panel's title counts those runs), a failed run none either (counted too)."""

from __future__ import annotations

import textwrap
from typing import Literal

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.lines import Line2D

from iocbench.report import severity as V
from iocbench.report.figures import context, empty, legend_outside, log_limits, positive, subplots
from iocbench.report.registry import figure
from iocbench.report.rows import ok_rows
from iocbench.report.style import ordered

LINESTYLES: tuple[Literal["-", "--", ":", "-."], ...] = ("-", "--", ":", "-.")
#: the metrics drawn, each its own figure: column -> y label
METRICS = {
    "weight_error_max": "max relative weight error",
    "test_error": "held-out test error e_v\n(RMS state/input deviation)",
}


def _training(df: pd.DataFrame) -> pd.DataFrame:
    if df is None or df.empty:
        return pd.DataFrame()
    return df[df["evaluated_on"] == "test"] if "evaluated_on" in df else df


def breakdown(df: pd.DataFrame, metric: str, ctx=None):
    """One panel per axis: ``metric`` (log y) against the axis's severities, per method and system."""
    ctx = context(df, ctx)
    rows = _training(df)
    panels = V.axis_rows(rows) if not rows.empty else {}
    if not panels:
        return empty(f"breakdown of {metric}")
    fig, axes = subplots(len(panels))
    methods = ordered(ctx.styles, rows["method"])
    systems = sorted(rows["system"].astype(str).unique())
    for ax, (axis, sub) in zip(axes, panels.items()):
        levels = sub.drop_duplicates("severity").sort_values("severity")
        xs = {float(s): i for i, s in enumerate(levels["severity"])}
        labels = [textwrap.fill(str(lab), 12) for lab in levels["severity_label"]]  # no overlap
        na = int((sub["status"] == V_NA).sum()) if "status" in sub else 0
        ok = ok_rows(sub)
        ok = ok[np.isfinite(pd.to_numeric(ok[metric], errors="coerce"))] if metric in ok else ok.iloc[0:0]
        failed = int(len(sub) - na - len(ok))
        values = []
        for method in methods:
            st = ctx.style(method)
            for s, system in enumerate(systems):
                g = ok[(ok["method"] == method) & (ok["system"].astype(str) == system)]
                if g.empty:
                    continue
                med = g.groupby("severity")[metric].median().sort_index()
                x = [xs[float(v)] for v in med.index]
                y = positive(med.to_numpy(float))
                values.extend(y)
                label = st.label  # the legend shows each label once (legend_outside)
                ax.plot(x, y, color=st.color, marker=st.marker, linestyle=LINESTYLES[s % len(LINESTYLES)],
                        label=label, alpha=0.85)  # fmt: skip
        ax.set_yscale("log")
        if values:
            log_limits(ax, np.asarray(values), pad=0.3)
        ax.set_xticks(range(len(labels)), labels, rotation=20, ha="right")
        ax.set_xlim(-0.3, len(labels) - 0.7)
        extra = ", ".join(t for t in (f"{na} runs n/a" if na else "", f"{failed} failed" if failed else "") if t)
        ax.set_title(f"{axis}" + (f" ({extra})" if extra else ""))
        ax.set_xlabel(V.AXES[axis])
        ax.set_ylabel(METRICS.get(metric, metric))
    styles = []  # the line styles: one legend key per system, in grey (proxies, not data in a panel)
    if len(systems) > 1:
        styles = [
            Line2D([], [], color="0.35", linestyle=LINESTYLES[s % len(LINESTYLES)], label=f"system {system}")
            for s, system in enumerate(systems)
        ]
    legend_outside(fig, axes, title="method", extra=styles)
    return fig


V_NA = "not applicable"


@figure(
    "robustness_breakdown",
    "Breakdown curves: the max relative weight error of every method against the severity of each "
    "departure from the generator's world, one panel per axis (observation, demonstrator, mismatch, "
    "multiphase weights), the nominal cell first; medians over seeds, one line style per system. What to see: "
    "where each method breaks down, and whether the ranking at the nominal cell survives the departure. "
    "A method not applicable at a severity has no point there (counted in the panel's title).",
)
def fig_robustness_breakdown(df, ctx=None) -> plt.Figure:
    """Weight-error breakdown curves (module docstring)."""
    return breakdown(df, "weight_error_max", ctx)


@figure(
    "robustness_breakdown_test",
    "Breakdown curves of the held-out test error (noise-free test trajectories, paper eq. (9)) against the "
    "severity of each departure, one panel per axis, beside the weight-error ones: a method can predict "
    "well while its weights drift, or the reverse.",
)
def fig_robustness_breakdown_test(df, ctx=None) -> plt.Figure:
    """Test-error breakdown curves (module docstring)."""
    return breakdown(df, "test_error", ctx)
