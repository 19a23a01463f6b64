"""Each claim's rule selects the cells its sentence is about; on fabricated rows where the selection
matters, the pooled rule (every row, the selection label dropped) gives another verdict.

Also: the paper's claims and the suite's own checks are two tables; identifiability separates what a
model cannot see by construction from what these data leave undetermined.
"""

import copy
import json

import numpy as np
import pandas as pd
import pytest
from report_fixtures import fabricated_frames

from iocbench.report.claims import by_kind, claims_markdown, paper_claims
from iocbench.report.claims import stats as S
from iocbench.report.claims.beyond import claim_literal_unused, claim_weights_identified, setting_of
from iocbench.report.claims.paper import (
    claim_generalises,
    claim_larger_E,
    claim_sliding_window_degrades,
    claim_ttd_below_spioc,
    claim_unused_coefficients,
    claim_validation_predicts_transfer,
)
from iocbench.report.claims.sources import PAPER


@pytest.fixture(scope="module")
def base():
    return fabricated_frames(True)


@pytest.fixture
def frames(base):
    return copy.deepcopy(base)


def pooled(frames, role, column="noise"):
    """The same rows with the selection label dropped: what the pooled rule saw."""
    out = dict(frames)
    out[role] = frames[role].drop(columns=[column])
    return out


def noisy_copy(df, **changes):
    """``df`` again at noise 0.01 (placed first, so a rule pairing the first row per seed takes it)."""
    noisy = df.copy()
    noisy["noise"] = 0.01
    noisy["cell_id"] = noisy["cell_id"].astype(str) + "-noisy"
    for col, fn in changes.items():
        noisy[col] = fn(noisy)
    return pd.concat([noisy, df], ignore_index=True)


# -- two tables ----------------------------------------------------------------------------------
def test_paper_claims_quote_their_sentence_and_the_rest_are_the_suites(base):
    table = paper_claims(base)
    kinds = by_kind(table)
    assert set(kinds["paper"]["id"]) == set(PAPER)
    assert (kinds["paper"]["quote"].str.len() > 30).all() and (kinds["paper"]["section"] != "").all()
    assert {"weights_identified_sys1", "literal_sys2_paper", "beta_inside_grid_noise"} <= set(kinds["suite"]["id"])
    md = claims_markdown(table)
    assert md.index("**The paper's claims** (8 claims") < md.index("**The suite's own checks**")
    assert '"In general, a better estimate in terms of validation error' in md


# -- the noise level: the paper's experiments are noise-free ---------------------------------------
def test_ttd_below_spioc_uses_noise_free_cells_only(frames):
    frames["compare"] = noisy_copy(
        frames["compare"], test_error=lambda d: np.where(d["method"] == "ttd-ioc", 1.0, 1e-3)
    )
    assert claim_ttd_below_spioc(frames, "sys1")["verdict"] == "holds"
    assert claim_ttd_below_spioc(pooled(frames, "compare"), "sys1")["verdict"] == "does not hold"
    assert "noise-free cells only" in claim_ttd_below_spioc(frames, "sys1")["basis"]


def test_larger_E_uses_the_papers_cells_only(frames):
    """E = 3 degraded on sys1 with noise: not the paper's E study."""
    frames["E"] = noisy_copy(frames["E"], test_error=lambda d: np.where(d["param_E"] == 3, 1.0, d["test_error"]))
    assert claim_larger_E(frames)["verdict"] == "holds"
    assert claim_larger_E(pooled(frames, "E"))["verdict"] == "partly"  # E = 3 degraded, E = 4 not


def test_generalisation_uses_noise_free_cells_only(frames):
    df = frames["transfer"]
    frames["transfer"] = noisy_copy(
        df, eval_error=lambda d: np.where(d["method"] == "ttd-ioc", 1.0, 1e-3) * (d["evaluated_on"] == "eval")
    )
    assert claim_generalises(frames)["verdict"] == "holds"
    assert claim_generalises(pooled(frames, "transfer"))["verdict"] == "does not hold"


# -- the settings that match the system ----------------------------------------------------------
def _with_unused(df, mask, ratio):
    est = [json.loads(e) for e in df["estimate"]]
    for e, m in zip(est, mask):
        if m and e["method"] == "ttd-ioc":
            A = np.asarray(e["model"]["A"])
            A[1, 2] = ratio * A[0, 2]  # weight index 2: constant in the truth
            e["model"]["A"] = A.tolist()
    out = df.copy()
    out["estimate"] = [json.dumps(e) for e in est]
    return out


def test_literal_unused_coefficients_per_system_on_its_own_settings(frames):
    """Large unused coefficients where sys1's settings ran on sys2, and in noisy cells: neither is the
    paper's setting; on each system's own settings, noise-free, they are small."""
    df = frames["literal"]
    wrong = df.assign(setting=[setting_of(r) for r in df.to_dict("records")])
    mask = ((wrong["system"] == "sys2") & (wrong["setting"] == "paper sys1")) | (wrong["noise"] > 0)
    frames["literal"] = _with_unused(df, mask.to_numpy(), 0.9)
    verdicts = {c["id"]: c["verdict"] for c in claim_literal_unused(frames)}
    assert verdicts == {
        "unused_coefficients_zero_literal_sys1": "holds",
        "unused_coefficients_zero_literal_sys2": "holds",
    }
    old = claim_unused_coefficients(pooled(frames, "literal"), role="literal", E_min=1)  # every row
    assert old["verdict"] == "does not hold"


def test_literal_unused_coefficients_fail_on_the_matching_cells(frames):
    df = frames["literal"]
    own = df.assign(setting=[setting_of(r) for r in df.to_dict("records")])
    mask = (own["system"] == "sys2") & (own["setting"] == "paper sys2") & (own["noise"] == 0)
    frames["literal"] = _with_unused(df, mask.to_numpy(), 0.9)
    verdicts = {c["id"]: c["verdict"] for c in claim_literal_unused(frames)}
    assert verdicts["unused_coefficients_zero_literal_sys2"] == "does not hold"
    assert verdicts["unused_coefficients_zero_literal_sys1"] == "holds"


def test_setting_of_tells_the_papers_numbers_as_relative_beta_apart():
    row = {"method": "ttd-ioc", "param_beta_scale": "relative", "param_omega_i": 0.11, "param_omega_f": 0.11}
    row |= {"param_omega_s": 0.0, "param_beta_i": 0.058, "param_beta_f": 0.061, "param_beta_s": 0.003}
    assert setting_of(row) == "paper sys2, relative beta"
    assert setting_of({**row, "param_beta_scale": "absolute"}) == "paper sys2"
    assert setting_of({**row, "param_beta_i": 0.0}) == "suite default"


# -- held-out test errors for the sliding window -------------------------------------------------
def test_sliding_window_is_judged_on_the_test_demos(frames):
    """On the validation demos (which chose its window) the window looks good; on the test demos its
    ratio to constant weights grows with k as the claim says."""
    df = frames["sliding"]
    sw = df["method"] == "sliding-window-kf"
    order = df["profile"].str[-1].astype(int)
    sp_test = df.loc[df["method"] == "spioc"].set_index(["profile", "seed"])["test_error"]
    key = list(zip(df["profile"], df["seed"]))
    sp_here = np.array([sp_test[k] for k in key])
    df.loc[sw, "test_error"] = (sp_here * (1 + order))[sw]  # test: relative advantage shrinks with k
    df.loc[sw, "val_error"] = (sp_here * 0.5 ** (1 + order))[sw]  # validation: it shrinks the other way
    assert claim_sliding_window_degrades(frames)["verdict"] == "holds"
    assert claim_sliding_window_degrades(frames, metric="val_error")["verdict"] != "holds"


# -- generalisation: within method and profile ---------------------------------------------------
def _anti_within_groups(df):
    """Within each (method, profile), the better validation error goes with the worse transfer; the
    methods' levels differ by 1e4, so a correlation pooled over methods stays positive."""
    df = df.copy()
    first = df["evaluated_on"] == "test"
    df.loc[first, "val_error"] = df.loc[first, "test_error"] * (1 + 0.1 * (5 - df.loc[first, "seed"])) ** 2
    return df


def test_generalisation_is_judged_within_method_and_profile(frames):
    frames["transfer"] = _anti_within_groups(frames["transfer"])
    result = claim_validation_predicts_transfer(frames)
    assert result["verdict"] == "does not hold", result["measured"]
    df = frames["transfer"]
    first = df[df["evaluated_on"] == "test"].set_index("cell_id")
    transfer = df[df["evaluated_on"] == "eval"].groupby("cell_id")["eval_error"].median()
    rho, p = S.spearman(first.loc[transfer.index, "val_error"], transfer)  # the old pooled rule
    assert rho >= 0.5 and p <= S.ALPHA


def test_generalisation_holds_within_groups(base):
    result = claim_validation_predicts_transfer(base)
    assert result["verdict"] == "holds" and "median 1.00" in result["measured"]


# -- identifiability: by construction vs by these data -------------------------------------------
def _per_step_rows(frames, unseen_count, rank_deficit):
    df = frames["compare"]
    rows = df[df["method"] == "spioc"].copy()
    rows["method"] = "per-step-kkt"
    rows["ident_model_p"] = 480
    rows["ident_model_rank"] = 480 - rank_deficit
    rows["ident_model_unseen_count"] = unseen_count
    rows["ident_model_unseen"] = "x1dot@0, x2@0, x2dot@0, x3@0, x3dot@0" if unseen_count else ""
    rows["ident_model_null"] = "x1dot@0, x2@0, x2dot@0, x3@0, x3dot@0"
    frames["compare"] = pd.concat([df, rows], ignore_index=True)
    return {"compare": frames["compare"]}


def test_undetermined_by_construction_is_not_a_failure(frames):
    result = claim_weights_identified(_per_step_rows(frames, 5, 5))
    sys1 = next(c for c in result if c["id"] == "weights_identified_sys1")
    assert sys1["verdict"] == "holds", sys1["measured"]
    assert "undetermined by construction: 5 coefficients" in sys1["measured"]


def test_undetermined_by_these_data_fails(frames):
    old_style = claim_weights_identified(_per_step_rows(copy.deepcopy(frames), 0, 5))  # nothing unseen
    assert next(c for c in old_style if c["id"] == "weights_identified_sys1")["verdict"] == "does not hold"
    more = claim_weights_identified(_per_step_rows(frames, 5, 6))  # one more than construction explains
    assert next(c for c in more if c["id"] == "weights_identified_sys1")["verdict"] == "does not hold"


def test_unseen_by_construction_is_the_step0_state_weights_of_a_per_step_model():
    from iocbench.core.identifiability import input_free_features, unseen_by_construction
    from iocbench.methods.per_step_kkt import PerStepKKT
    from iocbench.plugins import get_system

    sys1 = get_system("sys1")
    blind = input_free_features(sys1)
    assert blind == {0, 1, 2, 3, 4, 5}  # the state features; f1..f3 depend on the inputs
    t = np.tile(np.arange(4) * 0.1, (2, 1))
    basis, _, names = PerStepKKT.linear_basis({}, t, sys1.q, 0, 1.0, sys1.weight_names)
    assert unseen_by_construction(basis, names, blind) == ["x1dot@0", "x2@0", "x2dot@0", "x3@0", "x3dot@0"]
    const = np.zeros((2, 4, sys1.q, 1))
    const[:, :, 2, 0] = 1.0  # a constant weight touches every step
    assert unseen_by_construction(const, ["x2"], blind) == []


@pytest.mark.slow
def test_report_shows_two_tables_and_two_banner_counts(base, tmp_path):
    import re

    from iocbench.report.html import build_report

    summary = {}
    from html import unescape

    html = unescape(build_report(base, tmp_path / "r.html", summary=summary).read_text())
    head = html[html.index("<header") : html.index("</header>")]
    assert "The paper's claims, 8 claims:" in head and "The suite's own checks," in head
    paper = html[html.index('id="claims-paper"') : html.index('id="claims-suite"')]
    assert paper.count('<tr class="claim') == 8 and "<q>In general, a better estimate" in paper
    suite = html[html.index('id="claims-suite"') : html.index("</section>", html.index('id="claims-suite"'))]
    assert "weights_identified" not in suite and re.search(r"determine every weight", suite)
    # 5 seeds: the sign tests (p = 1/32 each) hold at the raw p; Holm's correction across the report's
    # claims keeps the claims without a p-value and the strongest tests, the rest are "partly"
    table = paper_claims(base)
    paper_table = table[table["kind"] == "paper"]
    assert (paper_table["verdict_raw"] == "holds").all()
    holds = int((paper_table["verdict"] == "holds").sum())
    line = f"the paper's claims: 8 claims: {holds} hold, {8 - holds} partly"
    assert 0 < holds < 8 and summary["line"].startswith(line)
    assert "p (Holm-adjusted)" in paper and "0.0312 (" in paper
