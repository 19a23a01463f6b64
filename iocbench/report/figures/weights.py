"""Weight errors beside prediction errors: the weight-error counterpart of every paper figure, test
error against weight error over all cells, and the identifiability diagnostic.

A small trajectory error does not mean the weights were found (sys2: per-step KKT predicts to 1e-15
with a weight error of order 1); these figures show the relative max |Theta_hat - Theta|
(``weight_error_max``, :mod:`iocbench.core.metrics`) in the same layout as the error figures.
"""

from __future__ import annotations

import textwrap

import numpy as np
from matplotlib.ticker import MaxNLocator

from iocbench.report.figures import context, dodge, empty, legend_outside, log_limits, positive, subplots, where
from iocbench.report.registry import figure
from iocbench.report.rows import ok_rows
from iocbench.report.style import ordered

WERR = "max weight error |Theta_hat - Theta| / max |Theta|"


def _order(profile) -> float:
    digits = "".join(ch for ch in str(profile)[::-1] if ch.isdigit())[::-1]
    return float(digits) if digits else float("nan")


def by_category(df, ctx, x: str, metric: str, ylabel: str, title: str, xlabel: str | None = None, xmap=None):
    """``metric`` of every method against the categories of column ``x`` (dots seeds, line medians), each
    method dodged sideways by a few points so equal values do not hide each other. With ``x`` the noise
    std, noise 0 (exact data: errors near round-off) is another regime: its median is a marker of its own,
    never joined by a line to the noisy levels many decades away."""
    if df.empty or x not in df or metric not in df:
        return empty(title)
    fig, (ax,) = subplots(1)
    values = sorted(df[x].dropna().unique(), key=lambda v: xmap(v) if xmap else v)
    pos = {v: i for i, v in enumerate(values)}
    methods = ordered(ctx.styles, df["method"])
    apart = {pos[v] for v in values if x == "noise" and v == 0}
    for k, method in enumerate(methods):
        g, st, tr = df[df["method"] == method], ctx.style(method), dodge(ax, k, len(methods), 4.0)
        xs = g[x].map(pos)
        ax.scatter(xs, positive(g[metric]), s=12, alpha=0.45, color=st.color, marker=st.marker, transform=tr,
                   linewidths=0)  # fmt: skip
        med = g.assign(_x=xs).groupby("_x")[metric].median()
        joined = med[~med.index.isin(apart)]
        ax.plot(joined.index, positive(joined.values), "-", color=st.color, marker=st.marker, label=st.label,
                transform=tr)  # fmt: skip
        lone = med[med.index.isin(apart)]
        if not lone.empty:
            ax.plot(lone.index, positive(lone.values), linestyle="none", color=st.color, marker=st.marker,
                    transform=tr, label=st.label if joined.empty else None)  # fmt: skip
    ax.set_xticks(range(len(values)), [f"{v:g}" if isinstance(v, float) else str(v) for v in values])
    if len(values) > 4 and max(len(str(v)) for v in values) > 5:
        ax.tick_params(axis="x", labelrotation=30)
    ax.set_xlim(-0.5, len(values) - 0.5)
    ax.set_yscale("log")
    log_limits(ax, df[metric].to_numpy(float), pad=0.4)
    ax.set_xlabel(xlabel or X_LABELS.get(x, x))
    ax.set_ylabel(textwrap.fill(ylabel, 34))
    ax.set_title(textwrap.fill(title, 48))
    legend_outside(fig, [ax], title="method (dots: seeds,\nline: median)")
    ax.grid(True, which="both", alpha=0.3)
    return fig


#: x labels of the category axes
X_LABELS = {
    "profile": "true weight profile",
    "E": "number of frequencies E",
    "system": "system",
    "noise": "observation noise std (state/input units)",
}


@figure(
    "compare_weights",
    "Max weight error of every method per system and profile (the weight-error counterpart of the paper's Fig. 3).",
)
def fig_compare_weights(df, ctx=None) -> dict:
    ctx = context(df, ctx)
    rows = ok_rows(df)
    if rows.empty:
        return {"": empty("weight errors")}
    return {
        s: by_category(rows[rows["system"] == s], ctx, "profile", "weight_error_max", WERR, f"weight error, {s}")
        for s in sorted(rows["system"].unique())
    }


@figure(
    "sliding_window_weights",
    "Max weight error against the order k of 3 + 1.5 sin(k t) (the counterpart of the paper's Fig. 1).",
)
def fig_sliding_weights(df, ctx=None):
    ctx = context(df, ctx)
    rows = ok_rows(df)
    return by_category(
        rows, ctx, "profile", "weight_error_max", WERR, f"weight error vs nonlinearity ({where(rows)})", xmap=_order
    )


@figure("selected_window", "Window length the sliding window selects on the validation demos, per profile.")
def fig_selected_window(df, ctx=None):
    rows = ok_rows(df)
    rows = rows[rows.get("sel_param", "") == "window"] if not rows.empty and "sel_param" in rows else rows.iloc[0:0]
    if rows.empty:
        return empty("selected window")
    fig, (ax,) = subplots(1, legend=False)
    order = rows["profile"].map(_order)
    jitter = 0.08 * (rows["seed"].astype(float) - rows["seed"].astype(float).mean())
    ax.scatter(order + jitter, rows["sel_value"].astype(float), s=18, alpha=0.7)
    ax.set_xlabel("order k of the profile 3 + 1.5 sin(k t)")
    ax.set_ylabel("selected window M [steps]")
    for axis in (ax.xaxis, ax.yaxis):  # both are integers: no half-integer ticks
        axis.set_major_locator(MaxNLocator(integer=True))
    ax.set_title(f"sliding window: selected M ({where(rows.drop(columns='profile'))})")
    ax.grid(True, alpha=0.3)
    return fig


@figure("effect_E_weights", "Max weight error against E (the counterpart of the paper's Fig. 4).")
def fig_E_weights(df, ctx=None):
    ctx = context(df, ctx)
    rows = ok_rows(df)
    if rows.empty or "param_E" not in rows:
        return empty("weight error vs E")
    rows = rows.assign(E=rows["param_E"].map(lambda v: "-" if v != v or v is None else f"E={int(v)}"))
    return by_category(rows, ctx, "E", "weight_error_max", WERR, f"weight error vs E ({where(rows)})")


def _transfer_weights(df, ctx, axis: str):
    ctx = context(df, ctx)
    col, other = {"Ts": ("eval_Ts", "eval_N"), "N": ("eval_N", "eval_Ts")}[axis]
    rows = ok_rows(df, evaluated_on=None)
    if rows.empty:
        return empty(f"weight error vs {axis}")
    rows = rows[rows[other] == rows[other.replace("eval_", "")]]
    return by_category(
        rows,
        ctx,
        col,
        "eval_weight_error_max",
        WERR + " at the new demos' instants",
        f"weight error at other {axis} ({where(rows)})",
        "sampling time Ts [s]" if axis == "Ts" else "horizon N [steps]",
    )


@figure(
    "transfer_Ts_weights",
    "Max weight error at the instants of new demos at other Ts (the counterpart of the paper's Fig. 5).",
)
def fig_transfer_Ts_weights(df, ctx=None):
    return _transfer_weights(df, ctx, "Ts")


@figure(
    "transfer_N_weights",
    "Max weight error at the instants of new demos at other N (the counterpart of the paper's Fig. 6).",
)
def fig_transfer_N_weights(df, ctx=None):
    return _transfer_weights(df, ctx, "N")


@figure(
    "noise_weights",
    "Max weight error (against the true weights) under observation noise, per system and number of training "
    "demos; noise 0 is a marker of its own. What to see: how far noise lifts each method's weight error.",
)
def fig_noise_weights(df, ctx=None) -> dict:
    ctx = context(df, ctx)
    rows = ok_rows(df)
    if rows.empty:
        return {"": empty("weight error under noise")}
    return {
        f"{s}_D{D}": by_category(g, ctx, "noise", "weight_error_max", WERR, f"weight error, {s}, D_train = {D}")
        for (s, D), g in rows.groupby(["system", "D_train"])
    }


@figure(
    "test_vs_weight",
    "Held-out test error against max weight error over every cell of every study (each method in its style). "
    "What to see: points low but far right predict well with wrong weights.",
)
def fig_test_vs_weight(df, ctx=None):
    ctx = context(df, ctx)
    frames = [ok_rows(f) for f in ctx.frames.values()] if ctx.frames else [ok_rows(df)]
    frames = [f for f in frames if not f.empty and {"test_error", "weight_error_max"} <= set(f.columns)]
    if not frames:
        return empty("test vs weight error")
    import pandas as pd

    rows = pd.concat([f[["method", "system", "test_error", "weight_error_max"]] for f in frames], ignore_index=True)
    fig, (ax,) = subplots(1)
    for method in ordered(ctx.styles, rows["method"]):
        g, st = rows[rows["method"] == method], ctx.style(method)
        ax.scatter(
            positive(g["weight_error_max"]),
            positive(g["test_error"]),
            s=10,
            alpha=0.5,
            color=st.color,
            marker=st.marker,
            label=f"{st.label} ({len(g)})",
        )
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(textwrap.fill(WERR, 40))
    ax.set_ylabel("held-out test error e_v")
    ax.set_title("prediction error vs weight error, all cells")
    legend_outside(fig, [ax], title="method (cells)")
    ax.grid(True, which="both", alpha=0.3)
    return fig


@figure(
    "identifiability",
    "Identifiability at the estimate: condition number of the column-normalised KKT regressor of each method's "
    "model (constant weights for spIOC; inf = rank-deficient, drawn at the top) per system and profile; the "
    "claims table names the undetermined weights.",
)
def fig_identifiability(df, ctx=None) -> dict:
    ctx = context(df, ctx)
    rows = ok_rows(df)
    if rows.empty or "ident_const_cond" not in rows:
        return {"": empty("identifiability")}
    model = rows["ident_model_cond"].astype(float) if "ident_model_cond" in rows else np.nan
    cond = np.where(np.isfinite(rows["ident_model_p"].astype(float)), model, rows["ident_const_cond"].astype(float))
    cap = 1e17
    rows = rows.assign(cond=np.where(np.isfinite(cond), cond, cap))
    return {
        s: by_category(
            rows[rows["system"] == s],
            ctx,
            "profile",
            "cond",
            "condition number (1e17 = rank-deficient)",
            f"identifiability of each method's model, {s}",
        )
        for s in sorted(rows["system"].unique())
    }
