"""Performance data layer: asv's JSON results as a tidy table, log-log scaling fits, speed-ups,
the key benchmarks' history over commits and the regression check between two commits.

Functions over files and DataFrames, no plotting (the report draws); only :func:`git_positions`
asks git, to order commits of the same second. What is compared or fitted is read from the
results' parameter names (:func:`comparisons`, :func:`scaling_benchmarks`); the key benchmarks
are the data table :data:`KEY_BENCHMARKS`. Input is asv 0.6's results directory
(``.asv/results`` in asv.conf.json and asv.existing.conf.json):

    <results>/benchmarks.json                      benchmark name -> {"unit", "type", "param_names", ...}
    <results>/<machine>/machine.json               machine description
    <results>/<machine>/<hash8>-<env>.json         one run: {"commit_hash", "date" (ms since epoch),
        "result_columns": ["result", "params", "version", "started_at", "duration", "stats_ci_99_a",
        "stats_ci_99_b", "stats_q_25", "stats_q_75", "stats_number", "stats_repeat", ...],
        "results": {benchmark: [column values in that order, possibly truncated]}, ...}

``result`` and the ``stats_*`` columns are lists over the Cartesian product of ``params`` (each a list
of repr() strings), in itertools.product order; ``result`` is None when the benchmark failed and NaN
when it was skipped (NotImplementedError in setup) or not selected (``asv run --bench`` of some
parameter combinations). Time results are seconds (asv's median over
samples), peakmem bytes, track_* in the unit the benchmark declares.
"""

from __future__ import annotations

import ast
import fnmatch
import itertools
import json
import math
import re
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd

COLUMNS = [
    "benchmark",
    "params",
    "value",
    "unit",
    "commit",
    "date",
    "machine",
    "status",
    "type",
    "q25",
    "q75",
    "env",
    "started_at",
]
"""Fixed columns of :func:`load_results`; one extra column per asv parameter name follows."""


_TYPES = {"time": "time", "peakmem": "peakmemory", "mem": "memory", "track": "track"}


def _literal(text):
    """asv stores parameter values as repr() strings: "'sys1'" -> 'sys1', "60" -> 60."""
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError):
        return text


def _read_json(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: cannot read asv JSON: {exc}") from None


def _status(value) -> str:
    if value is None:
        return "failed"
    if isinstance(value, float) and math.isnan(value):
        return "skipped"
    return "ok"


def load_results(results_dir=".asv/results") -> pd.DataFrame:
    """All asv results under ``results_dir`` as one row per (run, benchmark, parameter combination).

    Columns: :data:`COLUMNS` (``params`` a dict name -> value, ``value`` float, NaN unless
    status == "ok"; ``status`` "ok" | "skipped" | "failed"; ``date`` a UTC pandas Timestamp of the
    commit as asv recorded it; ``type`` "time" | "peakmemory" | "track"; ``q25``/``q75`` asv's
    sample quartiles or NaN; ``env`` asv's environment name; ``started_at`` UTC Timestamp when the
    benchmark ran) then one column per parameter name (``system``, ``N``, ...): integers as Int64,
    others as objects, None where a benchmark lacks that parameter. Parameter names come from
    benchmarks.json (``param0``... for benchmarks it no longer lists).
    Raises ValueError if the directory holds no asv result files or a file is not asv 0.6 JSON.
    """
    root = Path(results_dir)
    if not root.is_dir():
        raise ValueError(f"asv results directory {str(root)!r} does not exist (run `nox -s bench`)")
    meta_path = root / "benchmarks.json"
    meta = _read_json(meta_path) if meta_path.is_file() else {}
    rows, param_names = [], []
    files = sorted(p for p in root.glob("*/*.json") if p.name != "machine.json")
    if not files:
        raise ValueError(f"no asv result files under {str(root)!r}")
    for path in files:
        run = _read_json(path)
        if "results" not in run or "result_columns" not in run:
            raise ValueError(f"{path}: not an asv 0.6 result file (no 'results'/'result_columns')")
        cols = run["result_columns"]
        machine = run.get("params", {}).get("machine", path.parent.name)
        date = pd.to_datetime(run.get("date"), unit="ms", utc=True)
        for name, packed in run["results"].items():
            rec = dict(zip(cols, packed))
            info = meta.get(name, {})
            names = list(info.get("param_names", []))
            grid = rec.get("params") or []
            combos = list(itertools.product(*grid)) if grid else [()]
            if len(names) != len(grid):
                names = [f"param{i}" for i in range(len(grid))]
            result = rec.get("result")
            values = [None] * len(combos) if result is None else list(result)
            q25 = rec.get("stats_q_25") or [None] * len(combos)
            q75 = rec.get("stats_q_75") or [None] * len(combos)
            started = pd.to_datetime(rec.get("started_at"), unit="ms", utc=True)
            for combo, value, lo, hi in zip(combos, values, q25, q75):
                params = {k: _literal(v) for k, v in zip(names, combo)}
                status = _status(value)
                rows.append(
                    {
                        "benchmark": name,
                        "params": params,
                        "value": float(value) if status == "ok" else np.nan,
                        "unit": info.get("unit"),
                        "commit": run.get("commit_hash"),
                        "date": date,
                        "machine": machine,
                        "status": status,
                        "type": info.get("type", _TYPES.get(name.split(".")[-1].split("_")[0])),
                        "q25": np.nan if lo is None else float(lo),
                        "q75": np.nan if hi is None else float(hi),
                        "env": run.get("env_name"),
                        "started_at": started,
                    }
                )
                param_names += [k for k in params if k not in param_names]
    clash = sorted(set(param_names) & set(COLUMNS))
    if clash:
        raise ValueError(f"asv parameter name(s) {clash} clash with the fixed columns {COLUMNS}")
    df = pd.DataFrame(rows, columns=COLUMNS)
    for name in param_names:  # object columns (None where a benchmark lacks the parameter);
        col = pd.Series([r["params"].get(name) for r in rows], dtype=object, index=df.index)
        vals = [v for v in col if v is not None]
        if vals and all(isinstance(v, int) and not isinstance(v, bool) for v in vals):
            col = col.astype("Int64")  # integer parameters stay integers
        df[name] = col
    return df


def latest(df: pd.DataFrame, positions: dict | None = None) -> pd.DataFrame:
    """Rows of the most recent run per (machine, benchmark): the newest commit date (asv stores it
    to the second; commits of the same second are told apart by ``positions``, {hash: rank}, default
    :func:`git_positions`, asked only on such a tie), then, among the result files of that commit
    (asv keeps one per commit and environment), the one whose benchmark started last."""
    if df.empty:
        return df
    keys = ["machine", "benchmark"]
    df = df[df["date"] == df.groupby(keys)["date"].transform("max")]
    if "commit" in df.columns and (df.groupby(keys)["commit"].nunique() > 1).any():
        positions = git_positions() if positions is None else positions
        pos = df["commit"].map(lambda c: positions.get(c, -1))
        df = df[pos == pos.groupby([df[k] for k in keys]).transform("max")]
    return df[df["started_at"] == df.groupby(keys)["started_at"].transform("max")]


def loglog_slope(x, y) -> tuple[float, float]:
    """Least-squares line log(y) = slope * log(x) + intercept (numpy.polyfit on natural logs).

    x, y: positive finite arrays of equal length with at least two distinct x. Returns
    (slope, intercept); cost ~ x**slope, so slope 1 is linear scaling.
    """
    x, y = np.asarray(x, dtype=float).ravel(), np.asarray(y, dtype=float).ravel()
    if x.shape != y.shape:
        raise ValueError(f"x and y differ in length: {x.size} vs {y.size}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y)) and np.all(x > 0) and np.all(y > 0)):
        raise ValueError("loglog_slope needs positive finite x and y")
    if np.unique(x).size < 2:
        raise ValueError(f"loglog_slope needs at least two distinct x, got {np.unique(x).tolist()}")
    slope, intercept = np.polyfit(np.log(x), np.log(y), 1)
    return float(slope), float(intercept)


def scaling_table(df: pd.DataFrame, benchmark: str, size=("N", "D"), by=("system",)) -> pd.DataFrame:
    """Fitted log-log slope of ``benchmark``'s value against the product of the ``size`` columns.

    Uses the successful rows of the latest run (:func:`latest`), grouped by ``by``. Returns one row
    per group: the ``by`` columns, ``x`` (e.g. "N*D"), ``slope``, ``intercept``, ``points``, ``x_min``,
    ``x_max``; plus ``slope_<col>`` for each size column, the slope against that column alone at the
    other size columns' most common value (NaN when fewer than two distinct values there).
    """
    size, by = list(size), list(by)
    sel = latest(df[(df["benchmark"] == benchmark) & (df["status"] == "ok")])
    if sel.empty:
        raise ValueError(f"no successful results for benchmark {benchmark!r}")
    missing = [c for c in size + by if c not in sel.columns]
    if missing:
        raise ValueError(f"benchmark {benchmark!r} has no parameter(s) {missing}")
    out = []
    for key, grp in sel.groupby(by) if by else [((), sel)]:
        key = key if isinstance(key, tuple) else (key,)
        x = np.prod(grp[size].to_numpy(dtype=float), axis=1)
        slope, intercept = loglog_slope(x, grp["value"])
        row = {
            **dict(zip(by, key)),
            "x": "*".join(size),
            "slope": slope,
            "intercept": intercept,
            "points": len(grp),
            "x_min": float(x.min()),
            "x_max": float(x.max()),
        }
        for col in size:
            others = [c for c in size if c != col]
            part = grp
            for c in others:
                part = part[part[c] == part[c].mode().iloc[0]]
            row[f"slope_{col}"] = loglog_slope(part[col], part["value"])[0] if part[col].nunique() >= 2 else np.nan
        out.append(row)
    return pd.DataFrame(out)


def comparisons(df: pd.DataFrame, param: str = "solver") -> list[dict]:
    """The benchmarks that compare values of ``param``, read from the results (nothing hard-coded).

    A time_* benchmark declares a comparison by having a parameter named ``param``; its first
    declared value (asv keeps the declaration order) is the reference and the others are compared
    with it. ``accuracy`` is the track_validation_error benchmark of the same module over the same
    parameter, if any. Returns [{"benchmark", "param", "reference", "others", "accuracy"}], sorted.
    """
    out = []
    if df.empty or param not in df.columns:
        return out
    timed = df[(df["type"] == "time") & df[param].notna()]
    for name in sorted(timed["benchmark"].unique()):
        values = list(pd.unique(timed.loc[timed["benchmark"] == name, param]))
        if len(values) < 2:
            continue
        module = name.split(".")[0]
        acc = df[
            (df["type"] == "track")
            & df[param].notna()
            & df["benchmark"].str.startswith(module + ".")
            & df["benchmark"].str.endswith(".track_validation_error")
        ]
        out.append(
            {
                "benchmark": name,
                "param": param,
                "reference": values[0],
                "others": values[1:],
                "accuracy": acc["benchmark"].iloc[0] if not acc.empty else None,
            }
        )
    return out


def speedup_table(
    df: pd.DataFrame,
    benchmark: str,
    param: str = "solver",
    fast=None,
    slow=None,
    accuracy: str | None = "auto",
) -> pd.DataFrame:
    """Speed-up of ``fast`` over each ``slow`` value of ``param`` from measured timings.

    One row per run (machine, env, commit), combination of the benchmark's other parameters and
    slow value with a successful result for both: ``fast``, ``slow`` (the values of ``param``),
    ``t_fast``, ``t_slow`` (the benchmark's unit, seconds for time_*) and ``speedup`` = t_slow / t_fast.
    ``fast`` defaults to the first declared value of ``param`` and ``slow`` to the others
    (:func:`comparisons`). With ``accuracy`` (a track_* benchmark over the same ``param``, e.g. the
    validation error; "auto" = the one :func:`comparisons` finds) also ``err_fast``, ``err_slow``
    and ``error_ratio`` = err_fast / err_slow, NaN where the accuracy run is missing. ``slow`` is
    one value or a sequence; values without any successful result are left out, and ValueError is
    raised (naming them) if none has one.
    """
    sel = df[(df["benchmark"] == benchmark) & (df["status"] == "ok")]
    if sel.empty:
        raise ValueError(f"no successful results for benchmark {benchmark!r}")
    if param not in sel.columns:
        raise ValueError(f"benchmark {benchmark!r} has no parameter {param!r}")
    declared = next((c for c in comparisons(df, param) if c["benchmark"] == benchmark), None)
    if fast is None or slow is None or accuracy == "auto":
        if declared is None:
            raise ValueError(f"benchmark {benchmark!r} compares fewer than two values of {param!r}")
        fast = declared["reference"] if fast is None else fast
        slow = declared["others"] if slow is None else slow
        accuracy = declared["accuracy"] if accuracy == "auto" else accuracy
    slow = [slow] if isinstance(slow, str) else [v for v in slow if v != fast]
    others = sorted({k for p in sel["params"] for k in p} - {param})
    keys = ["machine", "env", "commit"] + others

    def values(frame, label):
        """{value of param: Series of ``label`` indexed by keys} for fast and slow values."""
        out = {}
        for v in [fast] + slow:
            part = frame[frame[param] == v]
            if not part.empty:
                out[v] = part.set_index(keys)["value"].rename(label)
        return out

    times = values(sel, "t")
    if fast not in times:
        raise ValueError(f"benchmark {benchmark!r} has no successful {param}={fast!r} result")
    found = [v for v in slow if v in times]
    if not found:
        raise ValueError(f"benchmark {benchmark!r} has no successful {param} in {slow!r}")
    errs = {}
    if accuracy is not None:
        acc = df[(df["benchmark"] == accuracy) & (df["status"] == "ok")]
        if not acc.empty and param in acc.columns:
            acc_keys = ["machine", "env", "commit"] + sorted({k for p in acc["params"] for k in p} - {param})
            errs = {
                v: acc[acc[param] == v].set_index(acc_keys)["value"] for v in [fast] + slow if (acc[param] == v).any()
            }
    rows = []
    for v in found:
        both = pd.concat([times[fast].rename("t_fast"), times[v].rename("t_slow")], axis=1, join="inner").reset_index()
        for _, r in both.iterrows():
            run = (r["machine"], r["env"], r["commit"])
            e_fast = _lookup(errs.get(fast), run)
            e_slow = _lookup(errs.get(v), run)
            rows.append(
                {
                    **{k: r[k] for k in keys},
                    "benchmark": benchmark,
                    "fast": fast,
                    "slow": v,
                    "t_fast": r["t_fast"],
                    "t_slow": r["t_slow"],
                    "speedup": r["t_slow"] / r["t_fast"],
                    "err_fast": e_fast,
                    "err_slow": e_slow,
                    "error_ratio": e_fast / e_slow,
                }
            )
    return pd.DataFrame(rows)


def _lookup(series, run) -> float:
    """The accuracy value of run (machine, env, commit), NaN if absent (first if several)."""
    if series is None:
        return np.nan
    idx = series.index
    mask = np.ones(len(series), dtype=bool)
    for level, v in zip(("machine", "env", "commit"), run):
        mask &= np.asarray(idx.get_level_values(level) == v)
    return float(series[mask].iloc[0]) if mask.any() else np.nan


def scaling_benchmarks(df: pd.DataFrame, size=("N", "D")) -> dict[str, list[str]]:
    """{benchmark: its other parameter names} for every time_* benchmark with all ``size``
    parameters, read from the results: the benchmarks whose cost against N*D is fitted."""
    out = {}
    if df.empty or any(c not in df.columns for c in size):
        return out
    timed = df[(df["type"] == "time")]
    for name in sorted(timed["benchmark"].unique()):
        rows = timed[timed["benchmark"] == name]
        if rows[list(size)].notna().all(axis=None):
            out[name] = sorted({k for p in rows["params"] for k in p} - set(size))
    return out


def summary(df: pd.DataFrame) -> dict[str, pd.DataFrame]:
    """The headline tables of the latest run: ``status`` (counts per status and benchmark type),
    ``speedup`` (:func:`speedup_table` of every :func:`comparisons` benchmark), ``scaling``
    (:func:`scaling_table` of every :func:`scaling_benchmarks` benchmark, grouped by its other
    parameters) and ``ratios`` (:func:`ratio_table`). Tables without a successful result are omitted."""
    run = latest(df)
    out = {"status": run.groupby(["type", "status"]).size().unstack(fill_value=0)}
    speed = []
    for comp in comparisons(run):
        try:
            speed.append(speedup_table(run, comp["benchmark"], comp["param"]))
        except ValueError:
            continue
    if speed:
        out["speedup"] = pd.concat(speed, ignore_index=True)
    parts = []
    for name, by in scaling_benchmarks(run).items():
        try:
            parts.append(scaling_table(run, name, by=by).assign(benchmark=name))
        except ValueError:
            continue
    if parts:
        out["scaling"] = pd.concat(parts, ignore_index=True)
    ratios = ratio_table(run)
    if not ratios.empty:
        out["ratios"] = ratios
    return out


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
        "label": "per-step KKT fit (sys1, N=60, D=10)",
        "benchmark": "bench_fit.FitMethods.time_fit",
        "params": {"method": "per-step-kkt", "system": "sys1", "N": 60, "D": 10},
    },
    {"label": "bilevel fit", "benchmark": "*bilevel*.time_*", "params": {}},
    {
        "label": "bilevel fit",
        "benchmark": "bench_fit.FitMethods.time_fit",
        "params": {"method": "bilevel", "system": "sys1", "N": 60, "D": 10},
    },
)
"""The timings whose history the report draws and ``nox -s bench-compare`` checks, as data.

Each entry: ``label``, ``benchmark`` (an asv name or fnmatch pattern of time_* benchmarks) and
``params`` (values the row must have; when given, all of the benchmark's parameters in declared
order, so :func:`key_bench_regex` can select exactly that case). Entries sharing a label are
alternatives, the first with results wins; labels without results are left out."""


def _param_text(params: dict) -> str:
    return ", ".join(f"{k}={v}" for k, v in params.items())


def key_rows(df: pd.DataFrame, table=KEY_BENCHMARKS) -> pd.DataFrame:
    """Rows of ``df`` belonging to the key benchmarks, with a ``label`` column.

    Per label the first entry with at least one successful time_* row is used, and within it one
    benchmark case (benchmark, params): the one with the most successful rows (then by name), so the
    history of a label follows a single case."""
    parts, done = [], set()
    if df.empty:
        return df.assign(label=pd.Series(dtype=object))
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
        case = rows["benchmark"] + " | " + rows["params"].map(_param_text)
        ok = case[rows["status"] == "ok"].value_counts()
        best = sorted(ok.index, key=lambda c: (-ok[c], c))[0]
        parts.append(rows[case == best].assign(label=entry["label"]))
        done.add(entry["label"])
    if not parts:
        return df.iloc[0:0].assign(label=pd.Series(dtype=object))
    return pd.concat(parts, ignore_index=True)


def git_positions(repo=".") -> dict[str, int]:
    """{commit hash: position} in ``git rev-list --topo-order --reverse --all`` of ``repo`` (0 =
    oldest), {} outside a git repository. Breaks ties between commits of the same second."""
    try:
        proc = subprocess.run(
            ["git", "-C", str(repo), "rev-list", "--topo-order", "--reverse", "--all"], capture_output=True, text=True
        )
    except OSError:
        return {}
    return {h: i for i, h in enumerate(proc.stdout.split())} if proc.returncode == 0 else {}


def history(df: pd.DataFrame, table=KEY_BENCHMARKS, positions: dict | None = None) -> pd.DataFrame:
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


def ratio_table(df: pd.DataFrame, positions: dict | None = None) -> pd.DataFrame:
    """The latest run's track_* benchmarks in unit "ratio" (e.g. default/one-thread fit time,
    cold CLI / bare import): benchmark, params, value, status, commit, machine."""
    run = latest(df, positions)
    if run.empty:
        return pd.DataFrame()
    sel = run[(run["type"] == "track") & (run["unit"] == "ratio")]
    return sel[["benchmark", "params", "value", "status", "commit", "machine"]].reset_index(drop=True)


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
    sel = sel.assign(case=sel["params"].map(_param_text))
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
    matches ``name(param, ...)`` with the parameters as repr() strings in declared order."""
    out = []
    for entry in table:
        name = entry["benchmark"]
        plain = re.escape(name) if not any(ch in name for ch in "*?[") else fnmatch.translate(name).removesuffix(r"\Z")
        params = entry.get("params", {})
        if params:
            plain += re.escape("(" + ", ".join(repr(v) for v in params.values()) + ")")
        out.append("^" + plain + ("$" if params else ""))
    return out
