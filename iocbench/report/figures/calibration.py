"""Figure of the study "are the standard errors calibrated?" (role "calibration").

Coverage of the nominal 95 % weight intervals against the observation noise std, one panel per
system, one line per method and setting (a method the study runs in several settings gets one
line per setting, dashed after the first; pooled over seeds, see :mod:`iocbench.report.claims.calibration`), the
claim's band shaded.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from iocbench.report.claims.calibration import BAND, setting_labels
from iocbench.report.figures import context, dodge, empty, legend_outside, subplots
from iocbench.report.registry import figure
from iocbench.report.rows import ok_rows
from iocbench.report.style import ordered


@figure(
    "calibration_coverage",
    "Fraction of true weights inside their 95 % intervals (estimate +- 1.96 standard errors) at each "
    "observation noise std, one panel per system, pooled over seeds; shaded: the band a calibrated method "
    "stays in; methods dodged sideways, a method run in several settings dashed after the first. What to "
    "see: a line below the band claims more certainty than its estimates have.",
)
def fig_calibration_coverage(df, ctx=None) -> plt.Figure:
    """Coverage (dimensionless) at each noise std [state/input units] (the levels as categories, evenly
    spaced), one panel per system."""
    ctx = context(df, ctx)
    df = ok_rows(df)
    if df.empty or "unc_coverage" not in df:
        return empty("interval coverage")
    df = df[(df["noise"] > 0) & np.isfinite(df["unc_coverage"].astype(float))]
    df = df.assign(setting=setting_labels(df).to_numpy())
    if df.empty:
        return empty("interval coverage")
    systems = sorted(df["system"].unique())
    levels = sorted(df["noise"].unique())
    at = {v: i for i, v in enumerate(levels)}
    fig, axes = subplots(len(systems), sharey=True)
    for ax, system in zip(axes, systems):
        g = df[df["system"] == system]
        ax.axhspan(*BAND, color="0.85", zorder=0)
        ax.axhline(0.95, color="0.4", lw=0.8, ls=":")
        series = [
            (method, setting)
            for method in ordered(ctx.styles, g["method"])
            for setting in sorted(g.loc[g["method"] == method, "setting"].unique())
        ]
        for n, (method, setting) in enumerate(series):
            st = ctx.style(method)
            k = sorted(g.loc[g["method"] == method, "setting"].unique()).index(setting)
            h = g[g["setting"] == setting]
            w = h["unc_n"].astype(float)
            hits = (h["unc_coverage"].astype(float) * w).groupby(h["noise"]).sum()
            pooled = hits / w.groupby(h["noise"]).sum()
            label = st.label + setting[len(method) :]
            ls = ("-", "--", ":", "-.")[k % 4]
            ax.plot([at[v] for v in pooled.index], pooled.values, ls, color=st.color, marker=st.marker, label=label,
                    transform=dodge(ax, n, len(series), 4.0), markerfacecolor="white" if k else st.color)  # fmt: skip
        ax.set_xticks(range(len(levels)), [f"{v:g}" for v in levels])
        ax.set_xlim(-0.5, len(levels) - 0.5)
        ax.set_ylim(-0.05, 1.05)
        ax.set_xlabel("observation noise std (state/input units)")
        ax.set_title(system)
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel("coverage of 95 % intervals")
    legend_outside(fig, axes, title="method and setting")
    return fig
