"""Tables of the report as data: number and parameter formatting, the table model the templates render
(labels, 3 significant digits, key=value parameters, no empty columns, long tables collapsed), the
per-study summary with medians and their distribution-free intervals, and the status, cost,
registry and provenance tables. Pure functions over DataFrames (no HTML)."""

from __future__ import annotations

import datetime as _dt
import json
import math
import platform

import numpy as np
import pandas as pd

from iocbench import plugins
from iocbench.report.registry import Context
from iocbench.report.rows import ok_rows

#: tables with more rows than this are collapsed by default
COLLAPSE_ROWS = 12


#: readable column names of the result tables
COLUMN_NAMES = {
    "method": "method",
    "system": "system",
    "profile": "profile",
    "param_E": "E",
    "param_solver": "solver",
    "eval_Ts": "evaluated at Ts [s]",
    "eval_N": "evaluated at N",
    "D_train": "training demos",
    "noise": "noise std",
    "N": "N [steps]",
    "Ts": "Ts [s]",
    "median val_error": "validation error (median)",
    "median test_error": "test error (median)",
    "median eval_error": "error at the new Ts / N (median)",
    "median weight_error_max": "max weight error (median)",
    "median fit_wall_s": "fit time [s] (median)",
    "median eval_weight_error_max": "max weight error at the new Ts / N (median)",
    "median weight_error_varying": "weight error of the time-varying weight (median)",
    "median test_error_observed": "test error against the noisy demos (median)",
    "median noise_floor": "noise floor of the test error (median)",
    "median ident_model_rank": "rank of the model's KKT system (median)",
    "median ident_model_p": "model parameters p (median)",
    "median ident_const_cond": "condition number, constant weights (median)",
    "median sel_value": "selected value (median)",
    "sel_value": "selected value",
    "sel_at_edge": "selection at the grid's edge",
    "param_beta_scale": "beta scale",
    "param_omega_i": "first frequency omega_i [rad/s]",
    "seeds": "seeds",
}


INTERVAL = "test_error interval (low, high, coverage)"


# ---- small formatting helpers ------------------------------------------------------------------
def fmt_number(x) -> str:
    """3 significant digits; integers as integers; NaN/None as an en dash."""
    if x is None or (isinstance(x, float) and math.isnan(x)) or x is pd.NA:
        return "–"
    if isinstance(x, (bool, np.bool_)):
        return "yes" if x else "no"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    if isinstance(x, (float, np.floating)):
        if float(x).is_integer() and abs(float(x)) < 1e6:
            return str(int(x))
        return f"{float(x):.3g}"
    return str(x)


def key_values(params) -> str:
    """A parameter dict (or its JSON) as ``key=value, key=value``."""
    if isinstance(params, str):
        try:
            params = json.loads(params)
        except json.JSONDecodeError:
            return params
    if not isinstance(params, dict) or not params:
        return "–" if not params else str(params)
    return ", ".join(f"{k}={fmt_number(v) if isinstance(v, (int, float)) else v}" for k, v in params.items())


def _is_empty(series: pd.Series) -> bool:
    return series.map(lambda v: v is None or (isinstance(v, float) and math.isnan(v)) or str(v) in ("", "nan")).all()


def table_model(
    df: pd.DataFrame | None,
    caption: str = "",
    styles: dict | None = None,
    heading: str = "",
    note: str = "",
    table_id: str = "",
    collapse: int = COLLAPSE_ROWS,
    csv_name: str = "",
) -> dict:
    """What the ``data_table`` template macro draws: readable columns, formatted cells, no empty columns,
    method ids shown as their labels, collapsed when longer than ``collapse`` rows, and the table as a
    CSV download (a data URI of the unformatted values under the readable column names; ``csv_name``
    its file name, default from the caption)."""
    df = pd.DataFrame() if df is None else df
    df = df[[c for c in df.columns if not _is_empty(df[c])]] if not df.empty else df
    if styles and "method" in df:
        df = df.assign(method=df["method"].map(lambda m: styles[m].label if m in styles else m))
    for col in ("system", "profile"):  # a path plugin by its file and name, not its absolute path
        if col in df:
            df = df.assign(**{col: df[col].map(lambda v: _origin(v) if isinstance(v, str) and ".py:" in v else v)})
    rows = []
    for rec in df.itertuples(index=False):
        cells = []
        for v in rec:
            num = isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))
            cells.append({"text": fmt_number(v), "num": num})
        rows.append(cells)
    columns = [COLUMN_NAMES.get(c, c) for c in df.columns]
    return {
        "columns": columns,
        "csv": csv_uri(df.set_axis(columns, axis=1)) if rows else "",
        "csv_name": csv_name or _file_name(caption or heading or table_id or "table") + ".csv",
        "rows": rows,
        "caption": caption,
        "collapsed": len(rows) > collapse,
        "heading": heading,
        "note": note,
        "id": table_id,
    }


def csv_uri(df: pd.DataFrame) -> str:
    """``df`` as a ``data:text/csv`` URI (UTF-8, base64), for a download link that needs no script."""
    import base64

    return "data:text/csv;charset=utf-8;base64," + base64.b64encode(df.to_csv(index=False).encode()).decode()


def _file_name(text: str) -> str:
    import re

    return re.sub(r"[^A-Za-z0-9]+", "-", text.split(",")[0].split("(")[0]).strip("-").lower()[:60] or "table"


# ---- tables computed from the rows --------------------------------------------------------------
def median_ci(values, level: float = 0.9) -> tuple[float, float, float]:
    """Distribution-free interval for the median from order statistics: (low, high, coverage).

    [x_(k), x_(n-k+1)] with the largest k whose binomial coverage 1 - 2 P(Bin(n, 1/2) < k) is at
    least ``level``; with too few values for that, the widest interval (min, max) and its coverage.
    """
    from scipy.stats import binom

    x = np.sort(np.asarray(values, dtype=float))
    n = x.size
    if n == 0:
        return float("nan"), float("nan"), float("nan")
    k = 1
    while k + 1 <= (n + 1) // 2 and 1 - 2 * binom.cdf(k, n, 0.5) >= level:
        k += 1
    return float(x[k - 1]), float(x[n - k]), float(1 - 2 * binom.cdf(k - 1, n, 0.5))


DEFAULT_METRICS = ("val_error", "test_error", "weight_error_max", "weight_error_scale_free", "regret", "fit_wall_s")


def _labels(values) -> str:
    """Counts of the non-empty labels of a text column, e.g. ``high x3, low x1`` ("" when none)."""
    counts = pd.Series([v for v in values if isinstance(v, str) and v]).value_counts()
    return ", ".join(f"{k} x{n}" for k, n in counts.items())


def summary_table(df: pd.DataFrame, by: list[str], metrics=None) -> pd.DataFrame:
    """Median and seed count of the metrics per group (ok rows of the training point only), with a
    distribution-free interval for the median test error (:func:`median_ci`) when a group has more
    than one seed (the interval column is left out when no group has).

    ``metrics``: the columns to show (a study's ``[report] metrics``; default :data:`DEFAULT_METRICS`);
    numeric ones as medians, text ones (e.g. ``sel_at_edge``) as counts of their labels; columns the
    rows lack are left out. Grouped by ``method``, a method run in several settings (parameters the rows
    vary under one label and ``by`` does not list) gives one row per setting, named as the leaderboard
    names it (:func:`iocbench.report.leaderboard.competitors`)."""
    evaluated = "eval" if {"eval_Ts", "eval_N"} & set(by) else "test"
    ok = ok_rows(df, evaluated)
    if ok.empty:
        return pd.DataFrame()
    if metrics is None:
        metrics = DEFAULT_METRICS
        if evaluated == "eval":
            metrics = ("eval_error",) + tuple(m for m in metrics if m != "val_error" and m != "test_error")
    metrics = [m for m in metrics if m in ok.columns]
    if "method" in by:  # one row per method setting, named as the leaderboard names it
        from iocbench.report.leaderboard import competitors

        shown = ok.drop(columns=[c for c in by if c.startswith("param_")])
        ok = ok.assign(method=competitors(shown).to_numpy())
    numeric = {m: pd.to_numeric(ok[m], errors="coerce") for m in metrics}
    g = ok.assign(**{m: v for m, v in numeric.items() if v.notna().any()}).groupby(by)
    out = pd.DataFrame(index=g.size().index)
    for m in metrics:
        if numeric[m].notna().any():
            out[f"median {m}"] = g[m].median()
        else:
            out[m] = g[m].agg(_labels)
    out["seeds"] = g.size()
    if "test_error" in metrics and (out["seeds"] > 1).any():
        ci = g["test_error"].apply(lambda v: median_ci(v.dropna()))
        out[INTERVAL] = [
            f"{lo:.3g} to {hi:.3g} ({cov:.0%})" if n > 1 else "–" for (lo, hi, cov), n in zip(ci, out["seeds"])
        ]
    return out.reset_index()


def status_table(frames: dict) -> pd.DataFrame:
    rows = []
    for role, df in frames.items():
        if df is None or df.empty:
            continue
        first = df[df["row"] == 0]
        for status, n in first["status"].value_counts().items():
            reasons = "; ".join(sorted(set(first[first["status"] == status]["reason"].astype(str)) - {"", "nan"}))
            rows.append({"study": role, "status": status, "cells": int(n), "reasons": reasons[:300]})
    return pd.DataFrame(rows)


def cost_parameter_table(df: pd.DataFrame, profile: str = "theta_m1", styles: dict | None = None) -> pd.DataFrame:
    """Paper Table 'Cost parameters' next to the recovered weights (mean of Theta_hat over the training
    instants, median over seeds) per method, for ``profile``."""
    ok = ok_rows(df)
    ok = ok[ok["profile"] == profile] if not ok.empty else ok
    from iocbench.report.figures import weight_unit

    styles = styles or Context({"_": df}).styles
    rows = []
    for system in sorted(ok["system"].unique()):
        sysobj = plugins.by_name("system", system)()
        g = ok[ok["system"] == system]
        est = {
            m: np.median([np.mean(json.loads(e)["theta"], axis=0) for e in gm["estimate"]], axis=0)
            for m, gm in g.groupby("method")
        }
        for j, w in enumerate(sysobj.weight_names):
            row = {
                "system": system,
                "weight": f"{w} [{weight_unit(sysobj, w)}]",
                "paper": f"{profile}(t)" if w == sysobj.varying else sysobj.weights[w],
            }
            row.update({f"{styles[m].label} (mean over t)": v[j] for m, v in est.items()})
            rows.append(row)
    return pd.DataFrame(rows)


def registry_tables(extra_methods=(), extra_systems=()) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The Methods and Systems tables: every registered plugin, and the classes a study names by path
    (``extra_methods`` / ``extra_systems``: (name as the study writes it, class)), each once, with its
    parameters (defaults) and, for a path plugin, where it comes from."""
    methods = {name: (cls, "registered") for name, cls in plugins.methods().items()}
    for spec, cls in extra_methods:
        methods.setdefault(getattr(cls, "name", None) or spec, (cls, spec))
    meths = [
        {
            "method": getattr(cls, "label", None) or name,
            "id": name,
            "from": _origin(origin),
            "model beyond the training instants": cls.extension,
            "parameters (defaults)": key_values(dict(cls.parameters)),
            "summary": (cls.__doc__ or "").strip().splitlines()[0] if cls.__doc__ else "",
        }
        for name, (cls, origin) in sorted(methods.items())
    ]
    systems = {name: (cls, "registered") for name, cls in plugins.systems().items()}
    for spec, cls in extra_systems:
        systems.setdefault(getattr(cls, "name", None) or spec, (cls, spec))
    syss = []
    for name, (cls, origin) in sorted(systems.items()):
        s = cls()
        syss.append(
            {
                "system": name,
                "from": _origin(origin),
                "states": ", ".join(f"{a} [{u}]" for a, u in zip(s.state_names, s.state_units)),
                "inputs": ", ".join(f"{a} [{u}]" for a, u in zip(s.input_names, s.input_units)),
                "parameters": key_values(s.params),
                "true weights": key_values(s.weights),
                "time-varying": s.varying,
                "x0 range": f"{list(s.x0_low)} .. {list(s.x0_high)}",
            }
        )
    return pd.DataFrame(meths), pd.DataFrame(syss)


def _origin(origin: str) -> str:
    """``registered``, or a path plugin's file name and class (``my_method.py:MyMethod``)."""
    if origin == "registered":
        return origin
    where, _, attr = origin.rpartition(":")
    return f"{where.replace(chr(92), '/').rsplit('/', 1)[-1]}:{attr}" if where else origin


def study_plugins(studies) -> tuple[list, list]:
    """([(spec, method class)], [(spec, system class)]) of the plugins ``studies`` name by path (their code
    was imported when the studies were loaded)."""
    methods, systems = [], []
    for study in studies:
        for m in getattr(study, "methods", []):
            if ":" in m.resolved:
                methods.append((m.resolved, m.cls))
        for spec in getattr(study, "resolved", {}).values():
            if ":" in spec:
                try:
                    cls = plugins.resolve("system", spec)
                except (plugins.PluginError, TypeError):
                    continue  # a profile, not a system
                systems.append((spec, cls))
    return methods, systems


#: provenance columns that differ per worker process (kept in the results, not listed in the report)
PER_PROCESS = {"prov_pid"}


def provenance_table(frames: dict, extra: dict | None = None) -> pd.DataFrame:
    rows: dict[str, set[str]] = {}
    for df in frames.values():
        if df is not None and not df.empty:
            for c in [c for c in df.columns if c.startswith("prov_") and c not in PER_PROCESS]:
                rows.setdefault(c[5:], set()).update(map(str, df[c].dropna().unique()))
    out = [{"item": k, "value": ", ".join(sorted(v))} for k, v in sorted(rows.items())]
    out.append({"item": "report generated", "value": now_utc()})
    out.append(
        {"item": "report machine", "value": f"{platform.node()} {platform.machine()} {platform.python_version()}"}
    )
    for k, v in (extra or {}).items():
        out.append({"item": k, "value": str(v)})
    return pd.DataFrame(out)


def now_utc() -> str:
    return _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
