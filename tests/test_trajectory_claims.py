"""The trajectory-matching claims are computed from the rows: fabricated rows (no solver runs) on which
each claim comes out "holds", "does not hold", "partly" (a needed cell failed or missing) and "no data"."""

import numpy as np
import pandas as pd
import pytest

from iocbench.report.claims import trajectory as tc

CLAIMS = {
    "beats": tc.claim_beats_best_residual,
    "cost": tc.claim_gain_and_cost,
    "weights": tc.claim_weight_error,
}
SYSTEMS, NOISE, SIZES, SEEDS = ("sys1", "sys2"), (0.0, 0.01, 0.03), (5, 20), (0, 1, 2)
RESIDUAL_ERR = {"ttd-ioc": 1.0, "spioc": 3.0, "per-step-kkt": 10.0}  # x noise; TTD-IOC the best residual


def rows(err=0.8, weight=1.2, time=3.0, jitter=0.05) -> pd.DataFrame:
    """One "ok" test row per (system, noise, D_train, seed, method); bilevel's test error, weight error
    and fit time are ``err``, ``weight``, ``time`` times TTD-IOC's (each pair jittered by a seeded
    relative ``jitter`` so no two cells are alike)."""
    rng = np.random.default_rng(0)
    out = []
    for system in SYSTEMS:
        for noise in NOISE:
            for D in SIZES:
                for seed in SEEDS:
                    base = max(noise, 1e-14) * (1 + jitter * rng.random())
                    for method, k in {**RESIDUAL_ERR, "bilevel": err}.items():
                        out.append(
                            {
                                "status": "ok",
                                "evaluated_on": "test",
                                "system": system,
                                "profile": "theta_m1",
                                "noise": noise,
                                "D_train": D,
                                "seed": seed,
                                "method": method,
                                "test_error": base * k,
                                "weight_error_max": 0.1 * (weight if method == "bilevel" else 1.0),
                                "fit_wall_s": 2.0 * (time if method == "bilevel" else 1.0),
                            }
                        )
    return pd.DataFrame(out)


def verdicts(df) -> dict:
    frames = {} if df is None else {"bilevel": df}
    return {name: fn(frames).verdict for name, fn in CLAIMS.items()}


def test_every_claim_holds_when_bilevel_wins_cheaply():
    out = {name: fn({"bilevel": rows()}) for name, fn in CLAIMS.items()}
    assert {k: v.verdict for k, v in out.items()} == dict.fromkeys(CLAIMS, "holds"), out
    # the measured text carries the rows' numbers: 6 of 6 paired wins (2 D_train x 3 seeds), ratio ~0.8
    assert "vs ttd-ioc 6 wins / 0 losses / 0 ties" in out["beats"].measured
    assert "median ratio 0.8" in out["beats"].measured
    assert "fit-time ratio 3 " in out["cost"].measured


def test_every_claim_fails_when_bilevel_is_worse_and_slow():
    assert verdicts(rows(err=1.5, weight=2.0, time=30.0)) == dict.fromkeys(CLAIMS, "does not hold")


def test_the_cost_limit_alone_can_fail_the_cost_claim():
    assert verdicts(rows(time=30.0))["cost"] == "does not hold"
    assert verdicts(rows(time=30.0))["beats"] == "holds"


def test_ties_within_the_tolerance_are_not_wins():
    """Bilevel 0.5 % below TTD-IOC everywhere: inside the 1 % tie band, so no point is won and no gain."""
    out = tc.claim_beats_best_residual({"bilevel": rows(err=0.995, jitter=0.0)})
    assert out.verdict == "does not hold", out
    assert "0 wins / 0 losses / 6 ties" in out.measured
    assert tc.claim_gain_and_cost({"bilevel": rows(err=0.995)}).verdict == "does not hold"


def test_too_few_pairs_do_not_pass_the_sign_test():
    """Three wins out of three pairs (p = 1/8) are not significant at 5 %."""
    df = rows()
    df = df[df["D_train"] == 5]
    df = df[df["seed"] < 2 + (df["system"] == "sys2")]  # sys1: 2 seeds x 1 D; sys2: 3 seeds x 1 D
    assert verdicts(df)["beats"] == "does not hold"


def test_a_better_residual_method_is_the_rival():
    """When spIOC is the best residual method somewhere, bilevel is compared with it there."""
    df = rows()
    sp = df["method"] == "spioc"
    df.loc[sp, "test_error"] = df.loc[sp, "test_error"] / 10  # spIOC now 0.3x noise: below bilevel's 0.8x
    out = tc.claim_beats_best_residual({"bilevel": df})
    assert out.verdict == "does not hold" and "vs spioc 0 wins / 6 losses" in out.measured, out


def test_only_some_points_won_is_partly():
    df = rows()
    worse = (df["method"] == "bilevel") & (df["system"] == "sys2")
    df.loc[worse, ["test_error", "weight_error_max"]] *= 2.0
    assert verdicts(df) == dict.fromkeys(CLAIMS, "partly")


@pytest.mark.parametrize("how", ["failed", "missing", "nan"])
def test_a_failed_or_missing_cell_never_holds(how):
    df = rows()
    cell = (df["method"] == "bilevel") & (df["system"] == "sys1") & (df["noise"] == 0.01)
    cell &= (df["D_train"] == 5) & (df["seed"] == 0)
    if how == "failed":
        df.loc[cell, ["status", "test_error", "weight_error_max", "fit_wall_s"]] = ["failed", np.nan, np.nan, np.nan]
    elif how == "missing":
        df = df[~cell]
    else:
        df.loc[cell, ["test_error", "weight_error_max", "fit_wall_s"]] = np.nan
    out = {name: fn({"bilevel": df}) for name, fn in CLAIMS.items()}
    assert {k: v.verdict for k, v in out.items()} == dict.fromkeys(CLAIMS, "partly"), out
    assert all("sys1 @ 0.01" in v.measured.split("incomplete")[1] for v in out.values())


def test_a_failed_residual_rival_also_makes_it_incomplete():
    df = rows()
    df.loc[(df["method"] == "spioc") & (df["system"] == "sys2") & (df["seed"] == 1), "status"] = "failed"
    assert verdicts(df)["beats"] == "partly"


def test_no_bilevel_rows_is_no_data():
    df = rows()
    assert verdicts(df[df["method"] != "bilevel"]) == dict.fromkeys(CLAIMS, "no data")


def test_noise_free_cells_alone_are_no_data():
    df = rows()
    assert verdicts(df[df["noise"] == 0]) == dict.fromkeys(CLAIMS, "no data")


def test_no_rows_is_no_data():
    assert verdicts(None) == dict.fromkeys(CLAIMS, "no data")
    assert verdicts(pd.DataFrame()) == dict.fromkeys(CLAIMS, "no data")


def test_registered_under_the_names_the_study_lists():
    from iocbench.report.registry import Context, get_claim
    from iocbench.study import load_study

    listed = load_study("beyond_bilevel_full").report["claims"]
    assert "selection_edges" in listed  # the grids' edge check (tests/test_selection_edges.py)
    names = [n for n in listed if n.startswith("bilevel_")]
    ctx = Context({"bilevel": rows()}, "bilevel")
    assert [get_claim(n).fn(ctx).verdict for n in names] == ["holds"] * 3


def with_draws(df: pd.DataFrame, common: bool) -> pd.DataFrame:
    """The rows with the seed columns a study stores: independent draws per (system, noise, D_train,
    seed), or under common random numbers one draw per seed (shared by both D_train and noise levels)."""
    parts = ["seed"] if common else ["system", "noise", "D_train", "seed"]
    ident = df[parts].astype(str).agg("/".join, axis=1)
    return df.assign(**{f"seed_{r}": ident.map(lambda s, r=r: hash((s, r)) & 0xFFFF) for r in ("train", "val", "test")})


def test_paired_tests_count_independent_draws_only():
    """3 seeds x 2 D_train: 6 independent pairs give p = 1/64 < 0.05; the same 6 pairs sharing 3 draws
    (pairing = "common") are 3 pairs, p = 1/8: the sign test must not count a draw twice."""
    own = tc.claim_beats_best_residual({"bilevel": with_draws(rows(), common=False)})
    assert own.verdict == "holds" and "6 wins / 0 losses" in own.measured
    shared = tc.claim_beats_best_residual({"bilevel": with_draws(rows(), common=True)})
    assert shared.verdict == "does not hold" and "3 wins / 0 losses" in shared.measured
    assert "p 0.125" in shared.measured and shared.p == 0.125
    here = with_draws(rows(), common=True).query("system == 'sys1' and noise == 0.01")
    pairs, _ = tc.paired(here, "bilevel", "ttd-ioc", "test_error")
    assert len(pairs) == 6 and len(tc.once(pairs, "bilevel", "ttd-ioc")) == 3
    for name in ("cost", "weights"):  # the other claims count draws the same way: "partly" texts aside, 3 pairs
        out = CLAIMS[name]({"bilevel": with_draws(rows(), common=True)})
        assert out.verdict == "holds"
    cost = tc.claim_gain_and_cost({"bilevel": with_draws(rows(), common=True)}).measured
    assert "(3 pairs)" in cost and "(12 pairs)" in tc.claim_gain_and_cost({"bilevel": rows()}).measured
