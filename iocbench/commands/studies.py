"""CLI of the studies layer: ``iocbench run``, ``iocbench results``, ``iocbench studies``.

    iocbench run STUDY [--workers N | --scheduler tcp://HOST:PORT] [--cell-timeout S]
                       [--retry-failed] [--force] [--dry-run] [--results DIR] [--quiet]
    iocbench results STUDY [--csv PATH] [--all] [--compact] [--results DIR]
    iocbench studies

STUDY is a shipped study name (``iocbench studies``) or a path to a TOML file.
"""

from __future__ import annotations

import sys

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
    "fit_wall_s",
]


def register(sub) -> None:
    p = sub.add_parser(
        "run",
        help="run a study (resumes: only cells without a stored result)",
        description="Run the cells of a study that have no stored result. Exit status: "
        "0 every cell ok or skipped, 2 bad input, 3 some cells failed or "
        "timed out (their rows and reasons are stored).",
    )
    p.add_argument("study", help="shipped study name or path/to/study.toml")
    g = p.add_mutually_exclusive_group()
    g.add_argument(
        "--workers",
        type=int,
        default=None,
        help="local worker processes (default: all cores); 0 = serial in this process "
        "(debugging: no timeout, a crash stops the run)",
    )
    g.add_argument("--scheduler", metavar="ADDR", help="run on a Dask distributed scheduler, tcp://HOST:PORT")
    p.add_argument(
        "--cell-timeout",
        type=float,
        default=None,
        metavar="S",
        help="kill a cell's process after S seconds (recorded as 'timeout'); default: none",
    )
    p.add_argument("--retry-failed", action="store_true", help="also rerun cells stored as failed/timeout")
    p.add_argument("--force", action="store_true", help="rerun every cell")
    p.add_argument("--dry-run", action="store_true", help="print the expanded grid and its size; run nothing")
    p.add_argument("--results", metavar="DIR", default=None, help="results root (default results/runs)")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("results", help="table of a study's stored results")
    p.add_argument("study", help="shipped study name or path/to/study.toml")
    p.add_argument("--csv", metavar="PATH", help="write the full table (all columns) as CSV")
    p.add_argument("--all", action="store_true", help="include stale rows (old code or removed cells)")
    p.add_argument("--compact", action="store_true", help="merge the per-cell files into one table.parquet")
    p.add_argument("--results", metavar="DIR", default=None, help="results root (default results/runs)")
    p.set_defaults(func=cmd_results)

    p = sub.add_parser("studies", help="list the shipped studies with their grid sizes")
    p.set_defaults(func=cmd_studies)


def cmd_run(args) -> int:
    from iocbench.study.runner import plan, run_study
    from iocbench.study.spec import load_study
    from iocbench.study.store import Store

    study = load_study(args.study)
    if args.dry_run:
        import pandas as pd

        cells, todo, stored = plan(study, Store(study.name, args.results), args.retry_failed, args.force)
        run = {c["key"] for c in todo}
        cols = [
            "system",
            "profile",
            "Ts",
            "N",
            "D_train",
            "D_val",
            "D_test",
            "noise",
            "seed",
            "method_label",
            "method_params",
            "evaluate",
        ]
        df = pd.DataFrame(
            [{**{k: c[k] for k in cols}, "stored": stored.get(c["key"], "-"), "run": c["key"] in run} for c in cells]
        )
        with pd.option_context("display.max_rows", None, "display.width", 200, "display.max_colwidth", 40):
            print(df.to_string())
        print(
            f"{study.name}: {len(cells)} cells ({study.mode}), {len(todo)} would run, "
            f"{len(cells) - len(todo)} already stored"
        )
        return 0
    summary = run_study(
        study,
        workers=args.workers,
        scheduler=args.scheduler,
        cell_timeout=args.cell_timeout,
        retry_failed=args.retry_failed,
        force=args.force,
        root=args.results,
        progress=not args.quiet,
    )
    return failed_exit_code(summary)


#: exit status of ``run`` / ``reproduce`` when the study finished but some cells failed or timed out
EXIT_CELLS_FAILED = 3


def failed_exit_code(*summaries) -> int:
    """0, or EXIT_CELLS_FAILED (with a line on stderr) when any summary counts failed/timeout cells."""
    bad = sum(s["counts"].get("failed", 0) + s["counts"].get("timeout", 0) for s in summaries)
    if bad:
        print(
            f"iocbench: {bad} cell(s) failed or timed out (stored with their reason; "
            f"rerun with --retry-failed); exit status {EXIT_CELLS_FAILED}",
            file=sys.stderr,
        )
        return EXIT_CELLS_FAILED
    return 0


def cmd_results(args) -> int:
    import pandas as pd

    from iocbench.study.spec import load_study
    from iocbench.study.store import Store, study_results

    study = load_study(args.study)
    if args.compact:
        print(f"compacted into {Store(study.name, args.results).compact()}", file=sys.stderr)
    df = study_results(study, args.results, all_rows=args.all)
    if args.csv:
        df.to_csv(args.csv, index=False)
        print(f"wrote {len(df)} rows to {args.csv}", file=sys.stderr)
    if df.empty:
        print(f"{study.name}: no stored results under {Store(study.name, args.results).dir}")
        return 0
    with pd.option_context("display.max_rows", None, "display.width", 250, "display.precision", 4):
        varied = [c for c in df.columns if c.startswith("param_") and df[c].astype(str).nunique() > 1]
        shown = [c for c in SHOW if c in df.columns]
        shown[shown.index("method_label") + 1 : shown.index("method_label") + 1] = varied
        print(df[shown].to_string(index=False))
    counts = df.drop_duplicates("key")["status"].value_counts().to_dict()
    n_cells = len(study.cells())
    print(f"{study.name}: {df['key'].nunique()} of {n_cells} cells stored, {len(df)} rows; {counts}")
    return 0


def cmd_studies(args) -> int:
    from iocbench.study.spec import StudyError, load_study, shipped

    for name, path in shipped().items():
        try:
            study = load_study(path)
            print(f"{name:24s} {len(study.cells()):6d} cells  {study.mode:8s} {study.description}")
        except StudyError as exc:
            print(f"{name:24s}  invalid: {exc}")
    return 0
