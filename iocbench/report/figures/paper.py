"""The paper's figures, drawn from the rows of the study that reproduces each (all methods of the
study, each in its own style). Figure numbers are those printed in the paper."""

from __future__ import annotations

import json

import matplotlib.pyplot as plt
import numpy as np

from iocbench import plugins
from iocbench.profile import as_callable
from iocbench.report.figures import (
    ERR,
    TEST_ERR,
    context,
    dodge,
    empty,
    legend_outside,
    log_limits,
    pad_xlim,
    positive,
    subplots,
    weight_unit,
    where,
)
from iocbench.report.registry import figure
from iocbench.report.rows import ok_rows
from iocbench.report.style import ordered


def _order(profile: str) -> float:
    """The ``order`` of a profile (the nonlin family: k of 3 + 1.5 sin(k t)), else its trailing digits."""
    try:
        order = getattr(plugins.by_name("profile", profile), "order", None)
    except ValueError:
        order = None
    if order is None:
        digits = "".join(ch for ch in str(profile)[::-1] if ch.isdigit())[::-1]
        order = float(digits) if digits else float("nan")
    return float(order)


@figure(
    "sliding_window",
    "Validation error as the nonlinearity of the profile grows (the paper's Fig. 1, "
    "'the effect of increasing nonlinearity'); dots are seeds, lines medians. What to see: a method whose "
    "line rises with k loses accuracy as Theta(t) bends faster; the paper expects the sliding window to rise.",
)
def fig_sliding_window(df, ctx=None) -> plt.Figure:
    """Validation error of every method against the order k of the profile 3 + 1.5 sin(k t)."""
    ctx = context(df, ctx)
    df = ok_rows(df)
    if df.empty:
        return empty("sliding window")
    fig, (ax,) = subplots(1)
    df = df.assign(order=df["profile"].map(_order))
    methods = ordered(ctx.styles, df["method"])
    for k, method in enumerate(methods):
        g, st, tr = df[df["method"] == method], ctx.style(method), dodge(ax, k, len(methods))
        ax.scatter(g["order"], positive(g["val_error"]), s=14, alpha=0.45, color=st.color, marker=st.marker,
                   transform=tr, linewidths=0)  # fmt: skip
        med = g.groupby("order")["val_error"].median()
        ax.plot(med.index, positive(med.values), "-", color=st.color, marker=st.marker, label=st.label,
                transform=tr, markerfacecolor="white")  # fmt: skip
    ax.set_yscale("log")
    log_limits(ax, df["val_error"])
    ax.set_xticks(sorted(df["order"].dropna().unique()))
    pad_xlim(ax, df["order"])
    ax.set_xlabel("order k of the profile 3 + 1.5 sin(k t) [rad/s]")
    ax.set_ylabel(ERR)
    ax.set_title(f"Nonlinearity of Theta(t) ({where(df.drop(columns='profile'))})")
    legend_outside(fig, [ax], title="method (dots: seeds,\nline: median)")
    return fig


def _compare(df, ctx, metric) -> plt.Figure:
    ctx = context(df, ctx)
    df = ok_rows(df)
    if df.empty:
        return empty("comparison")
    systems = sorted(df["system"].unique())
    fig, axes = subplots(len(systems), sharey=True)
    methods = ordered(ctx.styles, df["method"])
    for ax, system in zip(axes, systems):
        g = df[df["system"] == system]
        profiles = sorted(g["profile"].unique())
        width = 0.8 / max(len(methods), 1)
        for k, method in enumerate(methods):
            st = ctx.style(method)
            for i, profile in enumerate(profiles):
                vals = g[(g["profile"] == profile) & (g["method"] == method)][metric]
                if vals.empty:
                    continue
                x = i + (k - (len(methods) - 1) / 2) * width
                ax.scatter(np.full(len(vals), x), positive(vals), s=14, alpha=0.6, color=st.color, marker=st.marker,
                           linewidths=0)  # fmt: skip
                ax.plot(
                    [x - width / 2.5, x + width / 2.5],
                    positive([vals.median()] * 2),
                    "-",
                    color=st.color,
                    lw=2.5,
                    label=st.label if i == 0 else None,
                )
        ax.set_xticks(range(len(profiles)), profiles)
        ax.set_xlim(-0.5, len(profiles) - 0.5)
        ax.set_yscale("log")
        ax.set_xlabel("true profile of the time-varying weight")
        ax.set_title(system)
        ax.grid(False, axis="x")
        for i in range(1, len(profiles)):
            ax.axvline(i - 0.5, color="0.85", lw=0.8)
    log_limits(axes[0], df[metric])
    axes[0].set_ylabel(TEST_ERR if metric == "test_error" else ERR)
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color=ctx.style(m).color, marker=ctx.style(m).marker, lw=2.5) for m in methods]
    fig.legend(handles, [ctx.style(m).label for m in methods], loc="outside right upper",
               title="method (dots: seeds,\nbar: median)")  # fmt: skip
    return fig


@figure(
    "compare",
    "Held-out error of every method for each system and profile (the paper's Fig. 3, "
    "'Comparison between the validation errors'; log scale; dots are seeds, bars medians). What to see: "
    "how many decades separate TTD-IOC's bar from spIOC's on each profile.",
)
def fig_compare(df, ctx=None, metric="test_error") -> plt.Figure:
    """Per system and profile, every method's error (``metric``: test_error or val_error)."""
    return _compare(df, ctx, metric)


@figure(
    "compare_val",
    "The same on the validation demonstrations (which model selection, such as "
    "TTD-IOC's beta line search, uses, as in the paper).",
)
def fig_compare_val(df, ctx=None) -> plt.Figure:
    return _compare(df, ctx, "val_error")


def fig_param_effect(df, ctx, param: str, what: str) -> plt.Figure:
    """Error against a method parameter for the methods that vary it; other methods as median lines."""
    ctx = context(df, ctx)
    df = ok_rows(df)
    col = f"param_{param}"
    if df.empty or col not in df:
        return empty(f"varying {param}")
    fig, (ax,) = subplots(1)
    ax.set_yscale("log")
    varied = [m for m in ordered(ctx.styles, df["method"]) if df[df["method"] == m][col].nunique() > 1]
    for k, method in enumerate(varied):
        g, st, tr = df[df["method"] == method], ctx.style(method), dodge(ax, k, len(varied))
        x = g[col].astype(float)
        ax.scatter(x, positive(g["test_error"]), s=14, alpha=0.45, color=st.color, marker=st.marker, transform=tr,
                   linewidths=0)  # fmt: skip
        med = g.assign(x=x).groupby("x")["test_error"].median()
        ax.plot(med.index, positive(med.values), "-", marker=st.marker, color=st.color, label=st.label,
                transform=tr)  # fmt: skip
        ax.set_xticks(sorted(x.unique()))
    pad_xlim(ax, df[col].astype(float))
    refs = []
    for method in ordered(ctx.styles, set(df["method"]) - set(varied)):
        st = ctx.style(method)
        refs.append(positive(df[df["method"] == method]["test_error"].median()))
        ax.axhline(refs[-1], color=st.color, ls="--", label=f"{st.label} (no {param})")
    log_limits(ax, np.r_[df["test_error"].to_numpy(float), refs], pad=1.0)  # reference lines inside, not on the edge
    ax.set_xlabel(what)
    ax.set_ylabel(TEST_ERR)
    ax.set_title(f"Effect of {param} ({where(df)})")
    legend_outside(fig, [ax], title="median of each method\n(dashed: no such parameter)")
    return fig


@figure(
    "effect_E",
    "Effect of the number of frequencies E of the trigonometric model (the paper's Fig. 4, "
    "'The effect of varying E'); methods without E as dashed median lines. What to see: the error falls "
    "until E covers the truth's frequencies and stays flat beyond.",
)
def fig_E(df, ctx=None) -> plt.Figure:
    return fig_param_effect(df, ctx, "E", "number of frequencies E")


def fig_transfer(df, axis: str, ctx=None) -> plt.Figure:
    """Estimates trained at one (Ts, N) scored on new demonstrations at other Ts (or N)."""
    ctx = context(df, ctx)
    col = {"Ts": "eval_Ts", "N": "eval_N"}[axis]
    other = {"Ts": "eval_N", "N": "eval_Ts"}[axis]
    df = ok_rows(df, evaluated_on="eval")
    if not df.empty:
        df = df[df[other] == df[other.replace("eval_", "")]]  # vary only this axis
    if df.empty:
        return empty(f"varying {axis}")
    profiles = sorted(df["profile"].unique())
    fig, axes = subplots(len(profiles), sharey=True)
    train = float(df["Ts" if axis == "Ts" else "N"].iloc[0])
    for ax, profile in zip(axes, profiles):
        g = df[df["profile"] == profile]
        methods = ordered(ctx.styles, g["method"])
        for k, method in enumerate(methods):
            gm, st, tr = g[g["method"] == method], ctx.style(method), dodge(ax, k, len(methods))
            med = gm.groupby(col)["eval_error"].median()
            ax.scatter(gm[col], positive(gm["eval_error"]), s=14, alpha=0.4, color=st.color, marker=st.marker,
                       transform=tr, linewidths=0)  # fmt: skip
            ax.plot(med.index, positive(med.values), marker=st.marker, color=st.color, label=st.label, transform=tr)
        ax.axvline(train, color="0.5", ls=":", lw=1)
        ax.set_xticks(sorted(g[col].unique()))
        pad_xlim(ax, np.r_[g[col].to_numpy(float), train])
        ax.set_xlabel("sampling time Ts [s]" if axis == "Ts" else "horizon N [steps]")
        ax.set_title(where(g))
    axes[0].set_yscale("log")
    log_limits(axes[0], df["eval_error"])
    axes[0].set_ylabel("error e_v on new demonstrations\n(RMS state/input deviation)")
    unit = " s" if axis == "Ts" else ""
    legend_outside(fig, axes, title=f"method\n(dotted line: trained\nat {axis} = {train:g}{unit})")
    return fig


@figure(
    "transfer_Ts",
    "Estimates trained at one sampling time evaluated on new demonstrations at other "
    "Ts (the paper's Fig. 5, 'varying in Ts'); the dotted line marks the training Ts. What to see: whether "
    "a method's error stays low away from the dotted line.",
)
def fig_transfer_Ts(df, ctx=None) -> plt.Figure:
    return fig_transfer(df, "Ts", ctx)


@figure("transfer_N", "The same for other horizons N (the paper's Fig. 6, 'varying in N').")
def fig_transfer_N(df, ctx=None) -> plt.Figure:
    return fig_transfer(df, "N", ctx)


def fig_theta(df, system: str, ctx=None) -> plt.Figure:
    """Estimated vs true time-varying weight, per profile and method (first seed): the estimate's stored
    Theta_hat at its training instants against the true Theta(t)."""
    ctx = context(df, ctx)
    df = ok_rows(df)
    df = df[df["system"] == system] if not df.empty else df
    if df.empty:
        return empty(f"Theta(t) on {system}")
    sysobj = plugins.by_name("system", system)()
    profiles = sorted(df["profile"].unique())
    fig, axes = subplots(len(profiles), sharey=True)
    j = sysobj.weight_names.index(sysobj.varying)
    for ax, profile in zip(axes, profiles):
        g = df[df["profile"] == profile].sort_values("seed")
        Ts, N = float(g["Ts"].iloc[0]), int(g["N"].iloc[0])
        t = np.linspace(0, Ts * (N - 1), 300)
        truth = sysobj.true_theta(as_callable(plugins.by_name("profile", profile)), t)[:, j]
        ax.plot(t, truth, "-", color="0.2", lw=3, alpha=0.35, label="true", zorder=1)
        styles = ("--", "-.", ":", (0, (5, 1, 1, 1)))
        for k, method in enumerate(ordered(ctx.styles, g["method"])):
            st = ctx.style(method)
            est = json.loads(g[g["method"] == method]["estimate"].iloc[0])
            ax.plot(est["t"], np.asarray(est["theta"])[:, j], ls=styles[k % len(styles)], color=st.color,
                    label=st.label, zorder=2 + k)  # fmt: skip
        ax.set_xlabel("time t [s]")
        ax.set_title(f"{system}, {profile}")
    unit = weight_unit(sysobj, sysobj.varying)
    axes[0].set_ylabel(f"weight on {sysobj.varying}² [{unit}]")
    legend_outside(fig, axes, title="Theta(t) (first seed)")
    return fig


@figure(
    "theta",
    "Estimated vs true time-varying weight per system (seed 0; per-step and windowed "
    "estimates extended as each method states); the thick faint line is the truth. What to see: whether "
    "an estimate follows the truth's shape, not only its mean.",
)
def fig_theta_all(df, ctx=None) -> dict:
    rows = ok_rows(df)
    return {s: fig_theta(df, s, ctx) for s in sorted(rows["system"].unique())} if not rows.empty else {}
