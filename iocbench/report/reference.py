"""Committed reference results (COCO-style): small compacted study tables with a checksum manifest.

Layout: ``results/reference/<profile>/<study>/table.parquet`` (the study store's compacted form, so
the normal loaders read it) and ``results/reference/<profile>/MANIFEST.sha256`` (``sha256  path``
lines, as ``sha256sum -c`` reads them).
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path

from iocbench.report.reproduce import study_names
from iocbench.study import load_study, study_results

MANIFEST = "MANIFEST.sha256"


def sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def save_reference(profile: str, ref_root: Path, root=None) -> Path:
    """Copy the current results of every paper study of ``profile`` (current code's keys only) to
    ``ref_root`` as compacted tables, then write the manifest; returns the manifest path."""
    ref_root = Path(ref_root)
    lines = []
    for name in study_names(profile).values():
        df = study_results(load_study(name), root).drop(columns=["cell"])
        if df.empty:
            raise ValueError(f"study {name!r} has no results for the current code; run it first")
        out = ref_root / name / "table.parquet"
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = out.with_name(".table.parquet.tmp")
        df.to_parquet(tmp, index=False)
        os.replace(tmp, out)
        lines.append(f"{sha256(out)}  {out.relative_to(ref_root).as_posix()}")
    manifest = ref_root / MANIFEST
    manifest.write_text("\n".join(lines) + "\n")
    return manifest


def verify_manifest(ref_root: Path) -> list[str]:
    """Problems found (empty list: every file listed is present with its checksum)."""
    ref_root = Path(ref_root)
    manifest = ref_root / MANIFEST
    if not manifest.is_file():
        return [f"{manifest} is missing"]
    problems = []
    for line in manifest.read_text().splitlines():
        digest, _, rel = line.partition("  ")
        path = ref_root / rel
        if not path.is_file():
            problems.append(f"{rel}: missing")
        elif sha256(path) != digest:
            problems.append(f"{rel}: checksum differs")
    return problems
