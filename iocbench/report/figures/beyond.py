"""Figures beyond the paper: observation noise and data amount, fit time."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from iocbench.report.figures import (
    TEST_ERR,
    context,
    dodge,
    empty,
    legend_outside,
    log_limits,
    positive,
    subplots,
    where,
)
from iocbench.report.registry import figure
from iocbench.report.rows import ok_rows
from iocbench.report.style import ordered


def noise_axis(ax, levels) -> None:
    """x axis of noise levels that start at 0: symmetric-log, linear from 0 to the smallest positive level
    (so 0 has its own place and the distance to the first level is drawn to scale), logarithmic above."""
    positive_levels = [v for v in levels if v > 0]
    if 0 in levels and positive_levels:
        ax.set_xscale("symlog", linthresh=min(positive_levels), linscale=0.6)
    elif positive_levels:
        ax.set_xscale("log")
    ax.set_xticks(list(levels), [f"{v:g}" for v in levels])
    ax.minorticks_off()
    span = max(levels) if levels else 1.0
    ax.set_xlim(-0.15 * min(positive_levels or [span]), span * 1.6)


@figure(
    "noise",
    "Every method under Gaussian observation noise on the recorded states and inputs "
    "(training, validation and test demos alike, so the error has a floor near the noise level), "
    "for several numbers of training demonstrations; dots are seeds, lines medians, methods dodged "
    "sideways so none hides another.",
)
def fig_noise(df, ctx=None) -> plt.Figure:
    """Held-out test error against observation noise, one panel per D_train."""
    ctx = context(df, ctx)
    df = ok_rows(df)
    if df.empty:
        return empty("noise and data amount")
    sizes = sorted(df["D_train"].unique())
    levels = sorted(float(v) for v in df["noise"].unique())
    fig, axes = subplots(len(sizes), sharey=True)
    for ax, D in zip(axes, sizes):
        g = df[df["D_train"] == D]
        methods = ordered(ctx.styles, g["method"])
        for k, method in enumerate(methods):
            h, st = g[g["method"] == method], ctx.style(method)
            tr = dodge(ax, k, len(methods))
            z = 3 + len(methods) - k  # earlier (alphabetical) methods on top; all visible thanks to the dodge
            ax.scatter(h["noise"], positive(h["test_error"]), s=14, alpha=0.45, color=st.color, marker=st.marker,
                       transform=tr, zorder=z, linewidths=0)  # fmt: skip
            med = h.groupby("noise")["test_error"].median()
            ax.plot(med.index, positive(med.values), "-", color=st.color, marker=st.marker, label=st.label,
                    transform=tr, zorder=z, alpha=0.85, markerfacecolor="white")  # fmt: skip
        noise_axis(ax, levels)
        ax.set_yscale("log")
        ax.set_xlabel("observation noise std\n(state/input units)")
        ax.set_title(f"{where(g)}, D_train = {D}")
        ax.grid(True, which="major")
    log_limits(axes[0], df["test_error"])
    axes[0].set_ylabel(TEST_ERR)
    legend_outside(fig, axes)
    return fig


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
