"""Figures beyond the paper: observation noise and data amount, fit time, cost scaling."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from iocbench.report.figures import context, empty, positive, where
from iocbench.report.registry import figure
from iocbench.report.rows import ok_rows
from iocbench.report.style import ordered


@figure(
    "noise",
    "Every method under Gaussian observation noise on the recorded states and inputs "
    "(training, validation and test demos alike, so the error has a floor near the noise level), "
    "for several numbers of training demonstrations.",
)
def fig_noise(df, ctx=None) -> plt.Figure:
    """Held-out test error against observation noise, one panel per D_train."""
    ctx = context(df, ctx)
    df = ok_rows(df)
    if df.empty:
        return empty("noise and data amount")
    sizes = sorted(df["D_train"].unique())
    levels = sorted(df["noise"].unique())
    fig, axes = plt.subplots(1, len(sizes), figsize=(4.2 * len(sizes), 3.4), squeeze=False, sharey=True)
    for ax, D in zip(axes[0], sizes):
        g = df[df["D_train"] == D]
        for method in ordered(ctx.styles, g["method"]):
            h, st = g[g["method"] == method], ctx.style(method)
            x = h["noise"].map(levels.index)
            ax.scatter(x, positive(h["test_error"]), s=12, alpha=0.5, color=st.color, marker=st.marker)
            med = h.assign(x=x).groupby("x")["test_error"].median()
            ax.plot(med.index, positive(med.values), "-", color=st.color, marker=st.marker, label=st.label)
        ax.set_xticks(range(len(levels)), [f"{v:g}" for v in levels])
        ax.set_yscale("log")
        ax.set_xlabel("observation noise std (state/input units)")
        ax.set_title(f"{where(g)}, D_train = {D}")
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].set_ylabel("held-out test error e_v")
    axes[0][0].legend(fontsize=8)
    fig.tight_layout()
    return fig


@figure("fit_time", "Fit wall time of every method on the same cells.")
def fig_fit_time(df, ctx=None) -> plt.Figure:
    """Fit wall time [s] of every method on the same cells (log scale), one marker shape per system."""
    ctx = context(df, ctx)
    df = ok_rows(df)
    if df.empty:
        return empty("fit time")
    fig, ax = plt.subplots(figsize=(6, 3.4))
    methods = ordered(ctx.styles, df["method"])
    systems = sorted(df["system"].unique())
    shapes = ("o", "x", "s", "^", "D")
    for k, method in enumerate(methods):
        for i, system in enumerate(systems):
            vals = df[(df["method"] == method) & (df["system"] == system)]["fit_wall_s"]
            x = k + 0.2 * (i - (len(systems) - 1) / 2)
            ax.scatter(
                np.full(len(vals), x),
                vals,
                s=12,
                alpha=0.6,
                color=ctx.style(method).color,
                marker=shapes[i % len(shapes)],
                label=system if k == 0 else None,
            )
    ax.set_xticks(range(len(methods)), [ctx.style(m).label for m in methods], fontsize=8)
    ax.set_yscale("log")
    ax.set_ylabel("fit wall time [s]")
    ax.legend(fontsize=8, title="system")
    ax.grid(True, axis="y", which="both", alpha=0.3)
    return fig
