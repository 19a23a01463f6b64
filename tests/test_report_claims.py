"""The claims table is computed from results by rules that can fail.

For every claim: fabricated rows on which it holds, rows on which it does not hold, and rows on
which it has no data; plus the cases the earlier rules passed too easily (a failed profile, a tie at
the 9th significant digit, 1 of 18 transfer points, an absolute floor of 1e-6, a missing E, a
coefficient check on one column, the sliding-window rule on constant weights).
"""

import numpy as np
import pandas as pd
import pytest
from report_fixtures import fabricated_frames

from iocbench.report.claims import paper_claims
from iocbench.report.claims import stats as S
from iocbench.report.claims.paper import claim_sliding_window_degrades
from iocbench.report.studies import claim_specs

ALL_IDS = {
    "ttd_below_spioc_sys1",
    "ttd_below_spioc_sys2",
    "weights_identified_sys1",
    "weights_identified_sys2",
    "weights_identified_spring1",
    "sliding_window_degrades",
    "larger_E_no_degradation",
    "smaller_E_still_beats_spioc",
    "unused_coefficients_zero",
    "generalises_Ts_N",
    "validation_predicts_transfer",
    "beta_inside_grid_noise",
    "literal_sys1_paper",
    "literal_sys1_relative",
    "literal_sys1_default",
    "literal_sys2_paper",
    "literal_sys2_relative",
    "literal_sys2_default",
    "literal_lasso_exercised",
    "unused_coefficients_zero_literal_sys1",
    "unused_coefficients_zero_literal_sys2",
    *(f"selection_edges_{role}" for role in ("compare", "E", "literal", "sliding", "transfer", "noise")),
}


SPECS = claim_specs("quick")


#: roles whose claims have their own fabricated-row tests (tests/test_robustness_claims.py)
OWN_TESTS = ("robustness",)


def verdicts(frames, *roles) -> pd.Series:
    """Verdicts of the claims of ``roles`` (default: every claim of the reproduction but those of
    OWN_TESTS, which these fabricated frames do not cover)."""
    specs = {r: SPECS[r] for r in (roles or [r for r in SPECS if r not in OWN_TESTS])}
    return paper_claims(frames, specs).set_index("id")["verdict"]


@pytest.fixture(scope="module")
def tables():
    return verdicts(fabricated_frames(True)), verdicts(fabricated_frames(False))


def test_one_row_per_claim(tables):
    win, _ = tables
    assert set(win.index) == ALL_IDS and win.index.is_unique


def test_all_claims_hold_when_ttd_wins():
    """With 8 seeds every sign test survives Holm's correction across the table (p = 1/256 each)."""
    win = verdicts(fabricated_frames(True, seeds=range(8)))
    assert (win == "holds").all(), win[win != "holds"]


def test_holm_turns_holds_at_the_raw_p_into_partly_when_the_adjusted_p_is_above_alpha(tables):
    """5 seeds: every paired sign test gives p = 1/32 < 0.05, but not after Holm's correction across the
    table's p-values: those claims are "holds" at the raw p and "partly" in the table."""
    table = paper_claims(fabricated_frames(True))
    tested = table[np.isfinite(table["p"].astype(float))]
    assert len(tested) >= 5 and (tested["verdict_raw"] == "holds").all()
    for _, g in tested.groupby("kind"):  # one family per table: the paper's claims, the suite's checks
        assert np.allclose(g["p_holm"], S.holm(g["p"]))
    weak = tested[tested["p_holm"].astype(float) > S.ALPHA]
    assert len(weak) and (weak["verdict"] == "partly").all()
    strong = table[~table.index.isin(weak.index)]
    assert (strong["verdict"] == strong["verdict_raw"]).all()
    win, _ = tables
    assert set(win[win == "partly"].index) == set(weak["id"])


def test_verdicts_fail_when_ttd_loses(tables):
    _, lose = tables
    expected_fail = ALL_IDS - {"smaller_E_still_beats_spioc", "validation_predicts_transfer"}
    for claim in expected_fail:
        assert lose[claim] == "does not hold", claim
    # E=1 still degrades vs E=2 but no longer beats spIOC: only part of that claim holds
    assert lose["smaller_E_still_beats_spioc"] == "partly"


def test_basis_is_stated_next_to_every_verdict():
    table = paper_claims(fabricated_frames(True))
    assert table["basis"].str.len().min() > 40


def test_no_data_is_reported_as_such():
    table = paper_claims({})
    assert (table["verdict"] == "no data").all()


def _failed(df, mask):
    df = df.copy()
    df.loc[mask, "status"] = "failed"
    for col in ("val_error", "test_error", "eval_error"):
        df.loc[mask, col] = np.nan
    return df


@pytest.mark.parametrize(
    "role,claim_id,mask",
    [
        ("compare", "ttd_below_spioc_sys1", lambda df: df["method"] == "ttd-ioc"),
        ("compare", "ttd_below_spioc_sys2", lambda df: df["method"] == "spioc"),
        ("sliding", "sliding_window_degrades", lambda df: df["method"] == "sliding-window-kf"),
        ("E", "larger_E_no_degradation", lambda df: df["param_E"] >= 2),
        ("E", "smaller_E_still_beats_spioc", lambda df: df["method"] == "ttd-ioc"),
        ("E", "unused_coefficients_zero", lambda df: df["method"] == "ttd-ioc"),
        ("transfer", "generalises_Ts_N", lambda df: df["method"] == "ttd-ioc"),
        ("transfer", "validation_predicts_transfer", lambda df: df["seed"] >= 1),
        ("noise", "beta_inside_grid_noise", lambda df: df["method"] == "ttd-ioc"),
        ("literal", "literal_sys1_paper", lambda df: df["method"] == "ttd-ioc"),
        ("literal", "literal_sys1_default", lambda df: df["method"] == "ttd-ioc"),
        ("literal", "literal_sys2_paper", lambda df: df["method"] == "spioc"),
        ("literal", "literal_sys2_default", lambda df: df["method"] == "spioc"),
        ("literal", "literal_lasso_exercised", lambda df: df["method"] == "ttd-ioc"),
        ("literal", "literal_sys1_relative", lambda df: df["method"] == "ttd-ioc"),
        ("literal", "unused_coefficients_zero_literal_sys1", lambda df: df["method"] == "ttd-ioc"),
        ("literal", "unused_coefficients_zero_literal_sys2", lambda df: df["method"] == "ttd-ioc"),
        ("E", "selection_edges_E", lambda df: df["method"] == "ttd-ioc"),
        ("sliding", "selection_edges_sliding", lambda df: df["method"] == "sliding-window-kf"),
    ],
)
def test_failed_cells_give_no_data(role, claim_id, mask):
    frames = fabricated_frames(True)
    frames[role] = _failed(frames[role], mask(frames[role]))
    assert verdicts(frames, role)[claim_id] == "no data"


@pytest.mark.parametrize("system", ["sys1", "sys2", "spring1"])
def test_identifiability_no_data_without_the_diagnostic(system):
    frames = fabricated_frames(True)
    for role, df in frames.items():
        frames[role] = _failed(df, df["system"] == system)
    assert verdicts(frames, "compare")[f"weights_identified_{system}"] == "no data"


# -- the cases the earlier rules passed -----------------------------------------------------------
def test_failed_profiles_are_never_holds():
    """TTD-IOC failed on theta_m2 and theta_m3: one profile left is not the claim."""
    frames = fabricated_frames(True)
    df = frames["compare"]
    frames["compare"] = _failed(df, (df["method"] == "ttd-ioc") & (df["profile"] != "theta_m1"))
    assert verdicts(frames, "compare")["ttd_below_spioc_sys1"] == "partly"
    one_seed = fabricated_frames(True)
    df = one_seed["compare"]
    one_seed["compare"] = _failed(df, (df["method"] == "ttd-ioc") & (df["seed"] == 3))
    assert verdicts(one_seed, "compare")["ttd_below_spioc_sys1"] == "partly"  # a missing seed


def test_a_tie_at_the_ninth_digit_is_not_a_win():
    """The paper's settings on sys2: 2.0556581768e-4 (TTD) vs 2.0556581827e-4 (spIOC)."""
    frames = fabricated_frames(True)
    df = frames["compare"]
    df.loc[df["method"] == "ttd-ioc", "test_error"] = 2.0556581768e-4
    df.loc[df["method"] == "spioc", "test_error"] = 2.0556581827e-4
    assert verdicts(frames, "compare")["ttd_below_spioc_sys2"] == "does not hold"
    assert S.outcomes([2.0556581768e-4], [2.0556581827e-4], [1e-8]).tolist() == [0]


def test_one_seed_is_not_significant():
    frames = fabricated_frames(True, seeds=(0,))
    v = verdicts(frames, "compare", "transfer")
    assert v["ttd_below_spioc_sys1"] == "partly" and v["generalises_Ts_N"] == "partly"


def test_generalisation_needs_every_point():
    """TTD-IOC below spIOC at 1 of the 12 (profile, Ts, N) points only."""
    frames = fabricated_frames(True)
    df = frames["transfer"]
    keep = (df["profile"] == "theta_m1") & (df["eval_Ts"] == 0.05)
    lose = (df["method"] == "ttd-ioc") & (df["evaluated_on"] == "eval") & ~keep
    df.loc[lose, "eval_error"] = 1.0
    assert verdicts(frames, "transfer")["generalises_Ts_N"] == "does not hold"  # 11 of 12 points fail


def test_larger_E_floor_is_the_errors_precision_not_1e_6():
    """E = 3 at 3e7 times the E = 2 error (1e-14 -> 3e-7) is degraded: the floor is ~1e-8."""
    frames = fabricated_frames(True)
    df = frames["E"]
    df.loc[df["param_E"] == 2, "test_error"] = 1e-14
    df.loc[df["param_E"] == 3, "test_error"] = 3e-7
    assert verdicts(frames, "E")["larger_E_no_degradation"] == "does not hold"


def test_larger_E_missing_E3_is_not_holds():
    frames = fabricated_frames(True)
    frames["E"] = frames["E"][frames["E"]["param_E"] != 3]
    assert verdicts(frames, "E")["larger_E_no_degradation"] == "partly"


def test_smaller_E_does_not_hold_when_E1_neither_degrades_nor_beats_spioc():
    frames = fabricated_frames(True)
    df = frames["E"]
    df.loc[df["param_E"] == 1, "test_error"] = df.loc[df["param_E"] == 2, "test_error"].to_numpy()
    df.loc[df["method"] == "spioc", "test_error"] = 1e-9
    assert verdicts(frames, "E")["smaller_E_still_beats_spioc"] == "does not hold"


def test_unused_coefficients_checks_every_column():
    """Only a constant weight's column has a large unused pair (the varying weight's is clean)."""
    import json

    frames = fabricated_frames(True)
    df = frames["E"]
    est = [json.loads(e) for e in df["estimate"]]
    for e in est:
        if e["method"] == "ttd-ioc":
            A = np.asarray(e["model"]["A"])
            A[1, 2] = 0.5 * A[0, 2]  # weight x2: constant in the truth
            e["model"]["A"] = A.tolist()
    df["estimate"] = [json.dumps(e) for e in est]
    assert verdicts(frames, "E")["unused_coefficients_zero"] == "does not hold"


def test_sliding_rule_does_not_hold_on_constant_weights():
    """spIOC's error also grows with k; the rule asks the window to add something over constant weights."""
    frames = fabricated_frames(True)
    result = claim_sliding_window_degrades(frames, method="spioc", baseline="spioc")
    assert result["verdict"] != "holds"


def test_validation_error_anti_correlated_with_transfer_does_not_hold():
    frames = fabricated_frames(True)
    df = frames["transfer"]
    first = df["evaluated_on"] == "test"
    df.loc[first, "val_error"] = 1.0 / df.loc[first, "test_error"]
    assert verdicts(frames, "transfer")["validation_predicts_transfer"] == "does not hold"


def test_measured_numbers_come_from_the_rows(tables):
    table = paper_claims(fabricated_frames(True)).set_index("id")
    assert "1.2e-06" in table.loc["ttd_below_spioc_sys1", "measured"]
    assert "0.012" in table.loc["ttd_below_spioc_sys1", "measured"]


def test_sign_test_and_interval():
    assert S.sign_test(5, 0) == pytest.approx(1 / 32)
    assert S.sign_test(0, 0) == 1.0
    med, lo, hi = S.median_interval([1.0, 2.0, 3.0, 4.0, 5.0])
    assert (med, lo, hi) == (3.0, 1.0, 5.0)
    assert S.combine(["holds", "no data"]) == "partly" and S.combine(["no data"]) == "no data"
