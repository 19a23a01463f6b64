"""``iocbench reproduce`` (run every paper study, then the report) and ``iocbench report``."""

from __future__ import annotations

import sys


def _common(p):
    p.add_argument("--profile", default="quick", help="quick (minutes) or full (the paper's grids)")
    p.add_argument("--out", default="reports/output/report.html", help="HTML file to write")
    p.add_argument("--results", default=None, help="results root (default results/runs or $IOCBENCH_RESULTS)")


def register(sub):
    p = sub.add_parser("reproduce", help="run every paper study (resuming) and write the HTML report")
    _common(p)
    p.add_argument("--workers", type=int, default=None, help="local worker processes (0 = serial)")
    p.add_argument("--scheduler", default=None, help="Dask scheduler address tcp://HOST:PORT")
    p.add_argument("--cell-timeout", type=float, default=None, help="seconds before a cell is killed")
    p.add_argument("--retry-failed", action="store_true")
    p.add_argument("--force", action="store_true")
    p.set_defaults(func=_reproduce)
    p = sub.add_parser("report", help="write the HTML report from stored results (runs nothing)")
    _common(p)
    p.add_argument(
        "--reference",
        action="store_true",
        help="build it from the committed reference results (results/reference/PROFILE; PROFILE defaults "
        "to the reference profile, full)",
    )
    p.set_defaults(func=_report, profile=None)  # None: quick, or the reference profile with --reference
    p = sub.add_parser("reference", help="store the current paper results as the committed reference")
    p.add_argument("--profile", default="full", help="profile to store (the committed reference is full)")
    p.add_argument("--results", default=None, help="results root the studies were run into")
    p.add_argument("--to", default=None, help="reference directory (default results/reference/PROFILE)")
    p.add_argument(
        "--figures",
        default="reports/figures",
        help="where to copy the README's figures from the reference report ('' = don't)",
    )
    p.add_argument(
        "--readme",
        default="README.md",
        help="README whose claims table (between its markers) is rewritten ('' = don't)",
    )
    p.set_defaults(func=_reference)


def _reproduce(args) -> int:
    from iocbench.commands.studies import failed_exit_code
    from iocbench.report.reproduce import reproduce_runs

    path, runs = reproduce_runs(
        args.profile,
        args.out,
        args.results,
        workers=args.workers,
        scheduler=args.scheduler,
        cell_timeout=args.cell_timeout,
        retry_failed=args.retry_failed,
        force=args.force,
    )
    print(f"report: {path}", file=sys.stderr)
    return failed_exit_code(*runs.values())


def _report(args) -> int:
    from iocbench.report.reproduce import build

    if args.reference:
        from iocbench.report.reference import REFERENCE_PROFILE, reference_root

        profile = args.profile or REFERENCE_PROFILE
        path = build(profile, args.out, args.results or reference_root(profile), reference=True)
        print(f"report of the {profile} profile's committed reference results", file=sys.stderr)
    else:
        from iocbench.report.reproduce import load_frames

        args.profile = args.profile or "quick"

        missing = [role for role, df in load_frames(args.profile, args.results).items() if df.empty]
        if missing:
            print(
                f"iocbench report: no stored results of the current code for {', '.join(missing)} "
                f"({args.profile} profile); those parts say 'no data'. Run `iocbench reproduce "
                f"--profile {args.profile}` first, or `iocbench report --reference` for the committed "
                "reference results.",
                file=sys.stderr,
            )
        path = build(args.profile, args.out, args.results)
    print(f"report: {path}", file=sys.stderr)
    return 0


def _reference(args) -> int:
    from pathlib import Path

    from iocbench.report.reference import reference_root, save_reference

    to = Path(args.to) if args.to else reference_root(args.profile)
    print(f"manifest: {save_reference(args.profile, to, args.results)}", file=sys.stderr)
    if args.figures:
        from iocbench.report.reference import readme_figures

        for path in readme_figures(args.profile, to, Path(args.figures)):
            print(f"figure: {path}", file=sys.stderr)
    if args.readme:
        from iocbench.report.reference import claims_block, update_readme

        done = update_readme(Path(args.readme), claims_block(args.profile, to))
        print(f"README claims table: {'updated' if done else 'markers not found'} in {args.readme}", file=sys.stderr)
    return 0
