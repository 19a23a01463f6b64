"""Figures beyond the paper: fit time (the noise study's figures, scored against the truth, are in truth.py)."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from iocbench.report.figures import (
    PANEL_H,
    context,
    empty,
    legend_outside,
    subplots,
)
from iocbench.report.registry import figure
from iocbench.report.rows import ok_rows
from iocbench.report.style import ordered


@figure(
    "fit_time",
    "Fit wall time of every method on the same cells (one row per method, one marker shape per system, "
    "every cell a point). What to see: how many decades apart the methods are; the spread within a row is "
    "the spread over the grid.",
)
def fig_fit_time(df, ctx=None) -> plt.Figure:
    """Fit wall time [s] (log x) of every method on the same cells, one row per method (labels read across,
    never rotated into each other), one marker shape per system."""
    ctx = context(df, ctx)
    df = ok_rows(df)
    if df.empty:
        return empty("fit time")
    methods = ordered(ctx.styles, df["method"])
    fig, (ax,) = subplots(1)
    fig.set_figheight(max(PANEL_H, 0.9 + 0.32 * len(methods)))
    systems = sorted(df["system"].unique())
    shapes = ("o", "x", "s", "^", "D")
    rng = np.random.default_rng(0)  # fixed jitter: the same results always give the same picture
    for k, method in enumerate(methods):
        for i, system in enumerate(systems):
            vals = df[(df["method"] == method) & (df["system"] == system)]["fit_wall_s"]
            y = k + 0.22 * (i - (len(systems) - 1) / 2) + rng.uniform(-0.04, 0.04, len(vals))
            ax.scatter(vals, y, s=16, alpha=0.7, color=ctx.style(method).color, marker=shapes[i % len(shapes)])
    for i, system in enumerate(systems):  # legend entries for the shapes, in neutral grey
        ax.scatter([], [], color="0.35", marker=shapes[i % len(shapes)], label=system)
    ax.set_yticks(range(len(methods)), [ctx.style(m).label for m in methods])
    ax.set_ylim(len(methods) - 0.4, -0.6)  # first method on top
    ax.set_xscale("log")
    ax.set_xlabel("fit wall time [s]")
    ax.grid(False, axis="y")
    legend_outside(fig, [ax], title="system")
    return fig
