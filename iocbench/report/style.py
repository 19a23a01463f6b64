"""One look per method in every figure and table: label, colour and marker.

They come from the result rows (``method_label``, ``method_color``, ``method_marker``: the plugin's
class attributes, or a study file's override), else from the registered plugin. A method without a
colour or marker gets the next free one of a fixed palette, assigned in method-name order, so the
same results always get the same look.
"""

from __future__ import annotations

from dataclasses import dataclass

import pandas as pd

from iocbench import plugins

PALETTE = (
    "tab:blue",
    "tab:orange",
    "tab:green",
    "tab:red",
    "tab:purple",
    "tab:brown",
    "tab:pink",
    "tab:gray",
    "tab:olive",
    "tab:cyan",
)
MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*", "<", ">")


@dataclass(frozen=True)
class Style:
    label: str
    color: str
    marker: str


def _first(values) -> str | None:
    for v in values:
        if isinstance(v, str) and v:
            return v
    return None


def method_styles(*frames: pd.DataFrame) -> dict[str, Style]:
    """{method id: Style} over every method in the given result frames."""
    seen: dict[str, dict] = {}
    for df in frames:
        if df is None or df.empty or "method" not in df:
            continue
        for method, g in df.groupby("method", sort=True):
            entry = seen.setdefault(method, {"label": None, "color": None, "marker": None})
            for key in entry:
                col = f"method_{key}"
                if entry[key] is None and col in g:
                    entry[key] = _first(g[col].dropna().unique())
    for method, entry in seen.items():  # rows without a look: the registered plugin's own
        if None in entry.values() and method in plugins.index("method"):
            cls = plugins.method_class(method)
            for key in entry:
                entry[key] = entry[key] or getattr(cls, key, None)
    used_colors = {e["color"] for e in seen.values() if e["color"]}
    used_markers = {e["marker"] for e in seen.values() if e["marker"]}
    free_colors = [c for c in PALETTE if c not in used_colors] or list(PALETTE)
    free_markers = [m for m in MARKERS if m not in used_markers] or list(MARKERS)
    out, n_color, n_marker = {}, 0, 0
    for method, e in sorted(seen.items()):
        color, marker = e["color"], e["marker"]
        if not color:
            color, n_color = free_colors[n_color % len(free_colors)], n_color + 1
        if not marker:
            marker, n_marker = free_markers[n_marker % len(free_markers)], n_marker + 1
        out[method] = Style(e["label"] or method, color, marker)
    return out


def ordered(styles: dict[str, Style], methods) -> list[str]:
    """``methods`` in a stable display order (by label)."""
    return sorted(set(methods), key=lambda m: styles[m].label.lower() if m in styles else m)
