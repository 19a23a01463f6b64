"""Figures of the leaderboard (:mod:`iocbench.report.leaderboard`): performance profiles (Dolan and
Moré, Math. Programming 91, 2002) and critical-difference diagrams of the mean ranks (Demšar, JMLR 7,
2006), one panel per metric of :data:`iocbench.report.leaderboard.METRICS` (scale-free weight error,
regret, test error, fit time), each titled with the metric it ranks by. Every competitor in its
method's colour and marker; variants of one method (several parameter values under one label) in line
styles of that colour.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import matplotlib.ticker as ticker
import matplotlib.transforms as mtransforms
import numpy as np

from iocbench.report import leaderboard as L
from iocbench.report.figures import PANEL_H, PANEL_W, context, empty, legend_outside, subplots
from iocbench.report.figures.ticklabels import power_of_ten
from iocbench.report.registry import figure

LINESTYLES = ("-", "--", ":", "-.")


def competitor_looks(table: dict, ctx) -> dict[str, dict]:
    """{competitor: plot keywords}: its method's colour and marker, a line style per variant."""
    looks: dict[str, dict] = {}
    variants: dict[str, int] = {}  # method -> how many of its competitors so far
    for name in table["names"]:
        method = table["method"].get(name, name)
        k = variants.get(method, 0)
        variants[method] = k + 1
        st = ctx.style(method)
        looks[name] = {"color": st.color, "marker": st.marker, "linestyle": LINESTYLES[k % len(LINESTYLES)]}
    return looks


def _tau_label(v, _pos=None) -> str:
    """Tick text of a factor: plain up to 1000, then a power of ten."""
    return f"{v:g}" if v < 1e4 else power_of_ten(round(np.log10(v)))


def _tau_grid(ratios: np.ndarray) -> np.ndarray:
    finite = ratios[np.isfinite(ratios)]
    top = max(float(finite.max()) if finite.size else 1.0, 1.0) * 1.5
    top = max(top, 2.0)
    return np.unique(np.concatenate([np.geomspace(1.0, top, 200), np.sort(finite)]))


@figure(
    "performance_profiles",
    "Performance profiles (Dolan and Moré 2002), one panel per metric (scale-free weight error, regret, test "
    "error, fit time): for each method the fraction of problems (grid point and seed) on which its value is "
    "within a factor tau of the best method's; "
    "higher is better, the value at tau = 1 is the share of problems it wins or ties, failed runs never "
    "count, nor do non-converged fits. Errors below the error floor count as equal.",
)
def fig_performance_profiles(df, ctx=None):
    """One panel per metric of L.METRICS: rho(tau) against tau (log axis)."""
    ctx = context(df, ctx)
    tables = {m: L.problem_table(df, m) for m in L.METRICS}
    if not tables[L.RANK_METRIC]["names"]:
        return empty("performance profiles")
    fig, axes = subplots(len(L.METRICS))
    for ax, (metric, title) in zip(axes, L.METRICS.items()):
        table = tables[metric]
        ratios = L.performance_ratios(table)
        if ratios.size == 0 or not np.isfinite(ratios).any():
            ax.text(0.5, 0.5, "no results", ha="center", va="center", transform=ax.transAxes)
            ax.set_title(title)
            continue
        taus = _tau_grid(ratios)
        curve = L.profile_curve(ratios, taus)
        looks = competitor_looks(table, ctx)
        n = len(table["names"])
        for k, name in enumerate(table["names"]):
            look = looks[name]
            # equal curves would hide each other: each is lifted by a point or so (the data stay put)
            lift = mtransforms.offset_copy(ax.transData, fig=fig, y=(k - (n - 1) / 2) * 1.2, units="points")
            ax.step(taus, curve[:, k], where="post", label=name, color=look["color"], linestyle=look["linestyle"],
                    marker=look["marker"], markevery=[0], alpha=0.9, transform=lift)  # fmt: skip
        ax.set_xscale("log")
        ax.set_xlim(1.0, taus[-1])
        ax.xaxis.set_major_formatter(ticker.FuncFormatter(_tau_label))
        ax.xaxis.set_minor_formatter(ticker.NullFormatter())
        ax.set_ylim(-0.03, 1.03)
        ax.set_xlabel("tau: within a factor tau of the best")
        ax.set_ylabel("fraction of problems")
        ax.set_title(title)
    legend_outside(fig, axes)
    return fig


def cd_groups(ranks: dict[str, float], cd: float) -> list[list[str]]:
    """Maximal groups of competitors whose mean ranks all lie within ``cd`` of each other (the bars of a
    critical-difference diagram: no significant difference inside a group); groups of one are left out."""
    names = sorted(ranks, key=lambda n: (ranks[n], n))
    groups: list[list[str]] = []
    for i, a in enumerate(names):
        members = [b for b in names[i:] if ranks[b] - ranks[a] <= cd]
        if len(members) > 1 and not any(set(members) <= set(g) for g in groups):
            groups.append(members)
    return groups


@figure(
    "critical_difference",
    "Mean rank of each method over the grid points every method ran (1 = best; ties shared; failed and "
    "non-converged runs last), one panel per metric (scale-free weight error, regret, test error, fit time), "
    "with the Friedman test and the Nemenyi critical difference CD at alpha = 0.05 (Demšar 2006): methods "
    "joined by a bar do not differ significantly.",
)
def fig_critical_difference(df, ctx=None):
    """Critical-difference diagrams, one per metric of L.METRICS: a rank axis 1..k, each competitor at
    its mean rank, bars over groups closer than CD."""
    ctx = context(df, ctx)
    tables = {m: L.problem_table(df, m) for m in L.METRICS}
    results = {m: L.friedman(t) for m, t in tables.items()}
    if not any(r["ranks"] for r in results.values()):
        return empty("critical-difference diagram")
    k_max = max(len(r["ranks"]) for r in results.values())
    rows = max((k_max + 1) // 2, k_max - (k_max + 1) // 2)
    height = max(0.9 + 0.3 * rows, 0.45 * PANEL_H) + 0.5
    fig, axes = plt.subplots(len(tables), 1, figsize=(2 * PANEL_W, height * len(tables)), squeeze=False)
    for ax, (metric, title) in zip(axes[:, 0], L.METRICS.items()):
        _cd_panel(ax, tables[metric], results[metric], ctx, title)
    return fig


def _cd_panel(ax, table: dict, res: dict, ctx, title: str) -> None:
    """One critical-difference diagram on ``ax`` (``res``: :func:`L.friedman` of ``table``); "no results"
    when no run has a finite value of the metric (every competitor would tie as a failure)."""
    if not res["ranks"] or not np.isfinite(table["value"]).any():
        ax.set_axis_off()
        ax.text(0.5, 0.5, f"{title}: no results", ha="center", va="center", transform=ax.transAxes)
        return
    ranks, k, cd = res["ranks"], res["k"], res["cd"]
    names = sorted(ranks, key=lambda n: (ranks[n], n))
    half = (len(names) + 1) // 2
    rows = max(half, len(names) - half)
    left, right = 0.32, 0.68  # the rank axis spans the middle; names sit left and right of it

    def x(r):
        return left + (r - 1) / max(k - 1, 1) * (right - left)

    ax.set_xlim(0, 1)
    ax.set_ylim(0.9 + rows * 0.6, -1.6)
    ax.set_axis_off()
    ax.plot([x(1), x(k)], [0, 0], color="0.2", lw=1)
    for r in range(1, k + 1):  # integer ticks: ranks 1..k
        ax.plot([x(r), x(r)], [0, -0.15], color="0.2", lw=1)
        ax.text(x(r), -0.25, str(r), ha="center", va="bottom")
    ax.text(x(1) - 0.03, 0, "mean rank\n(1 = best)", ha="right", va="center")
    if np.isfinite(cd) and cd <= k - 1:
        ax.plot([x(k) - (x(1 + cd) - x(1)), x(k)], [-1.05, -1.05], color="0.2", lw=2)
        ax.text(x(k), -1.15, f"CD = {cd:.2f}", ha="right", va="bottom")
    looks = competitor_looks(table, ctx)
    for i, name in enumerate(names):
        on_left = i < half
        y = 0.9 + (i if on_left else len(names) - 1 - i) * 0.6
        end = left - 0.03 if on_left else right + 0.03
        color = looks[name]["color"]
        ax.plot([x(ranks[name]), x(ranks[name]), end], [0, y, y], color=color, lw=1)
        ax.plot([x(ranks[name])], [0], marker=looks[name]["marker"], color=color)
        ax.text(end + (-0.01 if on_left else 0.01), y, f"{name} ({ranks[name]:.2f})", ha="right" if on_left else "left",
                va="center", color="0.1")  # fmt: skip
    if np.isfinite(cd):
        for j, g in enumerate(cd_groups(ranks, cd)):
            yb = 0.25 + 0.12 * j
            ax.plot([x(ranks[g[0]]) - 0.005, x(ranks[g[-1]]) + 0.005], [yb, yb], color="0.1", lw=3)
    if np.isfinite(res["p"]):
        what = f"Friedman chi2 = {res['statistic']:.2f}, p = {res['p']:.2g} over {res['blocks']} grid points"
    else:
        what = res["note"]
    ax.set_title(f"ranked by {title}\n{what}")
