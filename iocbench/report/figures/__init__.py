"""Figure functions, one per paper figure and per study beyond it; each registered by name
(:func:`iocbench.report.registry.figure`) and drawn from result rows.

Shared look, set once here: one font size (:data:`FONT_SIZE`) and one size family (:func:`size`:
a panel is PANEL_W x PANEL_H inches, the legend sits outside the data area on the right), constrained
layout, every method drawn with its own label, colour and marker (:mod:`iocbench.report.style`),
errors on log axes (the paper's validation error, eq. (9), in state/input units), every seed as a
point and the median as a line or bar, overlapping series dodged sideways by a few points.
``save(fig, stem)`` writes SVG and PNG.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.transforms as mtransforms  # noqa: E402
import numpy as np  # noqa: E402

from iocbench.atomic import atomic_path  # noqa: E402
from iocbench.report.figures.ticklabels import plain_log_labels  # noqa: E402
from iocbench.report.registry import Context  # noqa: E402

#: one font size for every text in every figure [pt]
FONT_SIZE = 9
#: one panel [inches]; a figure is one or two panels wide (more panels wrap into rows) plus the legend column
PANEL_W, PANEL_H, LEGEND_W = 3.6, 2.8, 1.7
#: panels per row: every figure is then one of two widths, so the report can show all at one scale
COLUMNS = 2
#: PNG resolution; the report shows every PNG at 96/DPI of its pixel size, so text is the same size everywhere
DPI = 150

plt.rcParams.update(
    {
        "font.size": FONT_SIZE,
        "axes.titlesize": FONT_SIZE,
        "axes.labelsize": FONT_SIZE,
        "xtick.labelsize": FONT_SIZE,
        "ytick.labelsize": FONT_SIZE,
        "legend.fontsize": FONT_SIZE,
        "legend.title_fontsize": FONT_SIZE,
        "figure.titlesize": FONT_SIZE,
        "figure.constrained_layout.use": True,
        "axes.grid": True,
        "grid.alpha": 0.3,
        "lines.linewidth": 1.5,
        "lines.markersize": 5,
        "legend.frameon": False,
        "svg.fonttype": "none",
        "savefig.dpi": DPI,
    }
)

ERR = "validation error e_v\n(RMS state/input deviation)"
TEST_ERR = "held-out test error e_v\n(RMS state/input deviation)"
#: the smallest error a log axis shows (exact fits are ~1e-15)
FLOOR = 1e-16


def size(panels: int = 1, legend: bool = True) -> tuple[float, float]:
    """Figure size [inches] of ``panels`` panels (COLUMNS per row) plus, if ``legend``, the legend column."""
    cols, rows = min(panels, COLUMNS), -(-panels // COLUMNS)
    return (PANEL_W * cols + (LEGEND_W if legend else 0.0), PANEL_H * rows)


def subplots(panels: int = 1, legend: bool = True, **kw):
    """The figure and its ``panels`` axes (a flat list, row by row) in the shared size family."""
    cols, rows = min(panels, COLUMNS), -(-panels // COLUMNS)
    fig, axes = plt.subplots(rows, cols, figsize=size(panels, legend), squeeze=False, **kw)
    flat = list(axes.ravel())
    for ax in flat[panels:]:  # the unused slot of an odd panel count
        fig.delaxes(ax)
    return fig, flat[:panels]


def legend_outside(fig, axes, title: str | None = None, extra=()) -> None:
    """One legend for the figure, right of the panels (never over the data); handles from every axis,
    each label once, in drawing order, then the ``extra`` proxy handles (legend keys that are no data,
    e.g. one line style per system)."""
    seen: dict[str, object] = {}
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            seen.setdefault(lab, h)
    for h in extra:
        seen.setdefault(h.get_label(), h)
    if seen:
        fig.legend(list(seen.values()), list(seen), loc="outside right upper", title=title)


def dodge(ax, k: int, n: int, step: float = 5.0):
    """A transform shifting series ``k`` of ``n`` sideways by ``step`` points around the centre, so
    markers at the same x do not hide each other (the data stay where they are; only the drawing moves)."""
    dx = (k - (n - 1) / 2) * step
    return mtransforms.offset_copy(ax.transData, fig=ax.figure, x=dx, y=0.0, units="points")


def positive(values):
    """Log axes cannot show 0: clip to FLOOR (exact fits)."""
    return np.maximum(np.asarray(values, dtype=float), FLOOR)


def log_limits(ax, values, pad: float = 0.5) -> None:
    """y limits of a log axis covering ``values`` (also reference lines, which autoscale ignores) with
    ``pad`` decades of room, so no series sits on an edge."""
    v = positive(np.asarray(values, dtype=float)[np.isfinite(values)])
    if v.size:
        ax.set_ylim(10 ** (np.log10(v.min()) - pad), 10 ** (np.log10(v.max()) + pad))


def pad_xlim(ax, values, frac: float = 0.08) -> None:
    """x limits of a linear axis covering ``values`` with ``frac`` of the span as margin (dodged series are
    drawn through an offset transform, which autoscaling does not see)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size:
        lo, hi = v.min(), v.max()
        margin = frac * (hi - lo) if hi > lo else 0.5
        ax.set_xlim(lo - margin, hi + margin)


def empty(title):
    fig, ax = plt.subplots(figsize=size(1, legend=False))
    ax.text(0.5, 0.5, textwrap.fill(f"{title}: no results", 48), ha="center", va="center")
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


def weight_unit(system, weight: str) -> str:
    """Unit of a cost weight: the cost is dimensionless, so the weight on the square of a state or input
    in unit U is 1/U^2 (weights named after a state or input, the default features); else '1/feature'."""
    units = dict(zip(system.state_names, system.state_units)) | dict(zip(system.input_names, system.input_units))
    unit = units.get(weight)
    if unit is None:
        return "1/feature unit"
    if unit in ("", "1", "-"):
        return "dimensionless"
    return f"1/{unit}²" if " " not in unit and "/" not in unit else f"1/({unit})²"


def save(fig, stem) -> list[Path]:
    """Write ``stem``.svg and ``stem``.png (DPI) atomically; returns the paths.

    The figure is laid out once and cropped to one tight box (0.05 in of padding), then rendered once per
    format: matplotlib's ``bbox_inches="tight"`` would lay it out and draw it twice per format. Log tick
    labels become plain text (:func:`~iocbench.report.figures.ticklabels.plain_log_labels`)."""
    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    plain_log_labels(fig)
    fig.draw_without_rendering()  # runs the layout engine once
    box = fig.get_tightbbox(fig.canvas.get_renderer()).padded(0.05)
    paths = [stem.with_suffix(".svg"), stem.with_suffix(".png")]
    # no layout engine from here on (the positions just computed stay): savefig restores the engine it
    # finds after each file, and a restored "no engine" means the rc default, so the rc says none too
    with plt.rc_context({"figure.autolayout": False, "figure.constrained_layout.use": False}):
        fig.set_layout_engine(None)
        for path, kw in zip(paths, ({}, {"dpi": DPI})):
            with atomic_path(path) as tmp:
                fig.savefig(tmp, format=path.suffix[1:], bbox_inches=box, **kw)
    plt.close(fig)
    return paths


def fig_loglog(table, x: str, y: str, group: str, title: str, ctx: Context | None = None, xlabel=None, ylabel=None):
    """Cost ``y`` against ``x`` on log-log axes, one line per ``group`` (method ids are drawn in
    their styles), with the fitted slope (:func:`iocbench.report.perf.loglog_slope`) in the legend.

    Rows with the same ``x`` (e.g. N*D = 300 from N = 30, D = 10 and from N = 60, D = 5) are one point,
    their median, so a line never runs vertically; every row is still shown as a faint dot."""
    from iocbench.report.perf import loglog_slope

    if table is None or table.empty:
        return empty(title)
    if ctx is None and group == "method":
        ctx = Context({"_": table}, "_")
    labels = {"N*D": "N x D (steps x training demonstrations)", "fit_wall_s": "fit wall time [s]"}
    fig, (ax,) = subplots(1)
    groups = list(table.groupby(group))
    for k, (name, g) in enumerate(groups):
        st = ctx.style(name) if ctx is not None and group == "method" else None
        kw = {"color": st.color, "marker": st.marker} if st else {"marker": "o"}
        tr = dodge(ax, k, len(groups), 3.0)
        ax.scatter(g[x], g[y], s=10, alpha=0.35, transform=tr, color=kw.get("color"), marker=kw["marker"])
        med = g.groupby(x, as_index=False)[y].median().sort_values(x)  # one point per x: no vertical segments
        try:
            slope = loglog_slope(med[x], med[y])[0]
        except ValueError:
            slope = float("nan")
        ax.plot(med[x], med[y], "-", label=f"{st.label if st else name} (slope {slope:.2f})", transform=tr, **kw)
    ax.set_xscale("log")
    ax.set_yscale("log")
    log_limits(ax, table[y].to_numpy(float), pad=0.3)
    xs = np.sort(table[x].dropna().unique().astype(float))
    ax.set_xlim(xs.min() / 1.4, xs.max() * 1.4)
    ax.set_xticks(xs, [f"{v:g}" for v in xs])
    ax.minorticks_off()
    ax.set_xlabel(xlabel or labels.get(x, x))
    ax.set_ylabel(ylabel or labels.get(y, y))
    ax.set_title(title)
    legend_outside(fig, [ax])
    return fig
