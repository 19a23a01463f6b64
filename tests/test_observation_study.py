"""The shipped partial-observation study (observation_quick), trimmed to seconds: every observation
case runs end to end, the residual methods are "not applicable" with their reasons where they cannot
run, bilevel and the smoothed residual methods run on every case, and the report's leaderboard names
the n/a cells and ranks the applicable ones. Scoring never starts from a NaN endpoint (every
applicable row has finite prediction errors on the observed and the noise-free test demos)."""

import glob
import json

import numpy as np
import pandas as pd
import pytest

from iocbench.cli import main
from iocbench.study.spec import load_study, shipped

TRIM = {
    "N = 40": "N = 12",
    "D_train = 5": "D_train = 3",
    "D_val = 3": "D_val = 2",
    "D_test = 3": "D_test = 2",
    "noise = [0.0, 0.01]": "noise = [0.01]",
}


def _trimmed(tmp_path):
    text = shipped()["observation_quick"].read_text()
    for old, new in TRIM.items():
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / "observation_quick.toml"
    path.write_text(text)
    return path


def test_the_study_grid_has_the_three_partial_observation_cases():
    cells = load_study("observation_quick").cells()
    cases = {json.dumps(c.scenario["observation"], sort_keys=True) for c in cells}
    obs = [json.loads(c) for c in cases]
    assert any(o["states"] == ["x1", "x2", "x3"] and o["inputs"] and o["missing"] == 0 for o in obs)
    assert any(len(o["states"]) == 6 and not o["inputs"] and o["missing"] == 0 for o in obs)
    assert any(len(o["states"]) == 6 and o["inputs"] and o["missing"] > 0 for o in obs)


@pytest.mark.slow
def test_partial_observation_study_runs_into_a_leaderboard_with_named_na_cells(tmp_path):
    path, root = _trimmed(tmp_path), tmp_path / "runs"
    assert main(["run", str(path), "--workers", "0", "--results", str(root)]) == 0
    df = pd.concat(
        (pd.read_parquet(f) for f in glob.glob(str(root / "observation_quick" / "cells" / "*.parquet"))),
        ignore_index=True,
    )
    df = df[df["evaluated_on"] == "test"]
    assert set(df["status"]) == {"ok", "not applicable"}
    full = df["scenario"].map(lambda s: len(json.loads(s)["observation"]["states"]) == 6)
    full &= df["scenario"].map(lambda s: json.loads(s)["observation"]["inputs"])
    full &= df["scenario"].map(lambda s: json.loads(s)["observation"]["missing"] == 0)
    na = df[df["status"] == "not applicable"]
    assert set(na["method"]) == {"spioc", "ttd-ioc"} and not (full & (df["status"] == "not applicable")).any()
    assert len(na) == 2 * 7  # both residual methods on the 7 partly observed cases
    reasons = set(na["reason"])
    assert "needs the full state; not observed: x1dot, x2dot, x3dot" in reasons
    assert "needs the observed inputs; the inputs are not observed" in reasons
    assert any(r.startswith("needs every sample on a uniform grid") for r in reasons)
    ok = df[df["status"] == "ok"]
    assert set(ok[~full.loc[ok.index]]["method_label"]) == {"bilevel", "smoothed spIOC"}
    for col in ("test_error", "test_error_observed", "val_error", "weight_error_max"):
        assert np.isfinite(ok[col]).all(), col
    obs = ok["scenario"].map(lambda s: json.loads(s)["observation"])
    pos = obs.map(lambda o: len(o["states"]) == 3 and o["inputs"] and o["missing"] == 0)
    assert pos.any() and np.allclose(ok[pos]["noise_floor"], 0.01 * np.sqrt(6))  # 3 positions + 3 inputs
    out = tmp_path / "report.html"
    assert main(["report", str(path), "--results", str(root), "--out", str(out)]) == 0
    html = out.read_text()
    assert 'id="lb-observation-leaderboard"' in html and 'id="lb-observation-not-applicable"' in html
    assert "needs the full state; not observed: x1dot, x2dot, x3dot" in html


def test_an_observation_noise_floor_counts_only_the_observed_channels():
    from iocbench import plugins
    from iocbench.core.generate import generate_demo_pair
    from iocbench.scenario import observation
    from iocbench.scenario.celldata import CellData

    sys1 = plugins.get_system("sys1")
    truth, gen = generate_demo_pair(sys1, None, 0.1, 12, 2, seed=1)
    spec = observation.check({"states": ["x1", "x2", "x3"], "noise": 0.0}, sys1, "t", 12)
    pos = observation.observe(truth, gen, spec, sys1, np.random.default_rng(0))
    std = (np.full(6, 0.01), np.full(3, 0.02))
    floor = CellData({"test": (truth, pos)}, 0.0, noise_std=std).columns(lambda t: t, 0.0)["noise_floor"]
    assert floor == pytest.approx(np.sqrt(3 * 0.01**2 + 3 * 0.02**2))
    full = CellData({"test": (truth, gen)}, 0.0, noise_std=std).columns(lambda t: t, 0.0)["noise_floor"]
    assert full == pytest.approx(np.sqrt(6 * 0.01**2 + 3 * 0.02**2))
