"""Figures scored against the truth: the noise study with its floor, the paper's literal settings."""

from __future__ import annotations

import numpy as np

from iocbench.report.figures import TEST_ERR, context, dodge, empty, legend_outside, log_limits, positive, subplots
from iocbench.report.registry import figure
from iocbench.report.rows import ok_rows
from iocbench.report.style import ordered


@figure(
    "noise_truth",
    "Held-out error under observation noise scored against the truth (solid, filled markers: e_v on the "
    "NOISE-FREE test trajectories from the true endpoints) and against the observed noisy test demos "
    "(dotted, open markers); the grey dashes mark the noise floor sigma sqrt(n + m) of the observed score; "
    "one figure per system and number of training demos, methods dodged sideways. What to see: a method "
    "that tracks the truth stays below the floor; one near the floor fits the noise.",
)
def fig_noise_truth(df, ctx=None) -> dict:
    ctx = context(df, ctx)
    rows = ok_rows(df)
    if rows.empty:
        return {"": empty("noise")}
    if "test_error_observed" not in rows:  # rows from before the noise-free scoring
        rows = rows.assign(test_error_observed=rows["test_error"])
    if "noise_floor" not in rows:
        rows = rows.assign(noise_floor=float("nan"))
    out = {}
    levels = sorted(rows["noise"].unique())
    x_of = {v: i for i, v in enumerate(levels)}
    for (system, D), g in rows.groupby(["system", "D_train"]):
        fig, (ax,) = subplots(1)
        methods = ordered(ctx.styles, g["method"])
        for k, method in enumerate(methods):
            h, st, tr = g[g["method"] == method], ctx.style(method), dodge(ax, k, len(methods), 4.0)
            x = h["noise"].map(x_of)
            ax.scatter(x, positive(h["test_error"]), s=10, alpha=0.4, color=st.color, marker=st.marker,
                       transform=tr, linewidths=0)  # fmt: skip
            med = h.assign(x=x).groupby("x")[["test_error", "test_error_observed"]].median()
            # noise 0 (exact data, errors near round-off) is another regime: its median is a marker of
            # its own, not joined to the noisy levels across many decades
            zero = med.index == x_of.get(0.0, -1)
            noisy = med[~zero]
            ax.plot(noisy.index, positive(noisy["test_error"]), "-", color=st.color, marker=st.marker, label=st.label,
                    transform=tr)  # fmt: skip
            ax.plot(noisy.index, positive(noisy["test_error_observed"]), ":", color=st.color, marker=st.marker,
                    markerfacecolor="white", transform=tr)  # fmt: skip
            if zero.any():
                ax.plot(med.index[zero], positive(med["test_error"][zero]), linestyle="none", color=st.color,
                        marker=st.marker, transform=tr, label=st.label if noisy.empty else None)  # fmt: skip
        floor = g.groupby("noise")["noise_floor"].median()
        floor = floor[floor > 0]  # noise 0 has no floor: never drawn as a tiny number on the log axis
        if not floor.empty:
            ax.plot([x_of[v] for v in floor.index], floor.values, "--", color="grey", marker="_", markersize=28,
                    markeredgewidth=1.5, label="noise floor")  # fmt: skip
        ax.set_xticks(range(len(levels)), [f"{v:g}" for v in levels])
        ax.set_xlim(-0.5, len(levels) - 0.5)
        ax.set_yscale("log")
        values = np.r_[g["test_error"].to_numpy(float), g["test_error_observed"].to_numpy(float), floor.values]
        log_limits(ax, values, pad=0.4)
        ax.set_xlabel("observation noise std (state/input units)")
        ax.set_ylabel("held-out test error e_v")
        ax.set_title(f"{system}, D_train = {D}")
        legend_outside(fig, [ax], title="solid: vs truth\ndotted: vs noisy demos")
        out[f"{system}_D{D}"] = fig
    return out


@figure(
    "literal_settings",
    "TTD-IOC with the paper's literal settings (absolute beta and frequency grid of each system) and the "
    "suite's defaults, with spIOC: held-out test error (left) and max weight error (right) per noise level, "
    "one figure per system; dots are seeds, bars medians, TTD-IOC's settings in shades, line styles and "
    "markers of its colour. What to see: whether a literal setting lands decades above the suite's default.",
)
def fig_literal(df, ctx=None) -> dict:
    from iocbench.report.claims.beyond import with_setting

    ctx = context(df, ctx)
    rows = with_setting(ok_rows(df))
    if rows.empty:
        return {"": empty("literal settings")}
    rows = rows.assign(variant=[s or ctx.style(m).label for s, m in zip(rows["setting"], rows["method"])])
    looks = variant_looks(rows, ctx)
    out = {}
    for system, g in rows.groupby("system"):
        fig, axes = subplots(2)
        variants = sorted(g["variant"].unique())
        noises = sorted(g["noise"].unique())
        for ax, (metric, ylabel) in zip(axes, METRIC_LABELS.items()):
            for k, v in enumerate(variants):
                h = g[g["variant"] == v]
                color, ls, marker = looks[v]
                for i, nz in enumerate(noises):
                    vals = h[h["noise"] == nz][metric]
                    x = i + (k - (len(variants) - 1) / 2) * 0.18
                    ax.scatter([x] * len(vals), positive(vals), s=10, alpha=0.5, color=color, marker=marker)
                    ax.plot([x - 0.07, x + 0.07], positive([vals.median()] * 2), color=color, lw=2.5, linestyle=ls,
                            marker=marker, markevery=[1], label=v if i == 0 else None)  # fmt: skip
            ax.set_xticks(range(len(noises)), [f"{v:g}" for v in noises])
            ax.set_xlim(-0.6, len(noises) - 0.4)
            ax.set_xlabel("observation noise std (state/input units)")
            ax.set_yscale("log")
            ax.set_ylabel(ylabel)
            ax.grid(True, axis="y", which="both", alpha=0.3)
            ax.set_title(PANEL_TITLES[metric])
        fig.suptitle(f"{system}: the paper's literal settings against the suite's defaults")
        legend_outside(fig, axes, title="method and setting")
        out[system] = fig
    return out


#: titles of the literal-settings panels
PANEL_TITLES = {"test_error": "held-out test error", "weight_error_max": "max weight error"}
#: y labels (with units) of the literal-settings panels
METRIC_LABELS = {"test_error": TEST_ERR, "weight_error_max": "max weight error\n|Theta_hat - Theta| / max |Theta|"}


def variant_looks(rows, ctx) -> dict:
    """{variant: (colour, line style, marker)}: each method's own colour; its settings as lighter shades
    (evenly spread towards white, at most 60 %), other line styles and markers of that colour, in name
    order, so no two variants look alike."""
    from matplotlib.colors import to_rgb

    looks: dict[str, tuple[tuple[float, ...], str, str]] = {}
    per_method: dict[str, list[str]] = {}
    for v in sorted(rows["variant"].unique()):
        per_method.setdefault(rows.loc[rows["variant"] == v, "method"].iloc[0], []).append(v)
    for method, names in per_method.items():
        base, first = to_rgb(ctx.style(method).color), ctx.style(method).marker
        markers = [first] + [m for m in ("o", "s", "^", "D", "v", "P", "X") if m != first]
        for k, v in enumerate(names):
            mix = 0.6 * k / max(len(names) - 1, 1)  # towards white
            looks[v] = (tuple(c + (1 - c) * mix for c in base), ("-", "--", ":", "-.")[k % 4], markers[k % 7])
    return looks
