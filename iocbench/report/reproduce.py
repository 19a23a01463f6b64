"""The paper reproduction: run every study of a profile, then build the HTML report.

A study belongs to the reproduction of profile P when it is a shipped study named ``*_P`` with a
``[report]`` table (its section: role, order, title, figures, claims, table). Profiles: ``quick``
(few seeds, small grids: minutes on 2 cores) and ``full`` (the paper's grids, several seeds). Adding a
study to the report is adding such a file (plus, if new, a figure and a claim function registered by
name). Runs resume: rerunning computes only missing cells.
"""

from __future__ import annotations

import time
from pathlib import Path

from iocbench.study import load_study, run_study, study_results
from iocbench.study.spec import shipped

PROFILES = ("quick", "full")
DEFAULT_OUT = Path("reports/output/report.html")
#: committed reference results of the quick profile (compacted study tables + MANIFEST.sha256)
REFERENCE_ROOT = Path(__file__).resolve().parents[2] / "results" / "reference" / "quick"


def report_studies(profile: str) -> list:
    """The studies of the profile's reproduction, in report order."""
    if profile not in PROFILES:
        raise ValueError(f"--profile {profile!r}: choose one of {list(PROFILES)}")
    studies = [load_study(path) for name, path in shipped().items() if name.endswith(f"_{profile}")]
    studies = [s for s in studies if s.report]
    return sorted(studies, key=lambda s: (s.report["order"], s.name))


def study_names(profile: str) -> dict[str, str]:
    """{role: shipped study name} for the profile."""
    return {s.report["role"]: s.name for s in report_studies(profile)}


def claim_specs(profile: str) -> dict[str, list[str]]:
    """{role: [claim names]} of the profile's studies, in report order."""
    return {s.report["role"]: list(s.report["claims"]) for s in report_studies(profile)}


def load_frames(profile: str, root=None, reference: bool = False) -> dict:
    """{role: results DataFrame} of the stored results of every study of the profile.

    ``reference``: take every stored row (committed reference results were made by an earlier code
    version, so their content keys differ from the current code's), not only the current keys.
    """
    return {s.report["role"]: study_results(s, root, all_rows=reference) for s in report_studies(profile)}


def run_all(
    profile: str,
    workers=None,
    scheduler=None,
    cell_timeout=None,
    retry_failed=False,
    force=False,
    root=None,
    progress=True,
) -> dict:
    """Run every study of the profile; returns {role: run summary}."""
    out = {}
    for study in report_studies(profile):
        out[study.report["role"]] = run_study(
            study,
            workers=workers,
            scheduler=scheduler,
            cell_timeout=cell_timeout,
            retry_failed=retry_failed,
            force=force,
            root=root,
            progress=progress,
        )
    return out


def build(profile: str = "quick", out=DEFAULT_OUT, root=None, extra_provenance=None, reference: bool = False) -> Path:
    """Build the report from stored results (nothing is run); see :func:`load_frames` for ``reference``."""
    from iocbench.report.html import build_report
    from iocbench.report.performance import performance_section

    studies = report_studies(profile)
    frames = load_frames(profile, root, reference)
    perf = performance_section(frames)
    extra = {"profile": profile, **(extra_provenance or {})}
    return build_report(frames, Path(out), perf=perf, extra_provenance=extra, studies=studies)


def reproduce_runs(
    profile: str = "quick",
    out=DEFAULT_OUT,
    workers=None,
    scheduler=None,
    cell_timeout=None,
    retry_failed=False,
    force=False,
    root=None,
    progress=True,
) -> tuple[Path, dict]:
    """Run every study of ``profile`` (resuming), then write the report; returns
    (report path, {role: run summary})."""
    t0 = time.perf_counter()
    runs = run_all(profile, workers, scheduler, cell_timeout, retry_failed, force, root, progress)
    wall = time.perf_counter() - t0
    path = build(
        profile, out, root, {"reproduction wall time [s] (this invocation, incl. resumed cells)": f"{wall:.0f}"}
    )
    return path, runs


def reproduce(
    profile: str = "quick",
    out=DEFAULT_OUT,
    workers=None,
    scheduler=None,
    cell_timeout=None,
    retry_failed=False,
    force=False,
    root=None,
    progress=True,
) -> Path:
    """Run every study of ``profile`` (resuming), then write the report; returns its path."""
    return reproduce_runs(profile, out, workers, scheduler, cell_timeout, retry_failed, force, root, progress)[0]
