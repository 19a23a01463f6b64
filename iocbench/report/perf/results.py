"""asv's JSON results as a tidy table (:func:`load_results`), the latest run of each benchmark
(:func:`latest`) and the commit order git knows (:func:`git_positions`, the only call to git). Input
is asv 0.6's results directory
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
import itertools
import math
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
    except (ValueError, SyntaxError, RecursionError, MemoryError, TypeError):
        return text


class AsvFileError(ValueError):
    """An asv JSON file that is unreadable, too large or not asv 0.6's schema; one line naming it."""


def _read_json(path: Path) -> dict:
    """A JSON object of at most ``limits.MAX_ASV_BYTES`` (NaN allowed: asv writes it for skipped results)."""
    from iocbench.core import boundedread, limits

    try:
        data = boundedread.read_json(path, limits.MAX_ASV_BYTES, "an asv JSON file", AsvFileError, allow_nan=True)
    except OSError as exc:
        raise AsvFileError(f"{path}: cannot read asv JSON: {exc.strerror or exc}") from None
    if not isinstance(data, dict):
        raise AsvFileError(f"{path}: not an asv JSON object (top level is a {type(data).__name__})")
    return data


def _status(value) -> str:
    if value is None:
        return "failed"
    if isinstance(value, float) and math.isnan(value):
        return "skipped"
    return "ok"


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _float(value) -> float:
    """``value`` as a float; NaN for None (an OverflowError for a huge int is refused earlier by the reader)."""
    return np.nan if value is None else float(value)


def _timestamp(path, field, value):
    """A UTC Timestamp of asv's milliseconds since the epoch (None -> NaT); AsvFileError unless a finite
    number within pandas' range (years 1677-2262)."""
    if value is None:
        return pd.NaT
    if not _number(value) or not math.isfinite(value) or abs(value) > 9.2e15:
        raise AsvFileError(f"{path}: field {field!r}: {value!r} is not a time in ms since 1970")
    return pd.to_datetime(value, unit="ms", utc=True)


def _checked_benchmark(path, name, rec: dict) -> tuple[list, int]:
    """(params grid, number of combinations) of one benchmark's record, checked before anything is
    expanded: params a list of lists of strings whose product has at most ``limits.MAX_ASV_COMBOS``
    entries, result/stats lists (or None) of numbers or None with one entry per combination."""
    from iocbench.core import limits

    grid = rec.get("params") or []
    where = f"{path}: benchmark {name!r}"
    if not isinstance(grid, list) or not all(isinstance(g, list) and all(isinstance(v, str) for v in g) for g in grid):
        raise AsvFileError(f"{where}: 'params' must be a list of lists of strings")
    n = 1
    for g in grid:  # the product's size from the declared lists, never by expanding it
        n *= len(g)
        if n > limits.MAX_ASV_COMBOS:
            sizes = " x ".join(str(len(g)) for g in grid)
            raise AsvFileError(
                f"{where}: 'params' declares {sizes} combinations, exceeding the limit {limits.MAX_ASV_COMBOS}"
            )
    for key in ("result", "stats_q_25", "stats_q_75"):
        values = rec.get(key)
        if values is None:
            continue
        if not isinstance(values, list) or not all(v is None or _number(v) for v in values):
            raise AsvFileError(f"{where}: {key!r} must be a list of numbers or null")
        if len(values) > n:
            raise AsvFileError(f"{where}: {key!r} has {len(values)} entries for {n} parameter combinations")
    return grid, n


def _file_rows(path: Path, meta: dict, budget: int) -> list[dict]:
    """The rows of one asv result file (see :func:`load_results`); AsvFileError naming the file and the
    field when it is not asv 0.6's schema or would expand to more than ``budget`` rows."""
    run = _read_json(path)
    if "results" not in run or "result_columns" not in run:
        raise AsvFileError(f"{path}: not an asv 0.6 result file (no 'results'/'result_columns')")
    cols, results = run["result_columns"], run["results"]
    if not isinstance(cols, list) or not all(isinstance(c, str) for c in cols):
        raise AsvFileError(f"{path}: field 'result_columns' must be a list of strings")
    if not isinstance(results, dict):
        raise AsvFileError(f"{path}: field 'results' must be an object of benchmark records")
    params = run.get("params", {})
    machine = params.get("machine", path.parent.name) if isinstance(params, dict) else path.parent.name
    strings = {"commit_hash": run.get("commit_hash"), "env_name": run.get("env_name"), "machine": machine}
    for key, value in strings.items():
        if value is not None and not isinstance(value, str):
            raise AsvFileError(f"{path}: field {key!r} must be a string, got {type(value).__name__}")
    date = _timestamp(path, "date", run.get("date"))
    checked = []
    for name, packed in results.items():
        if not isinstance(packed, list):
            raise AsvFileError(f"{path}: benchmark {name!r}: its record must be a list of column values")
        rec = dict(zip(cols, packed))
        grid, n = _checked_benchmark(path, name, rec)
        started = _timestamp(path, f"{name}.started_at", rec.get("started_at"))
        checked.append((name, rec, grid, n, started))
    total = sum(n for *_, n, _ in checked)
    if total > budget:
        raise AsvFileError(f"{path}: {total} result rows exceed what is left of the limit ({budget} rows)")
    rows = []
    for name, rec, grid, n, started in checked:
        info = meta.get(name, {})
        names = list(info.get("param_names", []))
        combos = itertools.product(*grid) if grid else iter([()])
        if len(names) != len(grid):
            names = [f"param{i}" for i in range(len(grid))]
        result = rec.get("result")
        values = [None] * n if result is None else result
        q25 = rec.get("stats_q_25") or [None] * n
        q75 = rec.get("stats_q_75") or [None] * n
        for combo, value, lo, hi in zip(combos, values, q25, q75):
            status = _status(value)
            rows.append(
                {
                    "benchmark": name,
                    "params": {k: _literal(v) for k, v in zip(names, combo)},
                    "value": float(value) if status == "ok" and value is not None else np.nan,
                    "unit": info.get("unit"),
                    "commit": run.get("commit_hash"),
                    "date": date,
                    "machine": machine,
                    "status": status,
                    "type": info.get("type", _TYPES.get(name.split(".")[-1].split("_")[0])),
                    "q25": _float(lo),
                    "q75": _float(hi),
                    "env": run.get("env_name"),
                    "started_at": started,
                }
            )
    return rows


def _benchmarks_meta(path: Path) -> dict:
    """benchmarks.json: {name: {"param_names": [str], "unit": str, "type": str, ...}}; AsvFileError when
    it is not of that shape."""
    meta = _read_json(path)
    for name, info in meta.items():
        if name == "version":
            continue
        ok = isinstance(info, dict) and isinstance(info.get("param_names", []), list)
        ok = ok and all(isinstance(p, str) for p in info.get("param_names", []))
        ok = ok and all(info.get(k) is None or isinstance(info.get(k), str) for k in ("unit", "type"))
        if not ok:
            raise AsvFileError(f"{path}: benchmark {name!r}: expected an object with param_names (strings), unit, type")
    return {k: v for k, v in meta.items() if isinstance(v, dict)}


def load_results(results_dir=".asv/results", problems: list | None = None) -> pd.DataFrame:
    """All asv results under ``results_dir`` as one row per (run, benchmark, parameter combination).

    Columns: :data:`COLUMNS` (``params`` a dict name -> value, ``value`` float, NaN unless
    status == "ok"; ``status`` "ok" | "skipped" | "failed"; ``date`` a UTC pandas Timestamp of the
    commit as asv recorded it; ``type`` "time" | "peakmemory" | "track"; ``q25``/``q75`` asv's
    sample quartiles or NaN; ``env`` asv's environment name; ``started_at`` UTC Timestamp when the
    benchmark ran) then one column per parameter name (``system``, ``N``, ...): integers as Int64,
    others as objects, None where a benchmark lacks that parameter. Parameter names come from
    benchmarks.json (``param0``... for benchmarks it no longer lists).

    Every file is bounded before it is expanded (``limits.MAX_ASV_BYTES`` per file, the parameter grid's
    size from its declared lists, ``limits.MAX_ASV_ROWS`` rows in all). ``problems``: a list to collect
    one line per unreadable file, which is then skipped (the other files still count); without it the
    first such file raises. Raises ValueError (AsvFileError) if the directory holds no readable asv
    result files.
    """
    from iocbench.core import limits

    root = Path(results_dir)
    if not root.is_dir():
        raise ValueError(f"asv results directory {str(root)!r} does not exist (run `nox -s bench`)")

    def bad(exc: AsvFileError):
        if problems is None:
            raise exc
        problems.append(str(exc))

    meta = {}
    if (root / "benchmarks.json").exists():
        try:
            meta = _benchmarks_meta(root / "benchmarks.json")
        except AsvFileError as exc:
            bad(exc)
    files = sorted(p for p in root.glob("*/*.json") if p.name != "machine.json")
    if not files:
        raise ValueError(f"no asv result files under {str(root)!r}")
    rows: list[dict] = []
    for path in files:
        try:
            rows += _file_rows(path, meta, limits.MAX_ASV_ROWS - len(rows))
        except AsvFileError as exc:
            bad(exc)
    if not rows and problems:
        raise AsvFileError(f"no readable asv result files under {str(root)!r}: {problems[0]}")
    param_names = []
    for r in rows:
        param_names += [k for k in r["params"] if k not in param_names]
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


def project_results_dir() -> Path | None:
    """The project's asv results directory, which ``iocbench report`` and ``reproduce`` read (never one
    under the current directory): ``$IOCBENCH_ASV_RESULTS`` if set, else ``.asv/results`` of the checkout
    holding this package (the directory with ``asv.conf.json``); None for an installed package."""
    import os

    raw = os.environ.get("IOCBENCH_ASV_RESULTS", "").strip()
    if raw:
        return Path(raw).expanduser()
    root = Path(__file__).resolve().parents[3]  # iocbench/report/perf/results.py -> the checkout
    return root / ".asv" / "results" if (root / "asv.conf.json").is_file() else None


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
