"""Typed claims (Claim, Verdict) and Holm's correction across a claims table: invalid values cannot be
built, and a verdict decided at 5 % uses the adjusted p."""

import math

import numpy as np
import pandas as pd
import pytest

from iocbench.report.claims import adjust, claims_markdown, claims_table, evaluate, largest_p
from iocbench.report.claims.stats import ALPHA, holm
from iocbench.report.claims.types import Claim, Verdict


def claim(**kw) -> Claim:
    return Claim(**{"id": "c", "claim": "x", "measured": "m", "verdict": "holds", "basis": "b", **kw})


def test_holm_adjusts_a_known_set():
    # sorted 0.005, 0.01, 0.03, 0.04: x4, x3, x2, x1 = 0.02, 0.03, 0.06, 0.04 -> running max 0.02, 0.03, 0.06, 0.06
    assert np.allclose(holm([0.01, 0.04, 0.03, 0.005]), [0.03, 0.06, 0.06, 0.02])
    assert np.allclose(holm([0.5, 0.6]), [1.0, 1.0])  # capped at 1
    got = holm([math.nan, 0.01, 0.02])  # NaN: no hypothesis, not counted in m = 2
    assert math.isnan(got[0]) and np.allclose(got[1:], [0.02, 0.02])
    assert holm([]).size == 0 and np.allclose(holm([0.03]), [0.03])
    assert np.allclose(holm([0.01, 0.01]), [0.02, 0.02])  # ties


def test_holm_never_lowers_a_p_and_keeps_the_order():
    rng = np.random.default_rng(0)
    p = rng.uniform(0, 0.2, 30)
    q = holm(p)
    assert np.all(q >= p) and np.all(q <= 1)
    order = np.argsort(p)
    assert np.all(np.diff(q[order]) >= 0)


def test_an_invalid_verdict_cannot_be_constructed():
    for bad in ("maybe", "hold", "", None, True, 1):
        with pytest.raises(ValueError) as err:
            claim(verdict=bad)
        assert "\n" not in str(err.value) and "'c'" in str(err.value) and "verdict" in str(err.value)
    with pytest.raises(ValueError):
        Verdict("yes")
    assert claim(verdict="does not hold").verdict is Verdict.FAILS and Verdict.HOLDS == "holds"
    for bad in ({"p": 1.5}, {"p": -0.1}, {"p": "0.01"}, {"measured": 3}, {"verdict_raw": "sure"}):
        with pytest.raises(ValueError):
            claim(**bad)


def test_claim_of_checks_a_claim_functions_dict():
    assert Claim.of({"id": "a", "claim": "x", "measured": "m", "verdict": "partly", "basis": "b"}).verdict == "partly"
    with pytest.raises(ValueError, match="unknown fields"):
        Claim.of({"id": "a", "claim": "x", "measured": "m", "verdict": "partly", "basis": "b", "extra": 1})
    with pytest.raises(ValueError, match="missing fields"):
        Claim.of({"id": "a", "claim": "x", "verdict": "partly"})
    with pytest.raises(ValueError, match="not a Claim or a dict"):
        Claim.of("holds")


def test_a_holds_decided_at_the_raw_p_is_partly_when_the_adjusted_p_exceeds_alpha():
    claims = [claim(id="a", p=0.01), claim(id="b", p=0.04), claim(id="c", p=0.03, verdict="does not hold")]
    claims.append(claim(id="d"))  # no p-value: decided by a threshold, untouched
    out = {c.id: c for c in adjust(claims)}
    assert np.isclose(out["a"].p_holm, 0.03) and out["a"].verdict == "holds"
    assert np.isclose(out["b"].p_holm, 0.06) and out["b"].verdict == "partly" and out["b"].verdict_raw == "holds"
    assert out["c"].verdict == "does not hold" and out["d"].verdict == "holds" and math.isnan(out["d"].p_holm)
    # alone, b holds: the correction is across the table it is in
    assert adjust([claim(id="b", p=0.04)])[0].verdict == "holds"


def test_the_table_corrects_as_one_family_even_when_concatenated_from_corrected_tables():
    one = claims_table([claim(id="a", p=0.02)])
    two = claims_table([claim(id="b", p=0.03)])
    assert (one["verdict"] == "holds").all() and (two["verdict"] == "holds").all()
    both = claims_table(pd.concat([one, two], ignore_index=True)).set_index("id")
    assert np.allclose(both["p_holm"], [0.04, 0.04]) and (both["verdict"] == "holds").all()
    three = claims_table(pd.concat([one, two, claims_table([claim(id="c", p=0.04)])], ignore_index=True))
    assert (three.set_index("id")["verdict"] == "partly").all()  # 0.06, 0.06, 0.06 > alpha
    raw = claims_table([claim(id="a", p=0.02), claim(id="b", p=0.03), claim(id="c", p=0.04)], correct=False)
    assert (raw["verdict"] == "holds").all() and raw["p_holm"].isna().all()
    kinds = claims_table([claim(id="a", p=0.02, kind="paper"), claim(id="b", p=0.03), claim(id="c", p=0.04)])
    assert list(kinds["verdict"]) == ["holds", "partly", "partly"]  # a family per table: a alone, b and c
    assert np.allclose(kinds["p_holm"], [0.02, 0.06, 0.06])
    md = claims_markdown(three.assign(kind="suite"))
    assert "| p (Holm-adjusted) |" in md and "0.02 (0.06)" in md


def test_largest_p_is_the_intersection_union_p():
    assert largest_p([0.01, 0.2, math.nan, None]) == 0.2 and math.isnan(largest_p([]))
    assert ALPHA == 0.05


def test_evaluate_types_what_a_claim_file_returns(tmp_path):
    from iocbench.report.registry import Context

    good = tmp_path / "good.py"
    good.write_text(
        "def check(ctx):\n"
        "    return {'id': 'mine', 'claim': 'x', 'measured': '1', 'verdict': 'holds', 'basis': 'b', 'p': 0.01}\n"
        "def bad(ctx):\n"
        "    return {'id': 'mine', 'claim': 'x', 'measured': '1', 'verdict': 'true', 'basis': 'b'}\n"
    )
    (c,) = evaluate([f"{good}:check"], Context({}))
    assert isinstance(c, Claim) and c.verdict is Verdict.HOLDS and c.kind == "suite" and c.p == 0.01
    # a claim file's invalid verdict is one warning naming the claim, and the claim is left out
    with pytest.warns(UserWarning, match=r"good\.py:bad' failed .*verdict 'true'"):
        assert evaluate([f"{good}:bad"], Context({})) == []


def test_paired_sign_test_counts_a_shared_draw_once():
    """stats.pair + below: 6 rows per method at 3 seeds x 2 settings; with their own draws 6 wins
    (p = 1/64, holds), sharing one draw per seed (pairing = "common") 3 pairs (p = 1/8, not significant)."""
    from iocbench.report.claims import stats as S

    def side(err, common):
        out = []
        for seed in range(3):
            for D in (3, 6):
                draw = seed if common else 10 * seed + D
                out.append(
                    {"seed": seed, "D_train": D, "status": "ok", "test_error": err * (1 + 0.1 * seed + 0.01 * D)}
                )
                out[-1].update({"seed_train": draw, "seed_val": draw + 1, "seed_test": draw + 2})
        return pd.DataFrame(out)

    for common, n, verdict in ((False, 6, "holds"), (True, 3, "partly")):
        p = S.pair(side(1e-3, common), side(1e-2, common), "test_error", keys=("seed", "D_train"))
        res = S.below(p)
        assert res["n"] == n and p["rows"] == 6 and res["wins"] == n and res["verdict"] == verdict
        assert np.isclose(res["p"], 0.5**n)
    assert (
        "3 sharing a draw"
        in S.below(S.pair(side(1e-3, True), side(1e-2, True), "test_error", ("seed", "D_train")))["text"]
    )
