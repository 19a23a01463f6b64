"""The claims table is computed from results: fabricated results where TTD-IOC loses flip every verdict."""

import pytest
from report_fixtures import fabricated_frames

from iocbench.report.claims import paper_claims


@pytest.fixture(scope="module")
def tables():
    return paper_claims(fabricated_frames(True)).set_index("id"), paper_claims(fabricated_frames(False)).set_index("id")


def test_one_row_per_claim(tables):
    win, _ = tables
    assert len(win) == 7 and win.index.is_unique


def test_all_claims_hold_when_ttd_wins(tables):
    win, _ = tables
    assert (win["verdict"] == "holds").all(), win[["measured", "verdict"]].to_string()


def test_verdicts_flip_when_ttd_loses(tables):
    _, lose = tables
    for claim in (
        "ttd_below_spioc_sys1",
        "ttd_below_spioc_sys2",
        "generalises_Ts_N",
        "sliding_window_degrades",
        "larger_E_no_degradation",
        "unused_coefficients_zero",
    ):
        assert lose.loc[claim, "verdict"] == "does not hold", (claim, lose.loc[claim, "measured"])
    # E=1 still degrades vs E=2 but no longer beats spIOC: only part of that claim holds
    assert lose.loc["smaller_E_still_beats_spioc", "verdict"] == "partly"


def test_measured_numbers_come_from_the_rows(tables):
    win, _ = tables
    assert "1e-06" in win.loc["ttd_below_spioc_sys1", "measured"]
    assert "0.01" in win.loc["ttd_below_spioc_sys1", "measured"]


def test_no_data_is_reported_as_such():
    table = paper_claims({})
    assert (table["verdict"] == "no data").all()
