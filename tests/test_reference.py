"""Committed reference results (quick profile): checksums hold, and rerunning a few cells with the
current code reproduces their metrics within a stated tolerance.

Tolerance: |new - ref| <= 1e-6 + 1e-3 |ref| on val_error, test_error and weight_error_max (state/input
units; exact fits sit near 1e-14, so an absolute floor is needed; 1e-3 relative covers BLAS and
solver-tolerance differences between machines).
"""

import json

import numpy as np
import pandas as pd
import pytest

from iocbench.report.reference import verify_manifest
from iocbench.report.reproduce import REFERENCE_ROOT, study_names
from iocbench.study import Store, load_study
from iocbench.study.cell import run_cell

pytestmark = pytest.mark.slow  # separate processes / real solves: the full-suite run covers them

METRICS = ("val_error", "test_error", "weight_error_max")
PICKS = [
    ("compare", "spioc", "sys2"),
    ("compare", "ttd-ioc", "sys1"),
    ("compare", "per-step-kkt", "sys1"),
    ("sliding", "sliding-window-kf", "spring1"),
    ("transfer", "ttd-ioc", "sys1"),
    ("noise", "ttd-ioc", "sys1"),
]


def test_manifest_checksums():
    assert verify_manifest(REFERENCE_ROOT) == []


def test_reference_covers_every_paper_study():
    for name in study_names("quick").values():
        df = Store(name, REFERENCE_ROOT).load()
        cells = load_study(name).cells()
        assert set(df["cell_id"]) == {c["cell_id"] for c in cells}, name
        assert (df["status"] == "ok").all(), df[df["status"] != "ok"][["method", "reason"]]


@pytest.mark.parametrize("role,method,system", PICKS)
def test_rerun_matches_reference(role, method, system):
    name = study_names("quick")[role]
    ref = Store(name, REFERENCE_ROOT).load()
    ref = ref[(ref["method"] == method) & (ref["system"] == system)].sort_values(["cell_id", "row"])
    cell_id = ref["cell_id"].iloc[0]
    cell = next(c for c in load_study(name).cells() if c["cell_id"] == cell_id)
    new = pd.DataFrame(run_cell(cell)).sort_values("row")
    old = ref[ref["cell_id"] == cell_id].sort_values("row")
    assert len(new) == len(old)
    for col in METRICS + (("eval_error",) if role == "transfer" else ()):
        a, b = new[col].to_numpy(float), old[col].to_numpy(float)
        assert np.all(np.abs(a - b) <= 1e-6 + 1e-3 * np.abs(b)), (col, a, b)
    assert json.loads(new["estimate"].iloc[0])["method"] == method


def test_readme_claims_table_is_the_reference_one():
    """README.md shows the claims computed from the committed reference (`iocbench reference`)."""
    from pathlib import Path

    from iocbench.report.reference import claims_block

    readme = (Path(__file__).resolve().parent.parent / "README.md").read_text()
    assert claims_block("quick", REFERENCE_ROOT) in readme


def test_update_readme_replaces_only_the_block(tmp_path):
    from iocbench.report.reference import README_MARKERS, update_readme

    path = tmp_path / "R.md"
    path.write_text(f"intro\n{README_MARKERS[0]}\nold\n{README_MARKERS[1]}\noutro\n")
    assert update_readme(path, f"{README_MARKERS[0]}\nNEW\n{README_MARKERS[1]}")
    assert path.read_text() == f"intro\n{README_MARKERS[0]}\nNEW\n{README_MARKERS[1]}\noutro\n"
    path.write_text("no markers")
    assert not update_readme(path, "x") and path.read_text() == "no markers"


def test_readme_noise_numbers_are_the_reference_ones():
    """The README's sentence on the noise study quotes the reference run (2 significant digits)."""
    import re
    from pathlib import Path

    readme = (Path(__file__).resolve().parent.parent / "README.md").read_text()
    text = re.search(r"Held-out test error at noise std 1e-2 .*?training demos\s+(.*?)\.\n", readme, re.S).group(1)
    quoted = {
        name: [float(v) for v in pair]
        for name, *pair in re.findall(r"([A-Za-z][\w -]*?) ([\d.e+-]+) / ([\d.e+-]+)", " ".join(text.split()))
    }
    df = Store(study_names("quick")["noise"], REFERENCE_ROOT).load()
    df = df[(df["noise"] == 0.01) & (df["evaluated_on"] == "test")]
    labels = {
        "TTD-IOC": "ttd-ioc",
        "spIOC": "spioc",
        "sliding-window KF": "sliding-window-kf",
        "per-step KKT": "per-step-kkt",
    }
    assert set(quoted) == set(labels), quoted
    for label, values in quoted.items():
        ref = [df[(df["method"] == labels[label]) & (df["D_train"] == D)]["test_error"].median() for D in (5, 20)]
        np.testing.assert_allclose(values, ref, rtol=0.05, err_msg=label)
