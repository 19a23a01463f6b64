"""``iocbench reproduce`` (run every paper study, then the report) and ``iocbench report``.

The report and its figures are built in a hidden staging directory next to ``--out`` and moved into
place only when complete, so a failed build (a full disk, a bad path) leaves no partial HTML, no
``*.tmp`` and no empty ``figures/`` directory behind; an old report stays as it was.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import sys
import tempfile
from pathlib import Path
from typing import Any

from iocbench.commands import _args
from iocbench.commands._args import help_texts
from iocbench.core import limits


def _check_out(out, creatable=()) -> list[Path]:
    """ValueError naming ``--out`` unless a report can be written there; the missing directories.

    A missing folder is made only for the default ``reports/output`` (absent in a fresh clone) and for
    the folders in ``creatable`` (``reproduce``'s results root, which the run creates anyway).
    """
    out = Path(out)
    if out.suffix.lower() not in (".html", ".htm"):
        raise ValueError(f"--out {str(out)!r}: the report is written as .html")
    if out.is_dir():
        raise ValueError(f"--out {str(out)!r}: is a directory")
    created = []
    parent = out.parent
    while not parent.exists():
        created.append(parent)
        parent = parent.parent
    if not parent.is_dir():
        raise ValueError(f"--out {str(out)!r}: {str(parent)!r} is not a directory")
    allowed = {Path(DEFAULT_OUT).parent.absolute(), *(Path(c).absolute() for c in creatable)}
    if created and out.parent.absolute() not in allowed:
        # only the default folder (git-ignored, absent in a fresh clone) is made here; a user's --out
        # must name an existing folder, as for demos / fit / plot, so a typo never leaves folders behind
        raise ValueError(f"--out {str(out)!r}: directory {str(out.parent)!r} does not exist")
    return created


@contextlib.contextmanager
def staged_report(out, moved: list[str] | None = None, creatable=()):
    """Yield a path to build the report at; on success move it and its ``figures/`` next to ``out``
    (the figure file names are appended to ``moved``).

    ``out``'s directory is created if missing (the default ``reports/output`` is git-ignored) and
    removed again if the build fails and it was created here.
    """
    out = Path(out)
    created = _check_out(out, creatable)
    out.parent.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.stage."))
    try:
        with _args.writing(out):
            yield stage / out.name
        figs = stage / "figures"
        if figs.is_dir() and any(figs.iterdir()):
            (out.parent / "figures").mkdir(exist_ok=True)
            for f in sorted(figs.iterdir()):
                os.replace(f, out.parent / "figures" / f.name)
                if moved is not None:
                    moved.append(f.name)
        os.replace(stage / out.name, out)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
        if not out.exists():
            for d in created:  # innermost first
                with contextlib.suppress(OSError):
                    d.rmdir()


#: per subcommand: (one-paragraph description, examples)
HELP = {
    "reproduce": (
        (
            "Run every study of the paper reproduction for a profile (quick: minutes on 2 cores; full: "
            "the paper's grids with several seeds), resuming from stored results, then write the "
            "self-contained HTML report (figures inlined; opens from disk with no network) and print "
            "where it is and how many of the paper's claims hold."
        ),
        [
            "iocbench reproduce",
            "iocbench reproduce --profile full --workers 4 --cell-timeout 900",
            "iocbench reproduce --results /tmp/rq --out /tmp/rq/report.html",
        ],
    ),
    "report": (
        (
            "Write the HTML report from stored results without running anything. With STUDY (shipped names "
            "or TOML paths): a leaderboard per study (mean ranks with bootstrap intervals, medians and IQRs, "
            "wins/ties/losses, Friedman test, critical-difference diagram, performance profiles), the "
            "study's figures and result table; no paper claims. Without STUDY: the paper reproduction of "
            "--profile (the paper's claims with their verdicts, every figure, result tables, performance, "
            "methods, systems, protocol and provenance). Parts without results say 'no data'. --reference "
            "builds the paper reproduction from the reference results shipped with iocbench (default "
            "profile full) into reports/output/reference.html. Unchanged figures are reused from the cache "
            "($IOCBENCH_CACHE_DIR, empty turns it off)."
        ),
        [
            "iocbench report my_study.toml --results runs --out my_study.html",
            "iocbench report",
            "iocbench report --reference",
            "iocbench report --profile full --results /data/runs",
        ],
    ),
    "reference": (
        (
            "Store the current results of the paper studies as the committed reference (compacted tables "
            "and a checksum manifest), copy the README's figures from its report and rewrite the claims "
            "table between its markers in docs/claims.md (the documentation's claims page). For maintainers, "
            "after `iocbench reproduce`. A study whose results are missing for some cells (never run, or run "
            "at other code) is refused."
        ),
        [
            "iocbench reference --profile quick",
            "iocbench reference --results /tmp/rq --figures '' --readme ''",
            "iocbench reference --results /tmp/rf --studies robotics_full",
        ],
    ),
}


DEFAULT_OUT = "reports/output/report.html"
REFERENCE_OUT = "reports/output/reference.html"


def _common(p, out_help: str = f"HTML file to write (default {DEFAULT_OUT})"):
    out_help += "; its folder must exist, but for the default's (and reproduce's results root)"
    p.add_argument("--profile", default="quick", help="quick (minutes, default) or full (the paper's grids)")
    p.add_argument("--out", default=DEFAULT_OUT, help=out_help)
    p.add_argument("--results", default=None, help="results root (default results/runs or $IOCBENCH_RESULTS)")


def register(sub):
    p = sub.add_parser(
        "reproduce", help="run every paper study (resuming) and write the HTML report", **help_texts(HELP, "reproduce")
    )
    _common(p)
    _args.add_bounded(p, "--workers", int, 0, limits.MAX_WORKERS, default=None, help="local workers (0 = serial)")
    p.add_argument("--scheduler", default=None, help="Dask scheduler address tcp://HOST:PORT")
    _args.add_bounded(
        p, "--cell-timeout", float, 0, limits.MAX_TIMEOUT, True, default=None, help="seconds before a cell is killed"
    )
    p.add_argument("--retry-failed", action="store_true", help="also rerun cells stored as failed or timed out")
    p.add_argument("--force", action="store_true", help="rerun every cell, even those with a stored result")
    p.set_defaults(func=_reproduce)
    p = sub.add_parser(
        "report", help="write the HTML report from stored results (runs nothing)", **help_texts(HELP, "report")
    )
    p.add_argument(
        "studies",
        nargs="*",
        metavar="STUDY",
        help="shipped study names or paths to study TOML files (default: the paper reproduction)",
    )
    _common(
        p,
        f"HTML file to write (default {DEFAULT_OUT}; with --reference {REFERENCE_OUT}; with STUDY "
        "reports/output/STUDY.html)",
    )
    p.add_argument(
        "--reference",
        action="store_true",
        help="build the paper reproduction from the committed reference results (results/reference/PROFILE; "
        "PROFILE defaults to the reference profile, full)",
    )
    p.add_argument("--no-cache", action="store_true", help="redraw every figure (ignore the figure cache)")
    p.set_defaults(func=_report, profile=None, out=None)  # None: see the --out help
    p = sub.add_parser(
        "reference", help="store the current paper results as the committed reference", **help_texts(HELP, "reference")
    )
    p.add_argument("--profile", default="full", help="profile to store (the committed reference is full)")
    p.add_argument("--results", default=None, help="results root the studies were run into")
    p.add_argument("--to", default=None, help="reference directory (default results/reference/PROFILE)")
    p.add_argument(
        "--studies",
        nargs="+",
        default=None,
        metavar="STUDY",
        help="store only these studies' tables and keep the others' committed ones (default: every study)",
    )
    p.add_argument(
        "--figures",
        default="reports/figures",
        help="where to copy the README's figures from the reference report ('' = don't)",
    )
    p.add_argument(
        "--readme",
        default="docs/claims.md",
        help="page whose claims table (between its markers) is rewritten (default docs/claims.md; '' = don't)",
    )
    p.set_defaults(func=_reference)


def _reproduce(args) -> int:
    import time

    from iocbench.commands.studies import failed_exit_code
    from iocbench.report.reproduce import build, run_all
    from iocbench.report.studies import reference_root
    from iocbench.study.store import default_root

    root = Path(args.results) if args.results else default_root()
    _check_out(args.out, [root])  # before any cell runs; the results root may hold the report
    t0 = time.perf_counter()
    runs = run_all(args.profile, _args.run_options(args))
    extra = {"reproduction wall time [s] (this invocation, incl. resumed cells)": f"{time.perf_counter() - t0:.0f}"}
    summary: dict[str, Any] = {}
    with staged_report(args.out, creatable=[root]) as staged:
        build(args.profile, staged, args.results, extra, summary=summary, progress=sys.stderr)
    _where(args.out, summary)
    _versions_note(reference_root(args.profile), f"the committed {args.profile} reference")
    return failed_exit_code(*runs.values())


def _versions_note(ref_root, what: str) -> None:
    """One line when the installed numeric stack differs from the one that computed the reference."""
    from iocbench.report.refversions import reference_mismatch

    line = reference_mismatch(ref_root, what)
    if line:
        print(line, file=sys.stderr)


def _where(path, summary: dict) -> None:
    """The end-of-run message: where the report is (absolute path and file:// URL), the verdicts, and last
    the outcome: PASS or FAIL first (a quick run: whether every verdict is the committed quick reference's),
    then the counts, then what each "no data" verdict lacks."""
    from pathlib import Path

    path = Path(path).resolve()
    print(f"report: {path}\nopen it: {path.as_uri()}", file=sys.stderr)
    for line in outcome_lines(summary):
        print(line, file=sys.stderr)


def outcome_lines(summary: dict) -> list[str]:
    """The lines :func:`_where` ends with (see there); the last says PASS/FAIL first when the build was
    compared with the committed quick reference, else starts with the claim counts."""
    from iocbench.core.plaintext import printable

    lines = []
    for item in summary.get("no_data") or []:
        lines.append(f'no data: "{printable(item["claim"])}": {printable(item["why"] or "no rows decide it")}')
    # the summary may come from a page-cache record: never printed raw
    counts = f"claims: {printable(summary['line'])}" if summary.get("line") else ""
    differ = summary.get("reference_differs")
    if differ is None:
        if counts:
            lines.append(counts)
        return lines
    differ = printable(differ, 40)
    verdict = "PASS" if differ == "0" else "FAIL"
    tail = f"; {counts}" if counts else ""
    n_none = len(summary.get("no_data") or [])
    note = f" ({n_none} 'no data': see the lines above)" if n_none else ""
    lines.append(f"{verdict}: {differ} verdict(s) differ from the committed quick reference's{tail}{note}")
    return lines


def _study_report(args) -> int:
    from iocbench.core.plaintext import printable
    from iocbench.report import pagecache

    if args.reference or args.profile:
        flag = "--reference" if args.reference else "--profile"
        raise ValueError(f"{flag}: only for the paper reproduction (without STUDY); got STUDY {args.studies}")
    page = None
    if not args.no_cache:  # an unchanged report is reused before anything heavy is imported
        with contextlib.suppress(pagecache.Unknown, OSError):
            names = args.out or f"reports/output/{'+'.join(pagecache.study_names(args.studies))}.html"
            _check_out(names)
            page = pagecache.Page(args.studies, args.results, Path(names))
            same = page.unchanged()
            if same is not None:
                print(
                    f"report unchanged: its studies, results, code and environment are those of the build of "
                    f"{printable(same['built'], 60)} (--no-cache rebuilds it)",
                    file=sys.stderr,
                )
                _where(page.out, same["summary"])
                return 0
    from iocbench.report.studyreport import build_studies
    from iocbench.report.tables import now_utc
    from iocbench.study.spec import load_study

    studies = [load_study(spec) for spec in args.studies]
    args.out = args.out or f"reports/output/{'+'.join(s.name for s in studies)}.html"
    _check_out(args.out)
    summary: dict[str, Any] = {}
    figures: list[str] = []
    with staged_report(args.out, figures) as staged:
        build_studies(studies, staged, args.results, progress=sys.stderr, summary=summary, cache=not args.no_cache)
    if page is not None and page.out == Path(args.out):
        page.record(figures, summary, now_utc())
    _where(args.out, summary)
    return 0


def _report(args) -> int:
    if args.studies:
        return _study_report(args)
    from pathlib import Path

    from iocbench.report.reproduce import build

    args.out = args.out or (REFERENCE_OUT if args.reference else DEFAULT_OUT)
    _check_out(args.out)
    summary: dict[str, Any] = {}
    if args.reference:
        from iocbench.report.studies import REFERENCE_PROFILE, reference_root

        profile = args.profile or REFERENCE_PROFILE
        root = Path(args.results) if args.results else reference_root(profile)
        if not (root / "MANIFEST.sha256").is_file():
            raise FileNotFoundError(
                f"no reference results at {root} (neither a checkout's results/reference/{profile} nor an "
                "installed copy); pass --results DIR"
            )
        with staged_report(args.out) as staged:
            build(profile, staged, root, reference=True, summary=summary, progress=sys.stderr, cache=not args.no_cache)
        print(f"report of the {profile} profile's committed reference results", file=sys.stderr)
        _versions_note(
            root, f"the {profile} reference at {root}" if args.results else f"the committed {profile} reference"
        )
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
        with staged_report(args.out) as staged:
            build(args.profile, staged, args.results, summary=summary, progress=sys.stderr, cache=not args.no_cache)
    _where(args.out, summary)
    return 0


def _reference(args) -> int:
    from pathlib import Path

    from iocbench.report.reference import reference_root, save_reference

    to = Path(args.to) if args.to else reference_root(args.profile)
    print(f"manifest: {save_reference(args.profile, to, args.results, args.studies)}", file=sys.stderr)
    if args.figures:
        from iocbench.report.reference import readme_figures

        for path in readme_figures(args.profile, to, Path(args.figures)):
            print(f"figure: {path}", file=sys.stderr)
    if args.readme:
        from iocbench.report.reference import claims_block, update_readme

        done = update_readme(Path(args.readme), claims_block(args.profile, to))
        print(f"claims table: {'updated' if done else 'markers not found'} in {args.readme}", file=sys.stderr)
    return 0
