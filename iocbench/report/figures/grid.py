"""Figures of any study, drawn from its own grid: each metric against each grid axis the study varies (one
series per method setting, as the leaderboard names them), and the estimated against the true Theta(t) of
a representative cell of each method setting. A user's study report gets these without naming them.
"""

from __future__ import annotations

import json
import textwrap

import numpy as np

from iocbench import plugins
from iocbench.report.figures import TEST_ERR, context, dodge, empty, legend_outside, log_limits, positive, subplots
from iocbench.report.leaderboard import competitors
from iocbench.report.registry import figure
from iocbench.report.rows import ok_rows

#: grid axes a study may vary, in the order the figures come (``severity``: a scenario's, when the rows carry it)
GRID_AXES = ("noise", "D_train", "profile", "severity", "Ts", "N", "D_val", "D_test", "system")
#: x labels of the grid axes
AXIS_LABELS = {
    "noise": "observation noise std (state/input units)",
    "D_train": "training demonstrations D",
    "D_val": "validation demonstrations",
    "D_test": "test demonstrations",
    "profile": "true weight profile",
    "severity": "scenario severity",
    "Ts": "sampling time Ts [s]",
    "N": "horizon N [steps]",
    "system": "system",
}
#: the metrics drawn against each axis, with their y labels (units)
METRICS = {
    "test_error": TEST_ERR,
    "weight_error_max": "max weight error\n|Theta_hat - Theta| / max |Theta|",
    "fit_wall_s": "fit wall time [s]",
}
#: panel titles of the metrics
TITLES = {"test_error": "held-out test error", "weight_error_max": "max weight error", "fit_wall_s": "fit time"}
LINESTYLES = ("-", "--", ":", "-.")
#: markers of a method's further settings (after its own marker)
MARKERS = ("o", "s", "^", "D", "v", "P", "X")


def setting_looks(rows, ctx) -> dict[str, dict]:
    """{setting name: plot keywords}: its method's colour; the first setting of a method in the method's own
    marker, filled, each further one in another line style and another marker, open (a setting drawn as one
    point still looks unlike its siblings)."""
    looks: dict[str, dict] = {}
    seen: dict[str, int] = {}
    for name, method in sorted(set(zip(rows["setting"], rows["method"]))):
        k = seen.get(method, 0)
        seen[method] = k + 1
        st = ctx.style(method)
        markers = [st.marker] + [m for m in MARKERS if m != st.marker]
        looks[name] = {
            "color": st.color,
            "marker": markers[k % len(markers)],
            "linestyle": LINESTYLES[k % len(LINESTYLES)],
            "markerfacecolor": st.color if k == 0 else "white",
        }
    return looks


def _tick(v) -> str:
    return f"{v:g}" if isinstance(v, (float, np.floating)) else str(v)


def varied_axes(rows) -> list[str]:
    """The grid axes of :data:`GRID_AXES` that take more than one value in ``rows``."""
    return [a for a in GRID_AXES if a in rows and rows[a].astype(str).nunique() > 1]


def axis_figure(rows, ctx, axis: str):
    """One panel per metric (of :data:`METRICS` the rows have): each method setting's median against the
    values of ``axis`` (as evenly spaced categories), dots its cells, series dodged sideways; noise 0 is a
    marker of its own, never joined to the noisy levels."""
    metrics = [m for m in METRICS if m in rows and np.isfinite(rows[m].astype(float)).any()]
    if not metrics:
        return empty(f"against {axis}")
    values = sorted(rows[axis].dropna().unique(), key=lambda v: (isinstance(v, str), v))
    at = {v: i for i, v in enumerate(values)}
    apart = {at[v] for v in values if axis == "noise" and v == 0}
    looks = setting_looks(rows, ctx)
    names = sorted(looks)
    fig, axes = subplots(len(metrics))
    for ax, metric in zip(axes, metrics):
        for k, name in enumerate(names):
            g, look, tr = rows[rows["setting"] == name], looks[name], dodge(ax, k, len(names), 4.0)
            x = g[axis].map(at)
            y = g[metric].astype(float)
            ax.scatter(x, positive(y), s=10, alpha=0.4, color=look["color"], marker=look["marker"], transform=tr,
                       linewidths=0)  # fmt: skip
            med = y.groupby(x).median()
            joined, lone = med[~med.index.isin(apart)], med[med.index.isin(apart)]
            ax.plot(joined.index, positive(joined.values), label=name, transform=tr, **look)
            if not lone.empty:
                ax.plot(lone.index, positive(lone.values), transform=tr, color=look["color"], marker=look["marker"],
                        markerfacecolor=look["markerfacecolor"], linestyle="none",
                        label=name if joined.empty else None)  # fmt: skip
        ax.set_xticks(range(len(values)), [_tick(v) for v in values])
        if len(values) > 3 and max(len(_tick(v)) for v in values) > 6:
            ax.tick_params(axis="x", labelrotation=30)
        ax.set_xlim(-0.5, len(values) - 0.5)
        ax.set_yscale("log")
        log_limits(ax, rows[metric].to_numpy(float), pad=0.4)
        ax.set_xlabel(AXIS_LABELS.get(axis, axis))
        ax.set_ylabel(METRICS[metric])
        ax.set_title(TITLES[metric])
    legend_outside(fig, axes, title="method setting\n(dots: cells, line: median)")
    return fig


@figure(
    "grid_axes",
    "Each metric (held-out test error, max weight error, fit time) against one grid axis of the study, one "
    "series per method setting (medians over the other axes and seeds; dots: cells). What to see: which "
    "axis moves a method's error, and whether a good test error comes with a good weight error.",
)
def fig_grid_axes(df, ctx=None) -> dict:
    """{axis: Figure} for every grid axis the rows vary (:func:`varied_axes`)."""
    ctx = context(df, ctx)
    rows = ok_rows(df)
    if rows.empty:
        return {"": empty("grid axes")}
    rows = rows.assign(setting=competitors(rows).to_numpy())
    axes = varied_axes(rows)
    if not axes:
        return {"": empty("grid axes (the study varies none)")}
    return {axis: axis_figure(rows, ctx, axis) for axis in axes}


def representative(rows) -> dict[str, object]:
    """{setting: the row of its median test error} (the lower middle of an even count)."""
    out = {}
    for name, g in rows.groupby("setting"):
        g = g[np.isfinite(g["test_error"].astype(float))].sort_values("test_error", kind="stable")
        if len(g):
            out[name] = g.iloc[(len(g) - 1) // 2]
    return out


def _spec(ctx, name: str) -> str | None:
    """The loadable spec of a row's system or profile name if the study names it by path (``ctx.specs``:
    the rows carry either the spec as written or the resolved one), else None (a registered name)."""
    specs = getattr(ctx, "specs", None) or {}
    if name in specs:
        return specs[name]
    return name if name in specs.values() else None


def _system(ctx, name: str):
    """The system object of a row's system name: a plugin the study names by path, else a registered one."""
    spec = _spec(ctx, name)
    return (plugins.resolve("system", spec) if spec else plugins.by_name("system", name))()


def _profile(ctx, name: str):
    spec = _spec(ctx, name)
    return plugins.resolve("profile", spec) if spec else plugins.by_name("profile", name)


def short(name) -> str:
    """A path plugin's name as ``file.py:Name`` (a registered name unchanged)."""
    text = str(name)
    where, sep, attr = text.rpartition(":")
    return f"{where.replace(chr(92), '/').rsplit('/', 1)[-1]}:{attr}" if sep and where.endswith(".py") else text


def theta_panel(ax, row, ctx, look) -> None:
    """The true weights (thick, faint) and the estimate of ``row`` (its stored Theta_hat at its training
    instants) of every weight that varies in time or is wrong, the varying one in the method's colour."""
    from iocbench.profile import as_callable

    est = json.loads(row["estimate"])
    t, theta = np.asarray(est["t"], float), np.asarray(est["theta"], float)
    sysobj = _system(ctx, row["system"])
    tt = np.linspace(float(t.min()), float(t.max()), 300) if t.size else t
    truth = sysobj.true_theta(as_callable(_profile(ctx, row["profile"])), tt)
    names = list(est.get("weight_names") or sysobj.weight_names)
    varying = sysobj.varying if sysobj.varying in names else None
    for j, w in enumerate(names):
        main = w == varying or (varying is None and j == 0)
        color = look["color"] if main else f"C{7 + j % 3}"
        ax.plot(tt, truth[:, j], "-", color=color, lw=3.5, alpha=0.3)
        ax.plot(t, theta[:, j], "--" if main else ":", color=color, lw=1.5)
    ax.set_xlabel("time t [s]")


@figure(
    "theta_cells",
    "Estimated (dashed) against true (thick, faint) weights Theta(t) in one representative cell of each "
    "method setting: the cell of its median test error; the time-varying weight in the method's colour, "
    "the constant ones dotted in grey tones. What to see: whether the estimate follows the truth's shape, "
    "not only its mean.",
)
def fig_theta_cells(df, ctx=None):
    ctx = context(df, ctx)
    rows = ok_rows(df)
    if rows.empty or "estimate" not in rows:
        return empty("Theta(t)")
    rows = rows[rows["estimate"].map(lambda e: isinstance(e, str) and e.startswith("{"))]
    if rows.empty:
        return empty("Theta(t): no stored estimates")
    rows = rows.assign(setting=competitors(rows).to_numpy())
    picks = representative(rows)
    if not picks:
        return empty("Theta(t)")
    looks = setting_looks(rows, ctx)
    fig, axes = subplots(len(picks), legend=False, sharey=True)
    for ax, (name, row) in zip(axes, picks.items()):
        try:
            theta_panel(ax, row, ctx, looks[name])
        except (plugins.PluginError, KeyError, ValueError) as exc:  # a system or profile no longer known
            ax.text(0.5, 0.5, textwrap.fill(f"no truth: {exc}", 40), ha="center", va="center",
                    transform=ax.transAxes)  # fmt: skip
        where = f"{short(row['system'])}, {short(row['profile'])}, seed {row['seed']}"
        ax.set_title(textwrap.fill(f"{name}: {where}", 44))
    axes[0].set_ylabel("weight Theta(t)")
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color="0.3", lw=3.5, alpha=0.3), Line2D([], [], color="0.3", ls="--", lw=1.5),
               Line2D([], [], color="0.5", ls=":", lw=1.5)]  # fmt: skip
    fig.legend(handles, ["true", "estimate, time-varying weight", "estimate, constant weights"],
               loc="outside lower center", ncols=3)  # fmt: skip
    return fig
