"""One function per paper figure. Each takes result rows (pandas) and returns a matplotlib Figure.

Errors are the paper's validation error (eq. validationerror) in state/input units, on log axes as
in the paper; every seed is drawn as a point and the median as a line or marker, so the seed spread
is visible. ``save(fig, stem)`` writes SVG and PNG.
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

LABELS = {
    "ttd-ioc": "TTD-IOC",
    "spioc": "spIOC",
    "per-step-kkt": "per-step KKT",
    "sliding-window-kf": "sliding-window KF",
}
COLORS = {"ttd-ioc": "tab:blue", "spioc": "tab:orange", "per-step-kkt": "tab:green", "sliding-window-kf": "tab:red"}
MARKERS = {"ttd-ioc": "o", "spioc": "s", "per-step-kkt": "^", "sliding-window-kf": "D"}
ERR = "validation error e_v (state/input units)"


def _ok(df, evaluated_on="test"):
    if df is None or df.empty:
        return pd.DataFrame()
    out = df[df["status"] == "ok"]
    return out[out["evaluated_on"] == evaluated_on] if "evaluated_on" in out else out


def _positive(values):
    """Log axes cannot show 0: clip to 1e-16 (exact fits)."""
    return np.maximum(np.asarray(values, dtype=float), 1e-16)


def _empty(title):
    fig, ax = plt.subplots(figsize=(5, 3))
    ax.text(0.5, 0.5, f"{title}: no results", ha="center", va="center")
    ax.set_axis_off()
    return fig


def save(fig, stem) -> list[Path]:
    """Write ``stem``.svg and ``stem``.png (150 dpi); returns the paths."""
    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    paths = [stem.with_suffix(".svg"), stem.with_suffix(".png")]
    fig.savefig(paths[0], bbox_inches="tight")
    fig.savefig(paths[1], dpi=150, bbox_inches="tight")
    plt.close(fig)
    return paths


def fig_sliding_window(df) -> plt.Figure:
    """Paper fig. 'the effect of increasing nonlinearity': sliding-window KF error vs profile order."""
    df = _ok(df)
    if df.empty:
        return _empty("sliding window")
    fig, ax = plt.subplots(figsize=(5, 3.4))
    for method, g in df.groupby("method"):
        order = g["profile"].str.extract(r"(\d+)$")[0].astype(int)
        ax.scatter(
            order, _positive(g["val_error"]), s=14, alpha=0.5, color=COLORS.get(method), marker=MARKERS.get(method, "o")
        )
        med = g.assign(order=order).groupby("order")["val_error"].median()
        ax.plot(
            med.index,
            _positive(med.values),
            "-",
            color=COLORS.get(method),
            marker=MARKERS.get(method, "o"),
            label=LABELS.get(method, method) + " (median)",
        )
    ax.set_yscale("log")
    ax.set_xlabel("order k of the profile 3 + 1.5 sin(k t)")
    ax.set_ylabel(ERR)
    ax.set_title("Sliding window vs nonlinearity of Theta(t) (spring1)")
    ax.legend(fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    return fig


def fig_compare(df, metric="test_error") -> plt.Figure:
    """Paper fig. 'Comparison between the validation errors': per system and profile, every method."""
    df = _ok(df)
    if df.empty:
        return _empty("comparison")
    systems = sorted(df["system"].unique())
    fig, axes = plt.subplots(1, len(systems), figsize=(5.2 * len(systems), 3.6), squeeze=False)
    methods = [m for m in LABELS if m in set(df["method"])] + sorted(set(df["method"]) - set(LABELS))
    for ax, system in zip(axes[0], systems):
        g = df[df["system"] == system]
        profiles = sorted(g["profile"].unique())
        width = 0.8 / max(len(methods), 1)
        for k, method in enumerate(methods):
            for i, profile in enumerate(profiles):
                vals = g[(g["profile"] == profile) & (g["method"] == method)][metric]
                if vals.empty:
                    continue
                x = i + (k - (len(methods) - 1) / 2) * width
                ax.scatter(
                    np.full(len(vals), x),
                    _positive(vals),
                    s=12,
                    alpha=0.5,
                    color=COLORS.get(method),
                    marker=MARKERS.get(method, "o"),
                )
                ax.plot(
                    [x - width / 2.5, x + width / 2.5],
                    _positive([vals.median()] * 2),
                    "-",
                    color=COLORS.get(method),
                    lw=2.5,
                    label=LABELS.get(method, method) if i == 0 else None,
                )
        ax.set_xticks(range(len(profiles)), profiles)
        ax.set_yscale("log")
        ax.set_xlabel("true profile of the time-varying weight")
        ax.set_ylabel(("held-out test" if metric == "test_error" else "validation") + " error e_v")
        ax.set_title(system)
        ax.grid(True, axis="y", which="both", alpha=0.3)
    axes[0][0].legend(fontsize=8)
    fig.tight_layout()
    return fig


def fig_noise(df) -> plt.Figure:
    """Beyond the paper: held-out test error against observation noise, one panel per D_train."""
    df = _ok(df)
    if df.empty:
        return _empty("noise and data amount")
    sizes = sorted(df["D_train"].unique())
    levels = sorted(df["noise"].unique())
    fig, axes = plt.subplots(1, len(sizes), figsize=(4.2 * len(sizes), 3.4), squeeze=False, sharey=True)
    methods = [m for m in LABELS if m in set(df["method"])] + sorted(set(df["method"]) - set(LABELS))
    for ax, D in zip(axes[0], sizes):
        g = df[df["D_train"] == D]
        for method in methods:
            h = g[g["method"] == method]
            if h.empty:
                continue
            x = h["noise"].map(levels.index)
            ax.scatter(
                x,
                _positive(h["test_error"]),
                s=12,
                alpha=0.5,
                color=COLORS.get(method),
                marker=MARKERS.get(method, "o"),
            )
            med = h.assign(x=x).groupby("x")["test_error"].median()
            ax.plot(
                med.index,
                _positive(med.values),
                "-",
                color=COLORS.get(method),
                marker=MARKERS.get(method, "o"),
                label=LABELS.get(method, method),
            )
        ax.set_xticks(range(len(levels)), [f"{v:g}" for v in levels])
        ax.set_yscale("log")
        ax.set_xlabel("observation noise std (state/input units)")
        ax.set_title(f"sys1, theta_m1, D_train = {D}")
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].set_ylabel("held-out test error e_v")
    axes[0][0].legend(fontsize=8)
    fig.tight_layout()
    return fig


def fig_E(df) -> plt.Figure:
    """Paper fig. 'The effect of varying E' (truth: 2 trigonometric features), spIOC as reference."""
    df = _ok(df)
    if df.empty:
        return _empty("varying E")
    fig, ax = plt.subplots(figsize=(5, 3.4))
    ttd = df[df["method"] == "ttd-ioc"]
    ax.scatter(ttd["E"], _positive(ttd["test_error"]), s=14, alpha=0.5, color=COLORS["ttd-ioc"])
    med = ttd.groupby("E")["test_error"].median()
    ax.plot(med.index, _positive(med.values), "o-", color=COLORS["ttd-ioc"], label="TTD-IOC (median)")
    sp = df[df["method"] == "spioc"]["test_error"]
    if not sp.empty:
        ax.axhline(max(sp.median(), 1e-16), color=COLORS["spioc"], ls="--", label="spIOC (median)")
    ax.set_yscale("log")
    ax.set_xticks(sorted(ttd["E"].dropna().unique().astype(int)))
    ax.set_xlabel("number of frequencies E")
    ax.set_ylabel("held-out test error e_v")
    ax.set_title("Effect of E (sys1, theta_m1)")
    ax.legend(fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    return fig


def fig_transfer(df, axis: str) -> plt.Figure:
    """Paper figs. 'varying in Ts' / 'varying in N': trained at Ts = 0.1, N = 60, evaluated on new demos."""
    col = {"Ts": "eval_Ts", "N": "eval_N"}[axis]
    other = {"Ts": "eval_N", "N": "eval_Ts"}[axis]
    df = _ok(df, evaluated_on="eval")
    if not df.empty:
        df = df[df[other] == df[other.replace("eval_", "")]]  # vary only this axis
    if df.empty:
        return _empty(f"varying {axis}")
    profiles = sorted(df["profile"].unique())
    fig, axes = plt.subplots(1, len(profiles), figsize=(4.2 * len(profiles), 3.4), squeeze=False, sharey=True)
    for ax, profile in zip(axes[0], profiles):
        g = df[df["profile"] == profile]
        for method, gm in g.groupby("method"):
            med = gm.groupby(col)["eval_error"].median()
            ax.scatter(gm[col], _positive(gm["eval_error"]), s=12, alpha=0.4, color=COLORS.get(method))
            ax.plot(
                med.index,
                _positive(med.values),
                marker=MARKERS.get(method, "o"),
                color=COLORS.get(method),
                label=LABELS.get(method, method),
            )
        ax.set_yscale("log")
        ax.set_xlabel("sampling time Ts [s]" if axis == "Ts" else "horizon N [steps]")
        ax.set_title(f"sys1, {profile}")
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].set_ylabel("error e_v on new demos")
    axes[0][0].legend(fontsize=8)
    fig.tight_layout()
    return fig


def fig_theta(df, system: str) -> plt.Figure:
    """Estimated vs true time-varying weight, per profile and method (first seed): the estimate's stored
    Theta_hat at its training instants against the true Theta(t)."""
    from iocbench import plugins

    df = _ok(df)
    df = df[df["system"] == system] if not df.empty else df
    if df.empty:
        return _empty(f"Theta(t) on {system}")
    sysobj = plugins.get_system(system)
    profiles = sorted(df["profile"].unique())
    fig, axes = plt.subplots(1, len(profiles), figsize=(4.2 * len(profiles), 3.4), squeeze=False)
    j = sysobj.weight_names.index(sysobj.varying)
    for ax, profile in zip(axes[0], profiles):
        g = df[df["profile"] == profile].sort_values("seed")
        Ts, N = float(g["Ts"].iloc[0]), int(g["N"].iloc[0])
        t = np.linspace(0, Ts * (N - 1), 300)
        ax.plot(t, sysobj.true_theta(plugins.get_profile(profile), t)[:, j], "k-", lw=2.5, label="true")
        for method, gm in g.groupby("method"):
            est = json.loads(gm["estimate"].iloc[0])
            ax.plot(
                est["t"],
                np.asarray(est["theta"])[:, j],
                "--",
                color=COLORS.get(method),
                label=LABELS.get(method, method),
            )
        ax.set_xlabel("time t [s]")
        ax.set_title(f"{system}, {profile}")
        ax.grid(True, alpha=0.3)
    axes[0][0].set_ylabel(f"weight theta_{sysobj.varying}(t)")
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    return fig


def fig_fit_time(df) -> plt.Figure:
    """Fit wall time [s] of every method on the same cells (log scale)."""
    df = _ok(df)
    if df.empty:
        return _empty("fit time")
    fig, ax = plt.subplots(figsize=(6, 3.4))
    methods = sorted(df["method"].unique())
    for k, method in enumerate(methods):
        for i, system in enumerate(sorted(df["system"].unique())):
            vals = df[(df["method"] == method) & (df["system"] == system)]["fit_wall_s"]
            x = k + 0.2 * (i - 0.5)
            ax.scatter(
                np.full(len(vals), x),
                vals,
                s=12,
                alpha=0.6,
                color=COLORS.get(method),
                marker="o" if i == 0 else "x",
                label=system if k == 0 else None,
            )
    ax.set_xticks(range(len(methods)), [LABELS.get(m, m) for m in methods], fontsize=8)
    ax.set_yscale("log")
    ax.set_ylabel("fit wall time [s]")
    ax.legend(fontsize=8, title="system (o / x)")
    ax.grid(True, axis="y", which="both", alpha=0.3)
    return fig


def fig_loglog(table: pd.DataFrame, x: str, y: str, group: str, title: str) -> plt.Figure:
    """Cost y against x on log-log axes, one line per group, with the fitted slope in the legend."""
    if table is None or table.empty:
        return _empty(title)
    fig, ax = plt.subplots(figsize=(5, 3.4))
    for name, g in table.groupby(group):
        g = g.sort_values(x)
        slope = np.polyfit(np.log(g[x]), np.log(g[y]), 1)[0] if len(g) > 1 else float("nan")
        ax.plot(g[x], g[y], "o-", label=f"{name} (slope {slope:.2f})")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    ax.set_title(title)
    ax.legend(fontsize=7)
    ax.grid(True, which="both", alpha=0.3)
    return fig
