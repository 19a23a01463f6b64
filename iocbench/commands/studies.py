"""CLI of the studies layer: ``iocbench run``, ``iocbench results``, ``iocbench studies``.

    iocbench run STUDY [--workers N | --scheduler tcp://HOST:PORT] [--cell-timeout S]
                       [--retry-failed] [--force] [--dry-run] [--results DIR] [--quiet]
    iocbench results STUDY [--csv PATH] [--all] [--compact] [--failed] [--results DIR]
    iocbench results --columns
    iocbench studies

STUDY is a shipped study name (``iocbench studies``) or a path to a TOML file.

What runs code: ``run`` imports the plugins a study names by path (``file.py:Class``: their code
runs). ``results`` and ``studies`` never import path plugins; ``run --dry-run`` does only because
expanding a grid needs the methods' default parameters (its help says so).
"""

from __future__ import annotations

import sys
from pathlib import Path

from iocbench.commands import _args
from iocbench.commands._args import help_texts
from iocbench.core import limits

SHOW = [
    "cell",
    "system",
    "profile",
    "Ts",
    "N",
    "D_train",
    "noise",
    "seed",
    "method_label",
    "eval_Ts",
    "eval_N",
    "status",
    "val_error",
    "test_error",
    "eval_error",
    "weight_error_max",
    "weight_error_scale_free",
    "regret",
    "transfer_error",
    "fit_converged",
    "fit_wall_s",
]


#: per subcommand: (one-paragraph description, examples)
HELP = {
    "run": (
        (
            "Run the cells of a study (a grid of systems, profiles, Ts, N, data sizes, noise, seeds and "
            "method parameters) that have no stored result, in parallel worker processes or on a Dask "
            "cluster; each finished cell is stored at once, so an interrupted run resumes where it "
            "stopped, and several runners may share one store (each cell is computed once). Plugins the "
            "study names by path (file.py:Class) are imported: their code runs. Exit status: 0 every cell"
            " ok or skipped, 1 a full disk or similar, 2 bad input, 3 some cells failed or timed out "
            "(their rows and reasons are stored), 130 interrupted (Ctrl-C; finished cells are kept)."
        ),
        [
            "iocbench run tiny",
            "iocbench run paper_compare_quick --workers 2 --cell-timeout 600",
            "iocbench run my_study.toml --dry-run",
        ],
    ),
    "results": (
        (
            "Print the stored results of a study, one row per cell and evaluation, sorted by grid point and "
            "method: parameters, status, validation/test/transfer errors (state/input units), weight errors, "
            "regret and fit time [s]; then the cells by status and by method, and why cells failed (first line "
            "of each reason; --failed prints each failed cell's whole reason and traceback). --csv writes every "
            "column; --columns prints what every column means (name, dtype, unit, whether lower is better; the "
            "declarations of iocbench.scoring.columns); --compact merges the per-cell files into one "
            "table.parquet. Imports no "
            "plugin the study names by path (file.py:Class), so none of their code runs; for such a study"
            " stale rows cannot be told apart and every stored row is shown, unless --import-plugins. "
            "Registered plugins (the package's own and installed entry points) are imported to expand the"
            " grid."
        ),
        [
            "iocbench results paper_compare_quick",
            "iocbench results tiny --csv tiny.csv",
            "iocbench results tiny --failed",
            "iocbench results --columns",
            "iocbench results paper_E_quick --compact",
        ],
    ),
    "studies": (
        (
            "List the studies shipped with iocbench (iocbench/shipped_studies/*.toml) with their number of cells "
            "and a one-line description. Run one with `iocbench run NAME`; any other TOML file can be run"
            " by path. Imports no plugin a study names by path."
        ),
        [
            "iocbench studies",
            "iocbench run tiny --dry-run",
        ],
    ),
}


def register(sub) -> None:
    p = sub.add_parser(
        "run",
        help="run a study (resumes: only cells without a stored result)",
        **help_texts(HELP, "run"),
    )
    p.add_argument("study", help="shipped study name or path/to/study.toml")
    g = p.add_mutually_exclusive_group()
    _args.add_bounded(
        g,
        "--workers",
        int,
        0,
        limits.MAX_WORKERS,
        default=None,
        help="local worker processes (default: all cores); 0 = serial in this process "
        "(debugging: no timeout, a crash stops the run)",
    )
    g.add_argument("--scheduler", metavar="ADDR", help="run on a Dask distributed scheduler, tcp://HOST:PORT")
    _args.add_bounded(
        p,
        "--cell-timeout",
        float,
        0,
        limits.MAX_TIMEOUT,
        True,
        default=None,
        metavar="S",
        help="kill a cell's process after S seconds (recorded as 'timeout'); default: the study's "
        "cell_timeout key, else 3600",
    )
    p.add_argument("--retry-failed", action="store_true", help="also rerun cells stored as failed/timeout")
    p.add_argument("--force", action="store_true", help="rerun every cell")
    p.add_argument(
        "--dry-run",
        action="store_true",
        help="print the expanded grid and its size; run no cell (path plugins are still imported: "
        "their default parameters define the grid)",
    )
    p.add_argument("--results", metavar="DIR", default=None, help="results root (default results/runs)")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser(
        "results",
        help="table of a study's stored results",
        **help_texts(HELP, "results"),
    )
    p.add_argument("study", nargs="?", help="shipped study name or path/to/study.toml")
    p.add_argument("--columns", action="store_true", help="print the result columns' glossary (Markdown) and exit")
    p.add_argument("--csv", metavar="PATH", help="write the full table (all columns) as CSV")
    p.add_argument("--all", action="store_true", help="include stale rows (old code or removed cells)")
    p.add_argument("--compact", action="store_true", help="merge the per-cell files into one table.parquet")
    p.add_argument(
        "--failed", action="store_true", help="print only the failed and timed-out cells, each with its whole reason"
    )
    p.add_argument("--results", metavar="DIR", default=None, help="results root (default results/runs)")
    p.add_argument(
        "--import-plugins",
        action="store_true",
        help="import the study's path plugins (their code runs) to tell current rows from stale ones",
    )
    p.set_defaults(func=cmd_results)

    p = sub.add_parser(
        "studies",
        help="list the shipped studies with their grid sizes (imports no path plugin)",
        **help_texts(HELP, "studies"),
    )
    p.set_defaults(func=cmd_studies)


def cmd_run(args) -> int:
    from iocbench.study.runner import plan, run_study
    from iocbench.study.spec import load_study
    from iocbench.study.store import Store

    study = load_study(args.study)
    if args.dry_run:
        import pandas as pd

        cells, todo, stored = plan(study, Store(study.name, args.results), args.retry_failed, args.force)
        run = {c.key for c in todo}
        from iocbench.study.cellspec import IDENTITY

        # the parameters that identify a cell, the method shown by its label
        cols = [("method_label" if c == "method" else c) for c in IDENTITY if c != "method_spec"]
        df = pd.DataFrame(
            [{**{k: getattr(c, k) for k in cols}, "stored": stored.get(c.key, "-"), "run": c.key in run} for c in cells]
        )
        if any(c.scenario for c in cells):  # the scenario stages of each cell
            from iocbench.scenario.celldata import scenario_column

            df.insert(len(cols), "scenario", [scenario_column(dict(c.scenario)) for c in cells])
        with pd.option_context("display.max_rows", None, "display.width", 200, "display.max_colwidth", 40):
            print(df.to_string())
        print(
            f"{study.name}: {len(cells)} cells ({study.mode}), {len(todo)} would run, "
            f"{len(cells) - len(todo)} already stored"
        )
        return 0
    summary = run_study(study, _args.run_options(args, progress=not args.quiet))
    if summary["counts"].get("failed", 0) + summary["counts"].get("timeout", 0):
        from iocbench.study.store import study_results

        for line in failure_lines(study_results(study, args.results), results_command(args.study, args.results)):
            print(line, file=sys.stderr)
    if not args.quiet:
        print(f"report it: {report_command(args.study, args.results)}", file=sys.stderr)
    return failed_exit_code(summary)


#: statuses of a cell that did not give a result
BAD = ("failed", "timeout")
#: the columns that say where a cell is in its grid, in sort order
WHERE = ["system", "profile", "Ts", "N", "D_train", "noise", "method_label", "seed"]


def results_command(study: str, results=None) -> str:
    """The shell command that prints every failed cell of ``study`` with its whole reason."""
    import shlex

    return (
        "iocbench results "
        + shlex.quote(str(study))
        + " --failed"
        + (f" --results {shlex.quote(str(results))}" if results else "")
    )


def first_line(text) -> str:
    """The first non-empty line of a reason (``"(no reason stored)"`` when there is none)."""
    lines = [ln.strip() for ln in str(text if isinstance(text, str) else "").splitlines() if ln.strip()]
    return lines[0] if lines else "(no reason stored)"


def _place(row) -> str:
    """Where a cell is: ``cell 3 (sys1, theta_m1, noise=0.01, TTD-IOC, seed 0)``."""
    parts = []
    for c in WHERE:
        v = row.get(c)
        if v is None or (isinstance(v, float) and v != v) or str(v) in ("", "nan", "<NA>"):
            continue
        parts.append(f"{c}={v}" if c in ("Ts", "N", "D_train", "noise") else (f"seed {v}" if c == "seed" else str(v)))
    cell = row.get("cell")
    head = f"cell {cell}" if cell is not None and str(cell) not in ("", "nan", "<NA>") else "cell"
    return f"{head} ({', '.join(parts)})"


def failure_lines(df, command: str, limit: int = 20) -> list[str]:
    """One line per failed or timed-out cell of ``df`` (its first row): where it is and the first line of its
    reason; at most ``limit`` of them, then how many more; last, ``command`` (which shows every reason whole)."""
    if df is None or df.empty or "status" not in df:
        return []
    first = df.drop_duplicates("key") if "key" in df else df
    bad = first[first["status"].isin(BAD)]
    if bad.empty:
        return []
    out = [f"{len(bad)} cell(s) did not give a result:"]
    for _, r in bad.head(limit).iterrows():
        out.append(f"  {r['status']}: {_place(r)}: {first_line(r.get('reason'))}")
    if len(bad) > limit:
        out.append(f"  ... and {len(bad) - limit} more")
    out.append(f"the whole reasons: {command}")
    return out


def sort_results(df):
    """Rows sorted by grid point, method and seed, each cell's rows kept in their order (a column whose
    values cannot be compared, e.g. text beside numbers, is left out of the sort key)."""
    by = []
    for c in (c for c in WHERE if c in df.columns):
        try:
            df[c].sort_values()
            by.append(c)
        except TypeError:
            continue
    if not by:
        return df
    order = df.assign(_k=range(len(df))).sort_values([*by, "_k"], kind="stable", na_position="last")
    return order.drop(columns="_k").reset_index(drop=True)


def results_summary(df) -> list[str]:
    """Lines after the results table: cells by status, cells by method and status, and each distinct first
    line of the failed cells' reasons with how many cells gave it."""
    import pandas as pd

    first = df.drop_duplicates("key") if "key" in df else df
    counts = first["status"].value_counts()
    out = ["cells by status: " + ", ".join(f"{s} {n}" for s, n in counts.items())]
    method = "method_label" if "method_label" in first else ("method" if "method" in first else None)
    if method is not None and first[method].nunique() > 0:
        table = pd.crosstab(first[method].fillna("?"), first["status"])
        out.append("cells by method and status:")
        out += ["  " + ln for ln in table.to_string().splitlines()]
    bad = first[first["status"].isin(BAD)]
    if not bad.empty:
        reasons = bad.get("reason", pd.Series("", index=bad.index)).map(first_line).value_counts()
        out.append("why cells did not give a result (first line of each reason; --failed for the whole reasons):")
        out += [f"  {n} cell(s): {why}" for why, n in reasons.items()]
    return out


def print_failed(df) -> None:
    """Every failed or timed-out cell: where it is, its whole reason and its traceback."""
    first = df.drop_duplicates("key") if "key" in df else df
    bad = first[first["status"].isin(BAD)]
    if bad.empty:
        print("no failed or timed-out cells")
        return
    for _, r in bad.iterrows():
        print(f"{r['status']}: {_place(r)}")
        for what in ("reason", "traceback"):
            text = r.get(what)
            if isinstance(text, str) and text.strip():
                print(f"  {what}:")
                print("\n".join("    " + ln for ln in text.rstrip().splitlines()))
        print()


def report_command(study: str, results=None) -> str:
    """The shell command that writes the report of ``study`` (as ``iocbench run`` was given it)."""
    import shlex

    return "iocbench report " + shlex.quote(str(study)) + (f" --results {shlex.quote(str(results))}" if results else "")


#: exit status of ``run`` / ``reproduce`` when the study finished but some cells failed or timed out
EXIT_CELLS_FAILED = 3


def failed_exit_code(*summaries) -> int:
    """0, or EXIT_CELLS_FAILED (with a line on stderr) when any summary counts failed/timeout cells."""
    bad = sum(s["counts"].get("failed", 0) + s["counts"].get("timeout", 0) for s in summaries)
    if bad:
        print(
            f"FAIL: {bad} cell(s) failed or timed out (stored with their reason; "
            f"rerun with --retry-failed); exit status {EXIT_CELLS_FAILED}",
            file=sys.stderr,
        )
        return EXIT_CELLS_FAILED
    return 0


def _stored_rows_without_plugins(args, path: Path, data: dict, named: list[str]):
    """(study name, every stored row, number of cells or None) without importing path plugins."""
    import re

    from iocbench.study.spec import StudyError
    from iocbench.study.store import Store

    name = data.get("name")
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9_-]+", name):
        raise StudyError(f"{path}: key 'name': value {name!r}: required; letters, digits, '_' and '-' only")
    print(
        f"iocbench results: {path} names path plugins {sorted(set(named))}; not imported (their code would "
        "run), so every stored row is shown, stale ones included (--import-plugins to tell them apart)",
        file=sys.stderr,
    )
    store = Store(name, args.results)
    if args.compact:
        with _args.writing(store.table_path):
            print(f"compacted into {store.compact()}", file=sys.stderr)
    df = store.load()
    if len(df):
        df = df.sort_values(["cell_id", "row"], kind="stable").reset_index(drop=True)
    return name, store, df, None


def fsync_file(path) -> None:
    import os

    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def cmd_results(args) -> int:
    import pandas as pd

    from iocbench.atomic import atomic_path
    from iocbench.study.store import Store, study_results

    if args.columns:
        from iocbench.scoring.columns import glossary_markdown

        print(glossary_markdown(), end="")
        return 0
    if not args.study:
        raise ValueError("iocbench results: give a STUDY (shipped name or path/to/study.toml), or --columns")
    csv = Path(args.csv) if args.csv else None
    if csv is not None and not csv.parent.is_dir():
        raise ValueError(f"--csv {args.csv!r}: directory {str(csv.parent)!r} does not exist")
    if csv is not None and csv.is_dir():
        raise ValueError(f"--csv {args.csv!r}: is a directory")
    from iocbench.study.spec import path_plugins, read_study_file

    path, data = read_study_file(args.study)
    named = path_plugins(data)
    if named and not args.import_plugins:
        name, store, df, n_cells = _stored_rows_without_plugins(args, path, data, named)
    else:
        from iocbench.study.spec import load_study

        study = load_study(args.study)
        name, store = study.name, Store(study.name, args.results)
        if args.compact:
            with _args.writing(store.table_path):
                print(f"compacted into {store.compact()}", file=sys.stderr)
        df = study_results(study, args.results, all_rows=args.all)
        n_cells = len(study.cells())
    if csv is not None:
        with _args.writing(csv), atomic_path(csv) as tmp:
            df.to_csv(tmp, index=False)
            fsync_file(tmp)
        print(f"wrote {len(df)} rows to {args.csv}", file=sys.stderr)
    if df.empty:
        print(f"{name}: no stored results under {store.dir}")
        return 0
    df = sort_results(df)
    if args.failed:
        print_failed(df)
        return 0
    with pd.option_context("display.max_rows", None, "display.width", 250, "display.precision", 4):
        varied = [c for c in df.columns if c.startswith("param_") and df[c].astype(str).nunique() > 1]
        shown = [c for c in SHOW if c in df.columns]
        if "method_label" in shown:
            shown[shown.index("method_label") + 1 : shown.index("method_label") + 1] = varied
        print(df[shown].to_string(index=False))
    for line in results_summary(df):
        print(line)
    of = f" of {n_cells}" if n_cells is not None else ""
    print(f"{name}: {df['key'].nunique()}{of} cells stored, {len(df)} rows")
    return 0


def cmd_studies(args) -> int:
    from iocbench.study.spec import StudyError, load_study, path_plugins, read_study_file, shipped

    for name, path in shipped().items():
        try:
            _, data = read_study_file(path)
            named = path_plugins(data)
            if named:  # never import plugins to list studies
                print(f"{name:24s}      ? cells  names path plugins {sorted(set(named))} (not imported)")
                continue
            study = load_study(path)
            print(f"{name:24s} {len(study.cells()):6d} cells  {study.mode:8s} {study.description}")
        except StudyError as exc:
            print(f"{name:24s}  invalid: {exc}")
    return 0
