"""Committed reference results (COCO-style): small compacted study tables with a checksum manifest.

Layout: ``results/reference/<profile>/<study>/table.parquet`` (the study store's compacted form, so
the normal loaders read it) and ``results/reference/<profile>/MANIFEST.sha256`` (``sha256  path``
lines, as ``sha256sum -c`` reads them) beside ``versions.json`` (the numeric stack that computed it:
:mod:`iocbench.report.refversions`). The committed reference the README and the tests cite is
the ``full`` profile (REFERENCE_PROFILE: 3 to 5 seeds per cell, so the paired verdicts can be
significant); the quick profile is the smoke run (``iocbench reference --profile quick`` still
writes ``results/reference/quick``).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

from iocbench.atomic import atomic_path, write_text_atomic
from iocbench.report.reproduce import study_names
from iocbench.study import load_study, study_results
from iocbench.study.store import parquet_safe

MANIFEST = "MANIFEST.sha256"
#: the largest committed reference table [bytes] (tests/test_reference.py checks it)
MAX_TABLE_BYTES = 2 * 1000**2
#: the profile of the committed reference (README claims table, figures, tests/test_reference.py)
from iocbench.report.studies import REFERENCE_PROFILE, reference_root  # noqa: E402,F401 - one place


def sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


#: the system entries of a stored estimate that a reference row keeps (the rest is the system's own data)
SYSTEM_KEYS = ("name", "class_spec", "varying")
#: model entries no claim, figure or table reads: arrays of the fit's inner state
MODEL_DROPPED = ("endpoints", "theta_steps", "coef", "uncertainty")
#: per candidate of a selection line, the entries the edge rule reads (iocbench.report.claims.grids)
CANDIDATE_KEYS = {"per_beta": ("beta", "val_error", "val_error_bound"), "runs": ("prox", "val_error")}
#: significant digits of the numbers in a reference row's estimate (a rerun agrees to about 1e-8 at best)
DIGITS = 12


def _rounded(value):
    if isinstance(value, float):
        return float(f"{value:.{DIGITS}g}")
    if isinstance(value, list):
        return [_rounded(v) for v in value]
    if isinstance(value, dict):
        return {k: _rounded(v) for k, v in value.items()}
    return value


def slim_estimate(est: dict) -> dict:
    """A stored estimate as the committed reference keeps it: what the report reads (t, Theta, the
    weight names, the normalisation, the system's name and varying weight, the model's coefficients and
    selection tables) with its numbers to :data:`DIGITS` significant digits. Dropped: the pointwise
    uncertainty band, the parameters and diagnostics (the row's ``method_params`` and columns hold
    them), the system's own data and the model's inner arrays (:data:`MODEL_DROPPED`)."""
    est = {k: v for k, v in est.items() if k not in ("parameters", "diagnostics")}
    if isinstance(est.get("uncertainty"), dict):
        est["uncertainty"] = {k: v for k, v in est["uncertainty"].items() if k != "band"}
    if isinstance(est.get("system"), dict):
        est["system"] = {k: est["system"][k] for k in SYSTEM_KEYS if k in est["system"]}
    if isinstance(est.get("model"), dict):
        model = {k: v for k, v in est["model"].items() if k not in MODEL_DROPPED}
        for key, keep in CANDIDATE_KEYS.items():
            if isinstance(model.get(key), list):
                model[key] = [{k: c[k] for k in keep if k in c} if isinstance(c, dict) else c for c in model[key]]
        est["model"] = model
    return _rounded(est)


def slim(df):
    """The rows as the committed reference keeps them: the estimates slimmed (:func:`slim_estimate`) and
    without the ``unc_std`` column (the coverage columns ``unc_*`` stay)."""
    import json

    def text(value):
        return json.dumps(slim_estimate(json.loads(value)), sort_keys=True) if isinstance(value, str) else value

    out = df.drop(columns=[c for c in ("unc_std",) if c in df.columns])
    if "estimate" in out.columns:
        out = out.assign(estimate=out["estimate"].map(text))
    return out


def save_reference(profile: str, ref_root: Path, root=None, studies=None) -> Path:
    """Copy the current results of every paper study of ``profile`` (current code's keys only) to
    ``ref_root`` as compacted tables, then write the manifest; returns the manifest path.

    ``studies``: names of the only studies whose tables are rewritten; the others' tables in
    ``ref_root`` are kept as they are (they must exist) and listed in the manifest again, with the
    provenance they were computed with (for a study added to the reproduction, or one whose cells alone
    were recomputed). A study whose results are missing for some of its cells (never run, or run at
    other code: stale keys) is refused, naming it and the count: a table without those rows would
    decide the claims on a part of the grid.
    """
    import pandas as pd

    from iocbench.report.refversions import computed_with, write_versions

    ref_root = Path(ref_root)
    names = list(study_names(profile).values())
    if studies is not None:
        unknown = sorted(set(studies) - set(names))
        if unknown:
            raise ValueError(f"studies {unknown} are not studies of the {profile} reproduction ({', '.join(names)})")
    lines = []
    frames = []
    for name in names:
        out = ref_root / name / "table.parquet"
        if studies is not None and name not in studies:
            if not out.is_file():
                raise ValueError(f"study {name!r}: no committed table at {out} to keep; store it too (--studies)")
            frames.append(pd.read_parquet(out))
        else:
            study = load_study(name)
            df = study_results(study, root).drop(columns=["cell"])
            if df.empty:
                raise ValueError(f"study {name!r} has no results for the current code; run it first")
            cells, stored = len(study.cells()), df["key"].nunique()
            if stored < cells:
                raise ValueError(
                    f"study {name!r}: {cells - stored} of its {cells} cells have no results for the current code "
                    f"(never run, or run at other code); run it first (iocbench run {name})"
                )
            frames.append(df)
            out.parent.mkdir(parents=True, exist_ok=True)
            with atomic_path(out) as tmp:  # zstd at its strongest: the estimates' JSON dominates the size
                parquet_safe(slim(df)).to_parquet(tmp, index=False, compression="zstd", compression_level=19)
        lines.append(f"{sha256(out)}  {out.relative_to(ref_root).as_posix()}")
    write_versions(ref_root, computed_with(frames))
    manifest = ref_root / MANIFEST
    write_text_atomic(manifest, "\n".join(lines) + "\n")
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


#: the figures the top-level README shows: {README file stem: report figure stems, first present wins}
README_FIGURES = {
    "compare": ("compare",),
    "transfer_Ts": ("transfer_Ts",),
    "noise": ("noise_truth_sys1_D20", "noise_truth_sys1_D10"),
    "test_vs_weight": ("test_vs_weight",),
}


def readme_figures(profile: str, ref_root: Path, dest: Path, stems=README_FIGURES) -> list[Path]:
    """Build the report of the reference results in a temporary directory and copy the PNGs of
    ``stems`` to ``dest`` (the README's figures, named by the keys); returns the copied paths."""
    import shutil
    import tempfile

    from iocbench.report.reproduce import build

    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        build(profile, Path(tmp) / "report.html", ref_root, reference=True)
        for name, candidates in stems.items():
            src = next((Path(tmp) / "figures" / f"{c}.png" for c in candidates), None)
            src = next((p for p in (Path(tmp) / "figures" / f"{c}.png" for c in candidates) if p.is_file()), src)
            if src is None:
                raise ValueError(f"README figure {name!r}: no candidate report figures given")
            shutil.copyfile(src, dest / f"{name}.png")
            out.append(dest / f"{name}.png")
    return out


README_MARKERS = ("<!-- claims:start (written by `iocbench reference`) -->", "<!-- claims:end -->")


def claims_block(profile: str, ref_root: Path) -> str:
    """The README's claims block: markers around the markdown claims table of the reference."""
    from iocbench.report.claims import claims_markdown, paper_claims
    from iocbench.report.reproduce import load_frames

    table = claims_markdown(paper_claims(load_frames(profile, ref_root, reference=True), profile=profile))
    return f"{README_MARKERS[0]}\n{table}\n{README_MARKERS[1]}"


def update_readme(readme: Path, block: str) -> bool:
    """Replace the claims block between the markers in ``readme``; False if the markers are absent."""
    readme = Path(readme)
    text = readme.read_text()
    start, end = text.find(README_MARKERS[0]), text.find(README_MARKERS[1])
    if start < 0 or end < start:
        return False
    write_text_atomic(readme, text[:start] + block + text[end + len(README_MARKERS[1]) :])
    return True
