"""The paper reproduction: run one study per paper figure, then build the HTML report.

Profiles: ``quick`` (few seeds, small grids: minutes on 2 cores) and ``full`` (the paper's grids,
several seeds). Each role maps to a shipped study file ``iocbench/studies/<STEMS[role]>_<profile>.toml``:
``paper_<role>`` for the paper's figures, ``beyond_noise`` for observation noise and data amount.
Runs resume: rerunning computes only missing cells.
"""

from __future__ import annotations

import time
from pathlib import Path

from iocbench.study import load_study, run_study, study_results

ROLES = ("compare", "sliding", "E", "transfer", "solvers", "scaling", "noise")
#: study file stem per role (``<stem>_<profile>.toml``): one per paper figure, plus studies beyond it
STEMS = {**{role: f"paper_{role}" for role in ROLES}, "noise": "beyond_noise"}
PROFILES = ("quick", "full")
DEFAULT_OUT = Path("reports/output/report.html")
#: committed reference results of the quick profile (compacted study tables + MANIFEST.sha256)
REFERENCE_ROOT = Path(__file__).resolve().parents[2] / "results" / "reference" / "quick"


def study_names(profile: str) -> dict[str, str]:
    """{role: shipped study name} for the profile."""
    if profile not in PROFILES:
        raise ValueError(f"--profile {profile!r}: choose one of {list(PROFILES)}")
    return {role: f"{STEMS[role]}_{profile}" for role in ROLES}


def load_frames(profile: str, root=None, reference: bool = False) -> dict:
    """{role: results DataFrame} of the stored results of every paper study of the profile.

    ``reference``: take every stored row (committed reference results were made by an earlier code
    version, so their content keys differ from the current code's), not only the current keys.
    """
    return {
        role: study_results(load_study(name), root, all_rows=reference) for role, name in study_names(profile).items()
    }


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
    """Run every paper study of the profile; returns {role: run summary}."""
    out = {}
    for role, name in study_names(profile).items():
        out[role] = run_study(
            load_study(name),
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

    frames = load_frames(profile, root, reference)
    perf = performance_section(frames)
    extra = {"profile": profile, **(extra_provenance or {})}
    return build_report(frames, Path(out), perf=perf, extra_provenance=extra)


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
    """Run every paper study of ``profile`` (resuming), then write the report; returns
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
    """Run every paper study of ``profile`` (resuming), then write the report; returns its path."""
    return reproduce_runs(profile, out, workers, scheduler, cell_timeout, retry_failed, force, root, progress)[0]
