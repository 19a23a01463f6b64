"""The robotics claims (iocbench/report/claims/robotics.py) on fabricated rows: each holds where its
sentence is true, does not hold where it is false, selects only the cells its basis names (rows
outside the selection that would flip a pooled rule are ignored), and has no data without those cells;
the robotics studies decide them in their own report, and the full one also in the full reproduction."""

import itertools

import numpy as np
import pandas as pd
import pytest

from iocbench.report.claims import paper_claims
from iocbench.report.claims import stats as S
from iocbench.report.claims.robotics import (
    RECOVERY_TOL,
    ROBOTS,
    claim_robot_noise_robust,
    claim_robot_weights_recovered,
)

METHODS = ("spioc", "ttd-ioc", "bilevel", "single-level")


def rows(error, seeds=(0, 1)) -> pd.DataFrame:
    """One test row per (system, profile/noise point, D_train, seed, method); ``error(row)`` gives its
    weight_error_max (a row dict without the error)."""
    points = [("constant", 0.0), ("nonlin1", 0.0), ("nonlin1", 0.001), ("nonlin1", 0.01)]
    out = []
    for system, (profile, noise), D, seed, method in itertools.product(ROBOTS, points, (2, 4), seeds, METHODS):
        r = {
            "system": system,
            "profile": profile,
            "noise": noise,
            "D_train": D,
            "seed": seed,
            "method": method,
            "Ts": 0.1,
            "N": 20,
            "D_val": 1,
            "D_test": 1,
            "status": "ok",
            "evaluated_on": "test",
        }
        r["weight_error_max"] = error(r)
        out.append(r)
    return pd.DataFrame(out)


def truthful(r) -> float:
    """spIOC exact noise-free on constant weights, biased on nonlin1 and by noise; the trajectory-fitting
    methods better than spIOC under noise; every method far off on nonlin1 noise-free."""
    if r["profile"] == "constant" and r["noise"] == 0:
        return 1e-9 if r["method"] == "spioc" else 0.5
    if r["noise"] == 0:
        return 0.4
    return 0.3 if r["method"] == "spioc" else 0.05


def verdicts(claims) -> dict:
    return {c["id"]: c["verdict"] for c in claims}


# -- robot_weights_recovered -------------------------------------------------------------------------
def test_recovered_holds_on_every_system():
    got = verdicts(claim_robot_weights_recovered({"robotics": rows(truthful)}))
    assert got == {f"robot_weights_recovered_{s}": S.HOLDS for s in ROBOTS}


def test_recovered_fails_when_spioc_misses_the_threshold():
    def off(r):
        return 2 * RECOVERY_TOL if r["system"] == "rocket" and r["method"] == "spioc" else truthful(r)

    got = verdicts(claim_robot_weights_recovered({"robotics": rows(off)}))
    assert got["robot_weights_recovered_rocket"] == S.FAILS
    assert got["robot_weights_recovered_quadrotor"] == S.HOLDS


def test_recovered_is_partly_with_one_failed_cell_and_says_so():
    df = rows(truthful)
    hit = df.index[(df["system"] == "cartpole") & (df["method"] == "spioc") & (df["profile"] == "constant")][0]
    df.loc[hit, ["status", "weight_error_max"]] = ["failed", np.nan]
    c = {c["id"]: c for c in claim_robot_weights_recovered({"robotics": df})}["robot_weights_recovered_cartpole"]
    assert c["verdict"] == S.PARTLY
    assert "3 of 4 cells" in c["measured"] and "1 without a weight error" in c["measured"]


def test_recovered_selects_spioc_constant_noise_free_only():
    """Rows of other methods, of nonlin1 and with noise all miss the threshold (truthful): pooled over
    them the claim would fail; a large noisy spIOC error on constant weights does not count either."""
    df = rows(truthful)
    extra = df[(df["profile"] == "constant") & (df["method"] == "spioc")].assign(noise=0.01, weight_error_max=0.9)
    got = verdicts(claim_robot_weights_recovered({"robotics": pd.concat([df, extra], ignore_index=True)}))
    assert set(got.values()) == {S.HOLDS}


def test_recovered_has_no_data_without_constant_rows_or_training_rows():
    df = rows(truthful)
    assert set(verdicts(claim_robot_weights_recovered({"robotics": df[df["profile"] != "constant"]})).values()) == {
        S.NODATA
    }
    assert set(verdicts(claim_robot_weights_recovered({"robotics": df.assign(evaluated_on="eval")})).values()) == {
        S.NODATA
    }
    assert set(verdicts(claim_robot_weights_recovered({})).values()) == {S.NODATA}


# -- robot_noise_robust --------------------------------------------------------------------------------
def test_noise_robust_holds_for_both_robust_methods_on_every_system():
    got = verdicts(claim_robot_noise_robust({"robotics": rows(truthful)}))
    assert got == {f"robot_noise_robust_{m}_{s}": S.HOLDS for m in ("bilevel", "single-level") for s in ROBOTS}


def test_noise_robust_fails_where_the_robust_method_is_worse():
    def worse(r):
        if r["system"] == "robotarm" and r["method"] == "bilevel" and r["noise"] > 0:
            return 0.6
        return truthful(r)

    got = verdicts(claim_robot_noise_robust({"robotics": rows(worse)}))
    assert got["robot_noise_robust_bilevel_robotarm"] == S.FAILS
    assert got["robot_noise_robust_single-level_robotarm"] == S.HOLDS


def test_noise_robust_a_tie_is_not_lower():
    def tie(r):
        if r["method"] == "bilevel" and r["noise"] > 0:
            return 0.3 * (1 - 1e-4)
        return truthful(r)

    got = verdicts(claim_robot_noise_robust({"robotics": rows(tie)}))
    assert got["robot_noise_robust_bilevel_cartpole"] == S.FAILS


def test_noise_robust_ignores_noise_free_rows():
    """Noise-free, the robust method is far worse than spIOC (constant weights): pooled over every noise
    level its median would be above spIOC's; the claim only looks at noise > 0."""

    def clean_worse(r):
        if r["noise"] == 0:
            return 1e-9 if r["method"] == "spioc" else 5.0
        return truthful(r)

    df = rows(clean_worse)
    assert set(verdicts(claim_robot_noise_robust({"robotics": df})).values()) == {S.HOLDS}
    pooled = df.assign(noise=df["noise"].where(df["noise"] > 0, 1e-6))  # the noise-free rows counted as noisy
    assert verdicts(claim_robot_noise_robust({"robotics": pooled}))["robot_noise_robust_bilevel_rocket"] == S.FAILS


def test_noise_robust_partly_with_a_missing_cell_and_no_data_without_pairs():
    df = rows(truthful)
    hit = df.index[(df["system"] == "quadrotor") & (df["method"] == "bilevel") & (df["noise"] > 0)][0]
    df.loc[hit, ["status", "weight_error_max"]] = ["failed", np.nan]
    got = {c["id"]: c for c in claim_robot_noise_robust({"robotics": df})}
    assert got["robot_noise_robust_bilevel_quadrotor"]["verdict"] == S.PARTLY
    assert "1 missing" in got["robot_noise_robust_bilevel_quadrotor"]["measured"]
    no_spioc = df[~((df["system"] == "rocket") & (df["method"] == "spioc"))]
    assert verdicts(claim_robot_noise_robust({"robotics": no_spioc}))["robot_noise_robust_bilevel_rocket"] == S.NODATA


def test_noise_robust_is_a_paired_test_not_a_median():
    """Every pair won but too few of them (one seed, D_train 2: 2 pairs, p = 0.25): partly (the same
    rows on 2 seeds and 2 data sizes hold, test above); a median far lower, bought by large spIOC
    errors on one seed, while the robust method loses the other seed's pairs (4 wins, 4 losses):
    does not hold."""
    one = rows(truthful, seeds=(0,))
    one = one[one["D_train"] == 2]  # 2 noisy cells per system: too few pairs for p <= 0.05
    got = {c["id"]: c for c in claim_robot_noise_robust({"robotics": one})}
    c = got["robot_noise_robust_bilevel_cartpole"]
    assert c["verdict"] == S.PARTLY and c["p"] == pytest.approx(0.25)

    def half_worse(r):  # seed 0: bilevel 0.01 against spIOC 5; seed 1: 0.31 against 0.3
        if r["noise"] > 0 and r["method"] == "bilevel":
            return 0.01 if r["seed"] == 0 else 0.31
        if r["noise"] > 0 and r["method"] == "spioc":
            return 5.0 if r["seed"] == 0 else 0.3
        return truthful(r)

    c = {c["id"]: c for c in claim_robot_noise_robust({"robotics": rows(half_worse)})}
    c = c["robot_noise_robust_bilevel_cartpole"]
    assert c["verdict"] == S.FAILS
    assert "4 wins, 0 ties, 4 losses" in c["measured"] and "medians 0.16 vs 2.65" in c["measured"]


def test_noise_robust_only_judges_the_robust_methods_the_study_runs():
    df = rows(truthful)
    got = verdicts(claim_robot_noise_robust({"robotics": df[df["method"] != "bilevel"]}))
    assert set(got) == {f"robot_noise_robust_single-level_{s}" for s in ROBOTS}


# -- registration and the robotics studies ----------------------------------------------------------
@pytest.mark.parametrize("name, in_reproduction", [("robotics_quick", False), ("robotics_full", True)])
def test_robotics_studies_decide_their_claims(name, in_reproduction):
    """Both decide the claims in their own report; the full profile is part of the full reproduction
    (its verdicts in the committed reference), the quick one not of the quick reproduction."""
    from iocbench.report.studies import report_studies
    from iocbench.report.studyreport import report_study
    from iocbench.study import load_study

    study = load_study(name)
    profile = name.rpartition("_")[2]
    assert (name in {s.name for s in report_studies(profile)}) == in_reproduction
    claims = report_study(study, set()).report["claims"]
    assert {"robot_weights_recovered", "robot_noise_robust"} <= set(claims)
    table = paper_claims({"robotics": rows(truthful)}, {"robotics": ["robot_weights_recovered", "robot_noise_robust"]})
    assert set(table["verdict"]) == {S.HOLDS} and len(table) == 3 * len(ROBOTS)


def test_reproduction_key_must_be_a_boolean(tmp_path):
    from iocbench.study.spec import StudyError, load_study

    text = (
        'name = "r"\nsystems = ["spring1"]\nprofiles = ["constant"]\nTs = 0.1\nN = 10\nD_train = 2\nD_val = 1\n'
        'D_test = 1\n[[methods]]\nname = "spioc"\n[report]\nreproduction = "no"\n'
    )
    (tmp_path / "r.toml").write_text(text)
    with pytest.raises(StudyError, match="report.reproduction.*'no'.*true or false"):
        load_study(tmp_path / "r.toml")
