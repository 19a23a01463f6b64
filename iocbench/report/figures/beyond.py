"""Figures beyond the paper: fit time (the noise study's figures, scored against the truth, are in truth.py)."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from iocbench.report.figures import (
    context,
    empty,
    legend_outside,
    subplots,
)
from iocbench.report.registry import figure
from iocbench.report.rows import ok_rows
from iocbench.report.style import ordered


@figure("fit_time", "Fit wall time of every method on the same cells; one marker shape per system.")
def fig_fit_time(df, ctx=None) -> plt.Figure:
    """Fit wall time [s] of every method on the same cells (log scale), one marker shape per system."""
    ctx = context(df, ctx)
    df = ok_rows(df)
    if df.empty:
        return empty("fit time")
    fig, (ax,) = subplots(1)
    methods = ordered(ctx.styles, df["method"])
    systems = sorted(df["system"].unique())
    shapes = ("o", "x", "s", "^", "D")
    rng = np.random.default_rng(0)  # fixed jitter: the same results always give the same picture
    for k, method in enumerate(methods):
        for i, system in enumerate(systems):
            vals = df[(df["method"] == method) & (df["system"] == system)]["fit_wall_s"]
            x = k + 0.22 * (i - (len(systems) - 1) / 2) + rng.uniform(-0.04, 0.04, len(vals))
            ax.scatter(x, vals, s=16, alpha=0.7, color=ctx.style(method).color, marker=shapes[i % len(shapes)])
    for i, system in enumerate(systems):  # legend entries for the shapes, in neutral grey
        ax.scatter([], [], color="0.35", marker=shapes[i % len(shapes)], label=system)
    ax.set_xticks(range(len(methods)), [ctx.style(m).label for m in methods], rotation=15)
    ax.set_xlim(-0.6, len(methods) - 0.4)
    ax.set_yscale("log")
    ax.set_ylabel("fit wall time [s]")
    ax.grid(False, axis="x")
    legend_outside(fig, [ax], title="system")
    return fig
