"""The paper reproduction: run every study of a profile (:mod:`iocbench.report.studies`), then build
the HTML report. Adding a study to the report is adding such a study file (plus, if new, a figure
and a claim function registered by name). Runs resume: rerunning computes only missing cells.
"""

from __future__ import annotations

import time
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING

from iocbench.report.studies import (  # noqa: F401 - re-exported for the commands
    PROFILES,
    REFERENCE_ROOT,
    claim_specs,
    load_frames,
    reference_root,
    report_studies,
    study_names,
)

if TYPE_CHECKING:
    from iocbench.study.cellspec import RunOptions

DEFAULT_OUT = Path("reports/output/report.html")

#: the banner of a quick-profile report
SMOKE = (
    "The quick profile runs one seed per cell on small grids, to check that everything works in minutes: "
    "intervals collapse to a point and a paired verdict cannot be significant, so many claims read "
    "'partly'. Its verdicts are compared below with the committed quick reference's. The paper's claims "
    "are decided by the full profile (iocbench reproduce --profile full, or iocbench report --reference)."
)


def reference_claims(root):
    """The paper claims of the committed reference results under ``root`` (cached like the figures)."""
    import pandas as pd

    from iocbench.report.cache import ReportCache
    from iocbench.report.claims import paper_claims
    from iocbench.report.html import _jsonable

    frames = load_frames("quick", root, reference=True)
    rows = ReportCache(frames).value("reference_claims", lambda: _jsonable(paper_claims(frames).to_dict("records")))
    return pd.DataFrame(rows)


def run_all(profile: str, options: RunOptions | None = None) -> dict:
    """Run every study of the profile as one stream of cells (:func:`~iocbench.study.runner.run_studies`,
    :class:`RunOptions`); returns {role: run summary}."""
    from iocbench.study.runner import run_studies  # the runner and its backends: only when running

    studies = report_studies(profile)
    return {s.report["role"]: run for s, run in zip(studies, run_studies(studies, options))}


def build(
    profile: str = "quick",
    out=DEFAULT_OUT,
    root=None,
    extra_provenance=None,
    reference: bool = False,
    summary: dict | None = None,
    progress=None,
    cache: bool = True,
) -> Path:
    """Build the report from stored results (nothing is run); see :func:`load_frames` for ``reference``.

    ``summary``: a dict filled with the verdict counts (see :func:`iocbench.report.html.build_report`);
    ``progress``: a stream (e.g. sys.stderr) told when the build starts, about every figure and when it
    ends, or None; ``cache``: reuse unchanged figures (:mod:`iocbench.report.cache`)."""
    from iocbench.report.html import build_report
    from iocbench.report.perf.section import performance_section

    t0 = time.perf_counter()
    if progress is not None:
        print("building the report (figures, claims, tables) ...", file=progress, flush=True)
    studies = report_studies(profile)
    frames = load_frames(profile, root, reference)
    perf = performance_section(frames)
    extra = {"profile": profile, **(extra_provenance or {})}
    banner = {"title": "Smoke run.", "text": SMOKE} if profile == "quick" else None
    ref = None
    if profile == "quick" and not reference and (reference_root("quick") / "MANIFEST.sha256").is_file():
        ref = partial(reference_claims, reference_root("quick"))  # computed while the figures are drawn
    path = build_report(frames, Path(out), perf=perf, extra_provenance=extra, studies=studies, summary=summary,
                        progress=progress, cache=cache, banner=banner, reference_claims=ref)  # fmt: skip
    if progress is not None:
        print(f"report built in {time.perf_counter() - t0:.1f} s", file=progress, flush=True)
    return path


def reproduce_runs(
    profile: str = "quick",
    out: str | Path = DEFAULT_OUT,
    options: RunOptions | None = None,
    summary: dict | None = None,
) -> tuple[Path, dict]:
    """Run every study of ``profile`` (resuming; :class:`RunOptions`), then write the report; returns
    (report path, {role: run summary}). ``summary``: filled with the report's verdict counts."""
    import sys

    from iocbench.study.cellspec import RunOptions

    options = options or RunOptions()
    t0 = time.perf_counter()
    runs = run_all(profile, options)
    wall = time.perf_counter() - t0
    path = build(
        profile,
        out,
        options.root,
        {"reproduction wall time [s] (this invocation, incl. resumed cells)": f"{wall:.0f}"},
        summary=summary,
        progress=sys.stderr if options.progress else None,
    )
    return path, runs


def reproduce(profile: str = "quick", out: str | Path = DEFAULT_OUT, options: RunOptions | None = None) -> Path:
    """Run every study of ``profile`` (resuming), then write the report; returns its path."""
    return reproduce_runs(profile, out, options)[0]
