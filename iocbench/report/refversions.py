"""The numeric stack a committed reference was computed with, against the installed one.

Each reference folder (``results/reference/<profile>/``) holds ``versions.json``: ``{"casadi": "3.8.2",
"numpy": "2.4.6", ...}``, the versions of :data:`NUMERIC_STACK` that computed its cells (written by
``iocbench reference``). The reproduction and ``iocbench report --reference`` compare their verdicts with
that reference; on another numpy or CasADi the last digits, and so a verdict on a threshold, may differ,
which :func:`mismatch_line` says in one line.
"""

from __future__ import annotations

import json
from importlib import metadata
from pathlib import Path

VERSIONS = "versions.json"
#: the packages whose release can move a reference's numbers (solver, linear algebra, tables)
NUMERIC_STACK = ("casadi", "numpy", "scipy", "pandas")


def installed_versions() -> dict[str, str]:
    """{package: installed version} of :data:`NUMERIC_STACK` (from the installed metadata; no import)."""
    out = {}
    for name in NUMERIC_STACK:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def recorded_versions(ref_root: Path) -> dict[str, str]:
    """{package: version} of ``ref_root/versions.json``; {} when the file is missing or not such a map
    (an unknown stack is not a mismatch to report)."""
    try:
        data = json.loads((Path(ref_root) / VERSIONS).read_text())
    except (OSError, ValueError):
        return {}
    if not isinstance(data, dict):
        return {}
    return {k: v for k, v in data.items() if k in NUMERIC_STACK and isinstance(v, str) and v.isprintable()}


def computed_with(frames) -> dict[str, str]:
    """{package: version} that computed the rows of ``frames`` (study tables with ``prov_<package>``
    columns): the one version every row records, else the installed one (rows of several versions, or
    none recorded, as for scipy and pandas in results older than those columns)."""
    out = installed_versions()
    for name in NUMERIC_STACK:
        seen = {v for df in frames if f"prov_{name}" in df.columns for v in df[f"prov_{name}"].dropna().unique()}
        if len(seen) == 1:
            out[name] = str(seen.pop())
    return out


def write_versions(ref_root: Path, versions: dict[str, str]) -> Path:
    """Record ``versions`` ({package: version}) in ``ref_root/versions.json``; returns its path."""
    from iocbench.atomic import write_text_atomic

    path = Path(ref_root) / VERSIONS
    write_text_atomic(path, json.dumps(versions, indent=1, sort_keys=True) + "\n")
    return path


def mismatch_line(recorded: dict[str, str], installed: dict[str, str], what: str) -> str | None:
    """One line naming every package whose installed version differs from the recorded one (both
    versions), or None when they all match; ``what`` names the reference (e.g. "the committed quick
    reference")."""
    diff = [k for k in NUMERIC_STACK if k in recorded and installed.get(k) != recorded[k]]
    if not diff:
        return None
    now = ", ".join(f"{k} {installed.get(k, 'not installed')}" for k in diff)
    then = ", ".join(f"{k} {recorded[k]}" for k in diff)
    return (
        f"note: installed {now} differ from {then}, with which {what} was computed; verdicts compared with it "
        "may differ in their last digits (install the lock, constraints.txt, for the same versions)"
    )


def reference_mismatch(ref_root: Path, what: str) -> str | None:
    """:func:`mismatch_line` for the reference at ``ref_root`` and the installed packages."""
    return mismatch_line(recorded_versions(ref_root), installed_versions(), what)
