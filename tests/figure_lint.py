"""What a reader of a drawn figure would object to, found on the laid-out figure (display coordinates):

- tick labels of one axis that overlap each other (:func:`overlapping_ticks`);
- two labelled series in one axes with the same colour, line style and marker (:func:`duplicate_looks`);
- a labelled series whose every point is drawn under another opaque series (:func:`hidden_series`): two
  series that coincide must be told apart by an offset, transparency or a note;
- a legend entry whose series draws nothing inside the axes, e.g. a line of one point without a marker
  (:func:`invisible_entries`);
- a panel with nothing drawn in it (:func:`empty_panels`);
- a legend wider than the panels it explains (:func:`wide_legends`).

Each returns a list of readable findings (empty: nothing to object to).
"""

from __future__ import annotations

import numpy as np
from matplotlib.colors import to_rgba
from matplotlib.lines import Line2D


def _renderer(fig):
    fig.draw_without_rendering()
    return fig.canvas.get_renderer()


def _name(ax) -> str:
    return ax.get_title() or ax.get_label() or "axes"


def overlapping_ticks(fig) -> list[str]:
    """Pairs of visible, non-empty tick labels of one axis whose boxes overlap."""
    r = _renderer(fig)
    out = []
    for ax in fig.axes:
        if not ax.get_visible() or not ax.axison:
            continue
        for which, labels in (("x", ax.get_xticklabels()), ("y", ax.get_yticklabels())):
            boxes = [(t.get_text(), t.get_window_extent(r)) for t in labels if t.get_visible() and t.get_text().strip()]
            for i in range(len(boxes)):
                for j in range(i + 1, len(boxes)):
                    (a, ba), (b, bb) = boxes[i], boxes[j]
                    ov_w = min(ba.x1, bb.x1) - max(ba.x0, bb.x0)
                    ov_h = min(ba.y1, bb.y1) - max(ba.y0, bb.y0)
                    if ov_w > 0.5 and ov_h > 0.5:
                        out.append(f"{_name(ax)}: {which} tick labels {a!r} and {b!r} overlap")
    return out


def _labelled(ax) -> list[Line2D]:
    return [ln for ln in ax.get_lines() if ln.get_visible() and not ln.get_label().startswith("_")]


def _look(ln: Line2D) -> tuple:
    ls = ln.get_linestyle()
    return (tuple(np.round(to_rgba(ln.get_color()), 3)), "None" if ls in ("None", "none", "", " ") else ls,
            ln.get_marker() or "None")  # fmt: skip


def _seen_look(ln: Line2D) -> tuple:
    """What a reader sees of a series: colour, line style (none for a single point: no line is drawn),
    marker and its fill."""
    color, ls, marker = _look(ln)
    points = np.isfinite(np.column_stack([np.asarray(ln.get_xdata(), float), np.asarray(ln.get_ydata(), float)]))
    if points.all(axis=1).sum() < 2:
        ls = "None"
    face = ln.get_markerfacecolor()
    return color, ls, marker, tuple(np.round(to_rgba(face), 3)) if marker != "None" else None


def duplicate_looks(fig) -> list[str]:
    """Labelled series of one axes that look the same: colour, line style (a one-point series has none),
    marker and marker fill."""
    out = []
    for ax in fig.axes:
        seen: dict[tuple, str] = {}
        for ln in _labelled(ax):
            look = _seen_look(ln)
            if look in seen and seen[look] != ln.get_label():
                out.append(f"{_name(ax)}: {seen[look]!r} and {ln.get_label()!r} look the same {look}")
            seen.setdefault(look, ln.get_label())
    return out


def _display_points(ln: Line2D) -> np.ndarray:
    xy = np.column_stack([np.asarray(ln.get_xdata(), float), np.asarray(ln.get_ydata(), float)])
    xy = xy[np.isfinite(xy).all(axis=1)]
    return ln.get_transform().transform(xy) if len(xy) else xy


def _opaque(ln: Line2D) -> bool:
    alpha = ln.get_alpha()
    return (alpha is None or alpha >= 0.95) and to_rgba(ln.get_color())[3] >= 0.95


def hidden_series(fig, tol: float = 0.75) -> list[str]:
    """Labelled series every point of which lies (within ``tol`` pixels) under a later-drawn, opaque, solid
    series at least as thick: nothing of it can be seen."""
    _renderer(fig)
    out = []
    for ax in fig.axes:
        lines = sorted(_labelled(ax), key=lambda ln: ln.get_zorder())  # drawing order (stable)
        pts = [_display_points(ln) for ln in lines]
        for i, low in enumerate(lines):
            if len(pts[i]) == 0:
                continue
            for j in range(i + 1, len(lines)):
                top = lines[j]
                if not _opaque(top) or _look(top)[1] not in ("-", "solid") or len(pts[j]) == 0:
                    continue
                if top.get_linewidth() < low.get_linewidth():
                    continue
                if low.get_marker() not in (None, "None", "none", "") and (
                    top.get_marker() != low.get_marker() or top.get_markersize() < low.get_markersize()
                ):
                    continue
                d = np.abs(pts[i][:, None, :] - pts[j][None, :, :]).max(axis=2).min(axis=1)
                if len(pts[i]) > 1 and len(pts[j]) == len(pts[i]) and (d <= tol).all():
                    out.append(f"{_name(ax)}: {low.get_label()!r} is hidden under {top.get_label()!r}")
                    break
    return out


def invisible_entries(fig) -> list[str]:
    """Labelled series of an axes with no finite point inside its view limits."""
    out = []
    for ax in fig.axes:
        (x0, x1), (y0, y1) = sorted(ax.get_xlim()), sorted(ax.get_ylim())
        for ln in _labelled(ax):
            xy = np.column_stack([np.asarray(ln.get_xdata(), float), np.asarray(ln.get_ydata(), float)])
            if not ln.get_transform().contains_branch(ax.transData):
                continue  # drawn in axes or figure coordinates (a reference mark), not a data series
            inside = np.isfinite(xy).all(axis=1) & (xy[:, 0] >= x0) & (xy[:, 0] <= x1)
            inside &= (xy[:, 1] >= y0) & (xy[:, 1] <= y1)
            marker = ln.get_marker() not in (None, "None", "none", "")
            line = _look(ln)[1] != "None" and ln.get_linewidth() > 0
            if not inside.any() or not (marker or (line and inside.sum() > 1)):
                out.append(f"{_name(ax)}: {ln.get_label()!r} draws nothing inside the axes")
    return out


def empty_panels(fig) -> list[str]:
    """Axes with their frame on but no line, collection, patch, image or text drawn inside."""
    out = []
    for ax in fig.axes:
        if not ax.get_visible() or not ax.axison:
            continue
        drawn = any(len(ln.get_xdata()) for ln in ax.get_lines())
        drawn |= any(len(c.get_offsets()) or len(c.get_paths()) for c in ax.collections)
        drawn |= bool(ax.patches) or bool(ax.images) or bool(ax.texts)
        if not drawn:
            out.append(f"{_name(ax)}: empty panel")
    return out


def wide_legends(fig, share: float = 0.9) -> list[str]:
    """Legends beside the panels wider than ``share`` of the widest panel; legends above or below them
    wider than the panels together."""
    r = _renderer(fig)
    boxes = [ax.get_window_extent(r) for ax in fig.axes if ax.get_visible() and ax.axison]
    if not boxes:
        return []
    widest = max(b.width for b in boxes)
    left, right = min(b.x0 for b in boxes), max(b.x1 for b in boxes)
    legends = list(fig.legends) + [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    out = []
    for lg in legends:
        box = lg.get_window_extent(r)
        beside = box.x0 >= right - 1 or box.x1 <= left + 1
        limit = share * widest if beside else right - left
        if box.width > limit:
            out.append(f"a legend {box.width:.0f} px wide {'beside' if beside else 'across'} panels of {limit:.0f} px")
    return out


CHECKS = (overlapping_ticks, duplicate_looks, hidden_series, invisible_entries, empty_panels, wide_legends)


def findings(fig) -> list[str]:
    """Every finding of every check on ``fig``."""
    return [f for check in CHECKS for f in check(fig)]
