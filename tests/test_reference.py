"""Committed reference results (the full profile, ``results/reference/full``): checksums hold, every
cell of every full-profile study is there, and rerunning a sample of full-profile cells with the
current code reproduces their metrics within a stated tolerance.

Tolerance: |new - ref| <= 1e-6 + 1e-3 |ref| on val_error, test_error and weight_error_max (state/input
units; exact fits sit near 1e-14, so an absolute floor is needed; 1e-3 relative covers BLAS and
solver-tolerance differences between machines).
"""

import json

import numpy as np
import pandas as pd
import pytest

from iocbench.report.reference import REFERENCE_PROFILE, reference_root, verify_manifest
from iocbench.report.reproduce import study_names
from iocbench.study import Store, load_study
from iocbench.study.cell import run_cell

pytestmark = pytest.mark.slow  # separate processes / real solves: the full-suite run covers them

PROFILE = REFERENCE_PROFILE
REFERENCE_ROOT = reference_root(PROFILE)
METRICS = ("val_error", "test_error", "weight_error_max", "weight_error_varying", "error_floor")
#: (role, method, system, noise): one cell each (the first of the reference's cells that match)
PICKS = [
    ("compare", "spioc", "sys2", 0.0),
    ("compare", "ttd-ioc", "sys1", 0.0),
    ("compare", "per-step-kkt", "sys1", 0.0),
    ("compare", "sliding-window-kf", "sys1", 0.0),
    ("sliding", "sliding-window-kf", "spring1", 0.0),
    ("transfer", "ttd-ioc", "sys1", 0.0),
    ("transfer", "per-step-kkt", "sys1", 0.0),
    ("noise", "ttd-ioc", "sys1", 0.01),
    ("noise", "spioc", "sys2", 0.03),
    ("literal", "ttd-ioc", "sys2", 0.0),
]


def test_reference_tables_stay_small():
    from iocbench.report.reference import MAX_TABLE_BYTES

    sizes = {p.parent.name: p.stat().st_size for p in REFERENCE_ROOT.glob("*/table.parquet")}
    assert sizes and all(n < MAX_TABLE_BYTES for n in sizes.values()), sizes


def test_manifest_checksums():
    assert verify_manifest(REFERENCE_ROOT) == []


#: the reason of a cell whose demonstrations could not be generated (iocbench.core.generate)
DEMO_FAILURE = r"^RuntimeError: demo \d+ \(seed \d+, system [\w-]+\): forward solve failed"
#: the columns of a cell's data: every method of one data point sees the same demonstrations
DATA_POINT = ("system", "profile", "Ts", "N", "D_train", "D_val", "D_test", "noise", "seed", "scenario")


def test_reference_covers_every_paper_study():
    for name in study_names(PROFILE).values():
        df = Store(name, REFERENCE_ROOT).load()
        cells = load_study(name).cells()
        assert set(df["cell_id"]) == {c.cell_id for c in cells}, name
        # every cell computed: ok, or a method that declines the cell's data (not applicable / skipped,
        # with its reason); never failed or timed out, but where the demonstrations themselves could not
        # be generated (the generator's forward solve failed): then every method of that data point
        # fails with the same reason, and no method is to blame
        bad = df[~df["status"].isin(["ok", "not applicable", "skipped"])]
        no_demos = bad["reason"].str.contains(DEMO_FAILURE, regex=True, na=False)
        assert bad[~no_demos].empty, bad.loc[~no_demos, ["method", "status", "reason"]]
        methods = df["method"].nunique()
        for point, rows in bad[no_demos].groupby(list(DATA_POINT), dropna=False):
            everyone = df.merge(rows[list(DATA_POINT)].drop_duplicates(), on=list(DATA_POINT))
            assert rows["method"].nunique() == methods and len(everyone) == len(rows), (name, point)
            assert rows["reason"].nunique() == 1, (name, point)


@pytest.mark.slow
@pytest.mark.parametrize("role,method,system,noise", PICKS)
def test_rerun_matches_reference(role, method, system, noise):
    name = study_names(PROFILE)[role]
    ref = Store(name, REFERENCE_ROOT).load()
    ref = ref[(ref["method"] == method) & (ref["system"] == system) & (ref["noise"] == noise)]
    ref = ref.sort_values(["cell_id", "row"])
    cell_id = ref["cell_id"].iloc[0]
    cell = next(c for c in load_study(name).cells() if c.cell_id == cell_id)
    new = pd.DataFrame(run_cell(cell)).sort_values("row")
    old = ref[ref["cell_id"] == cell_id].sort_values("row")
    assert len(new) == len(old)
    for col in METRICS + (("eval_error",) if role == "transfer" else ()):
        a, b = new[col].to_numpy(float), old[col].to_numpy(float)
        assert np.all(np.abs(a - b) <= 1e-6 + 1e-3 * np.abs(b)), (col, a, b)
    for col in ("ident_const_rank", "ident_model_rank"):
        a, b = pd.to_numeric(new[col], errors="coerce").to_numpy(float), old[col].to_numpy(float)
        assert np.array_equal(a, b, equal_nan=True), (col, a, b)
    assert new["sel_value"].fillna("").astype(str).tolist() == old["sel_value"].fillna("").astype(str).tolist()
    assert json.loads(new["estimate"].iloc[0])["method"] == method


def test_docs_claims_table_is_the_reference_one():
    """docs/claims.md shows the claims computed from the committed reference (written between its markers by
    `iocbench reference --readme docs/claims.md`)."""
    from pathlib import Path

    from iocbench.report.reference import claims_block

    page = (Path(__file__).resolve().parent.parent / "docs" / "claims.md").read_text()
    assert claims_block(PROFILE, REFERENCE_ROOT) in page


def test_reference_command_rewrites_docs_claims_page_by_default():
    """`iocbench reference` rewrites docs/claims.md's claims table (the README has none), and the page holds
    both markers update_readme looks for."""
    from pathlib import Path

    from iocbench.cli import build_parser
    from iocbench.report.reference import README_MARKERS

    args = build_parser("reference").parse_args(["reference"])
    assert args.readme == "docs/claims.md"
    root = Path(__file__).resolve().parent.parent
    page = (root / args.readme).read_text()
    assert page.index(README_MARKERS[0]) < page.index(README_MARKERS[1])
    assert README_MARKERS[0] not in (root / "README.md").read_text()


def test_update_readme_replaces_only_the_block(tmp_path):
    from iocbench.report.reference import README_MARKERS, update_readme

    path = tmp_path / "R.md"
    path.write_text(f"intro\n{README_MARKERS[0]}\nold\n{README_MARKERS[1]}\noutro\n")
    assert update_readme(path, f"{README_MARKERS[0]}\nNEW\n{README_MARKERS[1]}")
    assert path.read_text() == f"intro\n{README_MARKERS[0]}\nNEW\n{README_MARKERS[1]}\noutro\n"
    path.write_text("no markers")
    assert not update_readme(path, "x") and path.read_text() == "no markers"


def test_docs_noise_numbers_are_the_reference_ones():
    """docs/claims.md's sentence on the noise study quotes the reference run (sys1, theta_m1, median
    test error against the noise-free trajectories, 2 significant digits)."""
    import re
    from pathlib import Path

    readme = (Path(__file__).resolve().parent.parent / "docs" / "claims.md").read_text()
    text = re.search(r"Held-out test error at noise std 1e-2 .*?training demos\s+(.*?)\.\n", readme, re.S).group(1)
    quoted = {
        name: [float(v) for v in pair]
        for name, *pair in re.findall(r"([A-Za-z][\w -]*?) ([\d.e+-]+) / ([\d.e+-]+)", " ".join(text.split()))
    }
    df = Store(study_names(PROFILE)["noise"], REFERENCE_ROOT).load()
    df = df[(df["noise"] == 0.01) & (df["evaluated_on"] == "test") & (df["system"] == "sys1")]
    df = df[df["profile"] == "theta_m1"]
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


def test_reference_rows_drop_only_what_nothing_reads():
    """The committed reference keeps every column a claim or figure reads; it drops the uncertainty
    band of each estimate and the unc_std column (most of the size)."""
    from iocbench.report.reference import slim

    est = {"method": "ttd-ioc", "uncertainty": {"kind": "regression", "std": [0.1], "band": {"t": [0], "std": [[1]]}}}
    df = pd.DataFrame({"estimate": [json.dumps(est), None], "unc_std": ["[0.1]", None], "unc_coverage": [0.9, 1.0]})
    out = slim(df)
    assert list(out.columns) == ["estimate", "unc_coverage"]
    back = json.loads(out["estimate"].iloc[0])
    assert back["uncertainty"] == {"kind": "regression", "std": [0.1]} and back["method"] == "ttd-ioc"
    assert "band" in json.loads(df["estimate"].iloc[0])["uncertainty"]  # the caller's frame is untouched
