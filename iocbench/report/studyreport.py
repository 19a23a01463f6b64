"""The report of any studies (shipped names or TOML paths): a leaderboard per study, its figures and
result table; no paper claims unless a study is one of the paper reproduction's.

A study without a ``[report]`` table gets one section: role = its name, the figures of
:data:`DEFAULT_FIGURES` (each metric against each grid axis it varies, per method setting; estimated vs
true Theta(t) of a representative cell per method setting) beside the leaderboard's, a result table by
system, profile, the grid axes it varies and method (one row per method setting). A user's
``[report]`` table that names no figures gets the same figures. The claims of a
study that is not the paper's are kept only when its file names them by path (``file.py:function``,
the user's own checks); registered claim names are the paper's and are dropped.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Any

from iocbench.report.leaderboard import CELL_AXES

#: the figures of a study whose file names none (:mod:`iocbench.report.figures.grid`)
DEFAULT_FIGURES = ["grid_axes", "theta_cells"]


def is_paper_study(study) -> bool:
    """A shipped study with a ``[report]`` table: its registered claims are kept (one of a profile's
    reproduction unless the table says ``reproduction = false``)."""
    from iocbench.study.spec import shipped

    return bool(study.report) and shipped().get(study.name) == study.path


def report_study(study, roles_taken: set):
    """``study`` with the ``[report]`` table the study report uses (unique role; see module docstring)."""
    default: dict[str, Any] = {"order": 100, "figures": [], "claims": [], "table": []}
    rep = dict(study.report) if study.report else default
    role = rep.get("role") or study.name
    while role in roles_taken:
        role += "_"
    roles_taken.add(role)
    rep["role"] = role
    if not is_paper_study(study):
        rep["claims"] = [c for c in rep.get("claims", []) if ":" in c]
        if not rep.get("figures"):
            rep["figures"] = list(DEFAULT_FIGURES)
    if not rep.get("table"):
        flat = [n for names, points in study.axes if len(points) > 1 for n in names]
        rep["table"] = ["system", "profile", *[a for a in CELL_AXES if a in flat and a not in ("system", "profile")],
                        "method"]  # fmt: skip
    return dataclasses.replace(study, report=rep)


def build_studies(
    studies: list, out, root=None, progress=None, summary: dict | None = None, cache: bool = True
) -> Path:
    """Write the report of ``studies`` (Study objects) from their stored results under ``root``."""
    from iocbench.report.html import build_report
    from iocbench.study import study_results

    t0 = time.perf_counter()
    if progress is not None:
        print("building the report (leaderboards, figures, tables) ...", file=progress, flush=True)
    taken: set = set()
    shown = [report_study(s, taken) for s in studies]
    frames = {s.report["role"]: study_results(s, root) for s in shown}
    paper = all(is_paper_study(s) for s in studies)
    names = ", ".join(s.name for s in studies)
    path = build_report(
        frames,
        Path(out),
        extra_provenance={"profile": "-", "studies": names},
        title=f"iocbench report: {names}",
        studies=shown,
        summary=summary,
        paper=False,
        leaderboards=[s.report["role"] for s in shown],
        progress=progress,
        cache=cache,
    )
    if summary is not None:
        summary["paper_studies"] = paper
    if progress is not None:
        print(f"report built in {time.perf_counter() - t0:.1f} s", file=progress, flush=True)
    return path
