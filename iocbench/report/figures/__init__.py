"""Figure functions, one per paper figure and per study beyond it; each registered by name
(:func:`iocbench.report.registry.figure`) and drawn from result rows.

Shared look: every method is drawn with its own label, colour and marker (:mod:`iocbench.report.style`),
errors on log axes (the paper's validation error, eq. (9), in state/input units), every seed as a
point and the median as a line or bar. ``save(fig, stem)`` writes SVG and PNG.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from iocbench.atomic import atomic_path  # noqa: E402
from iocbench.report.registry import Context  # noqa: E402

ERR = "validation error e_v (state/input units)"
#: the smallest error a log axis shows (exact fits are ~1e-15)
FLOOR = 1e-16


def positive(values):
    """Log axes cannot show 0: clip to FLOOR (exact fits)."""
    return np.maximum(np.asarray(values, dtype=float), FLOOR)


def empty(title):
    fig, ax = plt.subplots(figsize=(5, 3))
    ax.text(0.5, 0.5, f"{title}: no results", ha="center", va="center")
    ax.set_axis_off()
    return fig


def context(df, ctx: Context | None, role: str = "_") -> Context:
    """The context a figure draws with: the given one, or one made from ``df`` alone."""
    return ctx if ctx is not None else Context({role: df}, role)


def where(df) -> str:
    """A title fragment naming the systems and profiles the rows cover (e.g. ``sys1, theta_m1``)."""
    parts = []
    for col in ("system", "profile"):
        if col in df and df[col].nunique() > 0:
            parts.append("/".join(sorted(map(str, df[col].unique()))))
    return ", ".join(parts)


def save(fig, stem) -> list[Path]:
    """Write ``stem``.svg and ``stem``.png (150 dpi) atomically; returns the paths."""
    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    paths = [stem.with_suffix(".svg"), stem.with_suffix(".png")]
    for path, kw in zip(paths, ({}, {"dpi": 150})):
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format=path.suffix[1:], bbox_inches="tight", **kw)
    plt.close(fig)
    return paths


def fig_loglog(table, x: str, y: str, group: str, title: str, ctx: Context | None = None, xlabel=None, ylabel=None):
    """Cost ``y`` against ``x`` on log-log axes, one line per ``group`` (method ids are drawn in
    their styles), with the fitted slope (:func:`iocbench.perf.loglog_slope`) in the legend."""
    from iocbench.perf import loglog_slope

    if table is None or table.empty:
        return empty(title)
    fig, ax = plt.subplots(figsize=(5, 3.4))
    for name, g in table.groupby(group):
        g = g.groupby(x, as_index=False)[y].median().sort_values(x)  # one point per x: no vertical segments
        st = ctx.style(name) if ctx is not None and group == "method" else None
        try:
            slope = loglog_slope(g[x], g[y])[0]
        except ValueError:
            slope = float("nan")
        label = f"{st.label if st else name} (slope {slope:.2f})"
        kw = {"color": st.color, "marker": st.marker} if st else {"marker": "o"}
        ax.plot(g[x], g[y], "-", label=label, **kw)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(xlabel or x)
    ax.set_ylabel(ylabel or y)
    ax.set_title(title)
    ax.legend(fontsize=7)
    ax.grid(True, which="both", alpha=0.3)
    return fig
