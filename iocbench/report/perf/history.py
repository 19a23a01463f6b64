"""The key benchmarks (the data table :data:`KEY_BENCHMARKS`) over commits and the regression check
between two commits."""

from __future__ import annotations

import fnmatch
import re
from typing import Any

import numpy as np
import pandas as pd

from iocbench.report.perf.results import git_positions

KEY_BENCHMARKS = (
    {"label": "TTD-IOC fit, varpro", "benchmark": "bench_ttd.TTDSolvers.time_fit", "params": {"solver": "varpro"}},
    {
        "label": "TTD-IOC fit, paper-verbatim Ipopt",
        "benchmark": "bench_ttd.TTDSolvers.time_fit",
        "params": {"solver": "ipopt-multipliers"},
    },
    {
        "label": "KKT build (sys1, N=120, D=20)",
        "benchmark": "bench_kkt.KKTAssembly.time_build_kkt",
        "params": {"system": "sys1", "N": 120, "D": 20},
    },
    {
        "label": "forward solve, default (sys2, N=50, fixed end)",
        "benchmark": "bench_forward.ForwardSolveNonlinear.time_solve",
        "params": {"system": "sys2", "solver": "auto", "terminal": "fixed"},
    },
    {
        "label": "forward solve, default (quadrotor, N=50, free end)",
        "benchmark": "bench_forward.ForwardSolveNonlinear.time_solve",
        "params": {"system": "quadrotor", "solver": "auto", "terminal": "free"},
    },
    {
        "label": "validation solve, default from the demo (quadrotor, N=50)",
        "benchmark": "bench_forward.ValidationSolve.time_solve",
        "params": {"system": "quadrotor", "solver": "auto", "start": "demo"},
    },
    {
        "label": "bilevel fit, noisy constant weights (sys2, N=30, D=5)",
        "benchmark": "bench_bilevel_defaults.BilevelNoisyConstant.time_fit",
        "params": {"system": "sys2"},
    },
    {
        "label": "bilevel fit, noisy constant weights (quadrotor, N=25, D=5)",
        "benchmark": "bench_bilevel_defaults.BilevelNoisyConstant.time_fit",
        "params": {"system": "quadrotor"},
    },
)
"""The timings of the core whose history the report draws and ``nox -s bench-compare`` checks, as data.

Each entry: ``label``, ``benchmark`` (an asv name or fnmatch pattern of time_* benchmarks) and
``params`` (values the row must have; when given, all of the benchmark's parameters in declared
order, so :func:`key_bench_regex` can select exactly that case). Entries sharing a label are
alternatives, the first with results wins; labels without results are left out. Every method's fit
(:data:`METHOD_FIT`) is added by :func:`key_table` from the results themselves, so a new method file
is tracked without an edit here."""

#: the generic per-method fit benchmark (benchmarks/bench_fit.py) and the case tracked for each method
METHOD_FIT: dict[str, Any] = {
    "benchmark": "bench_fit.FitMethods.time_fit",
    "case": {"system": "sys1", "N": 60, "D": 10},
}


def key_table(df: pd.DataFrame, table=KEY_BENCHMARKS) -> tuple[dict, ...]:
    """``table`` plus one entry per method found in ``df``'s rows of the generic fit benchmark."""
    if df.empty or "benchmark" not in df:
        return tuple(table)
    rows = df[df["benchmark"] == METHOD_FIT["benchmark"]]
    names = sorted({str(p["method"]) for p in rows["params"] if isinstance(p, dict) and "method" in p})
    case = METHOD_FIT["case"]
    where = f"{case['system']}, N={case['N']}, D={case['D']}"
    extra = [
        {"label": f"{name} fit ({where})", "benchmark": METHOD_FIT["benchmark"], "params": {"method": name, **case}}
        for name in names
    ]
    return tuple(table) + tuple(e for e in extra if e["label"] not in {t["label"] for t in table})


def param_text(params: dict) -> str:
    return ", ".join(f"{k}={v}" for k, v in params.items())


def key_rows(df: pd.DataFrame, table=None) -> pd.DataFrame:
    """Rows of ``df`` belonging to the key benchmarks, with a ``label`` column.

    Per label the first entry with at least one successful time_* row is used, and within it one
    benchmark case (benchmark, params): the one with the most successful rows (then by name), so the
    history of a label follows a single case."""
    parts, done = [], set()
    if df.empty:
        return df.assign(label=pd.Series(dtype=object))
    table = key_table(df) if table is None else table
    timed = df[df["type"] == "time"]
    for entry in table:
        if entry["label"] in done:
            continue
        want = entry.get("params", {})
        mask = timed["benchmark"].map(lambda n, pat=entry["benchmark"]: fnmatch.fnmatchcase(n, pat))
        mask &= timed["params"].map(lambda p, w=want: all(p.get(k) == v for k, v in w.items()))
        rows = timed[mask]
        if not (rows["status"] == "ok").any():
            continue
        case = rows["benchmark"] + " | " + rows["params"].map(param_text)
        ok = case[rows["status"] == "ok"].value_counts()
        best = sorted(ok.index, key=lambda c: (-ok[c], c))[0]
        parts.append(rows[case == best].assign(label=entry["label"]))
        done.add(entry["label"])
    if not parts:
        return df.iloc[0:0].assign(label=pd.Series(dtype=object))
    return pd.concat(parts, ignore_index=True)


def history(df: pd.DataFrame, table=None, positions: dict | None = None) -> pd.DataFrame:
    """The key benchmarks over every commit in the results, oldest commit first.

    One row per (label, machine, commit): the result whose benchmark started last (any asv
    environment). Commits are ordered by commit date, then by ``positions`` ({hash: rank}, default
    :func:`git_positions` of the current directory; asv stores dates to the second), then by hash;
    ``order`` is the commit's rank in that order. Columns: label, benchmark, params, machine, env,
    commit, order, date, value (seconds, NaN unless ok), status, q25, q75."""
    rows = key_rows(df, table)
    cols = ["label", "benchmark", "params", "machine", "env", "commit", "order", "date", "value", "status"]
    cols += ["q25", "q75"]
    if rows.empty:
        return pd.DataFrame(columns=cols)
    positions = git_positions() if positions is None else positions
    rows = rows.sort_values("started_at").groupby(["label", "machine", "commit"], as_index=False).tail(1)
    rows = rows.assign(_pos=rows["commit"].map(lambda c: positions.get(c, -1)))
    commits = rows.sort_values(["date", "_pos", "commit"])["commit"].drop_duplicates().tolist()
    rows = rows.assign(order=rows["commit"].map({c: i for i, c in enumerate(commits)}))
    return rows.sort_values(["order", "label"])[cols].reset_index(drop=True)


def _matches(commit, name: str) -> bool:
    return isinstance(commit, str) and commit.startswith(name)


def compare_commits(
    df: pd.DataFrame, base: str, head: str, factor: float = 1.5, since=None, types=("time",)
) -> pd.DataFrame:
    """Benchmark-by-benchmark comparison of two commits, for a regression check.

    ``base``/``head``: full commit hashes or prefixes. ``since``: a UTC Timestamp (or anything
    pandas.Timestamp takes); only results whose benchmark started at or after it count, i.e. the
    same run. ``types``: asv benchmark types compared (time_* by default; track_* values such as
    errors are not timings). One row per (machine, env, benchmark, params) with: base, head (the
    values, unit of the benchmark), base_status, head_status, ratio = head / base and verdict:
    "slower" (ratio > factor), "faster" (ratio < 1 / factor), "same", "broken" (ok in base,
    failed in head), or "n/a" (skipped, missing or failed in base)."""
    sel = df[df["type"].isin(types)]
    if since is not None:
        sel = sel[sel["started_at"] >= pd.Timestamp(since)]
    sel = sel.assign(case=sel["params"].map(param_text))
    keys = ["machine", "env", "benchmark", "case"]

    def side(name):
        part = sel[sel["commit"].map(lambda c: _matches(c, name))]
        return part.sort_values("started_at").groupby(keys).tail(1).set_index(keys)[["value", "status"]]

    both = side(base).add_suffix("_base").join(side(head).add_suffix("_head"), how="outer")
    out = pd.DataFrame(
        {
            "base": both["value_base"],
            "head": both["value_head"],
            "base_status": both["status_base"].fillna("missing"),
            "head_status": both["status_head"].fillna("missing"),
        }
    )
    out["ratio"] = out["head"] / out["base"]
    ok = (out["base_status"] == "ok") & (out["head_status"] == "ok")
    verdict = np.where(out["ratio"] > factor, "slower", np.where(out["ratio"] < 1.0 / factor, "faster", "same"))
    out["verdict"] = np.where(ok, verdict, "n/a")
    out.loc[(out["base_status"] == "ok") & (out["head_status"] == "failed"), "verdict"] = "broken"
    return out.reset_index().rename(columns={"case": "params"})


def regressions(table: pd.DataFrame) -> pd.DataFrame:
    """Rows of :func:`compare_commits` that fail the check: "slower" or "broken"."""
    return table[table["verdict"].isin(["slower", "broken"])]


def key_bench_regex(table=KEY_BENCHMARKS) -> list[str]:
    """``asv run --bench`` regular expressions selecting exactly the key benchmark cases: asv
    matches ``name(param, ...)`` with the parameters as repr() strings in declared order. The last one
    selects the generic fit benchmark's tracked case for every method (:data:`METHOD_FIT`)."""
    case = ", ".join(repr(v) for v in METHOD_FIT["case"].values())
    fit = "^" + re.escape(METHOD_FIT["benchmark"] + "(") + "'[^']*', " + re.escape(case + ")") + "$"
    out = []
    for entry in table:
        name = entry["benchmark"]
        plain = re.escape(name) if not any(ch in name for ch in "*?[") else fnmatch.translate(name).removesuffix(r"\Z")
        params = entry.get("params", {})
        if params:
            plain += re.escape("(" + ", ".join(repr(v) for v in params.values()) + ")")
        out.append("^" + plain + ("$" if params else ""))
    return out + [fit]
