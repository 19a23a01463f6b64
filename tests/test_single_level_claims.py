"""The single-level claims from fabricated rows (no solver runs): each comes out "holds", "does not hold"
(the rule failing on the rows it must reject), "partly" (a needed cell failed) and "no data"."""

import numpy as np
import pandas as pd

from iocbench.report.claims import single_level as sc

SYSTEMS, NOISE, SIZES, SEEDS = ("sys1", "sys2"), (0.0, 0.01), (5, 10), (0, 1, 2)


def rows(weight=1.1, time=1 / 30, sys2_time=None, tol=(1e-6, 1e-6), objective=1.0) -> pd.DataFrame:
    """One "ok" test row per (system, noise, D_train, seed, method); single-level's weight error, fit
    time and objective are ``weight``, ``time`` and ``objective`` times bilevel's (``sys2_time``
    overrides the time ratio on sys2); ``tol``: the (single-level, bilevel) stopping tolerances."""
    rng = np.random.default_rng(0)
    out = []
    for system in SYSTEMS:
        for noise in NOISE:
            for D in SIZES:
                for seed in SEEDS:
                    w, t = 0.1 * (1 + 0.05 * rng.random()), 2.0 * (1 + 0.05 * rng.random())
                    k_t = sys2_time if (system == "sys2" and sys2_time is not None) else time
                    runs = (("bilevel", 1.0, 1.0, tol[1], 1.0), ("single-level", weight, k_t, tol[0], objective))
                    for method, kw, kt, tl, ko in runs:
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
                                "weight_error_max": w * kw,
                                "fit_wall_s": t * kt,
                                "param_tol": tl,
                                "objective": 0.02 * ko,
                            }
                        )
    return pd.DataFrame(out)


def test_both_hold_when_single_level_is_close_and_faster():
    acc, speed = sc.claim_accuracy({"bilevel": rows()}), sc.claim_speed({"bilevel": rows()})
    assert acc.verdict == "holds" and speed.verdict == "holds", (acc, speed)
    assert "ratio 1.1, 6 pairs" in acc.measured and "sys1: speed-up bilevel / single-level 30" in speed.measured
    assert "over 6 pairs at tol 1e-06, 6 above 15x, 0 below" in speed.measured and speed.p == 0.5**6


def test_accuracy_fails_beyond_1_5x():
    assert sc.claim_accuracy({"bilevel": rows(weight=1.6)}).verdict == "does not hold"


def test_speed_tests_the_factor_the_sentence_names_not_just_faster():
    """2x faster held under the old rule (ratio below 1); the sentence says about 15x: it does not hold."""
    assert sc.claim_speed({"bilevel": rows(time=0.5)}).verdict == "does not hold"
    assert sc.claim_speed({"bilevel": rows(time=1.5)}).verdict == "does not hold"
    out = sc.claim_speed({"bilevel": rows(sys2_time=0.5)})
    assert out.verdict == "partly" and "sys2: speed-up bilevel / single-level 2 " in out.measured


def test_speed_compares_only_at_matched_stopping_criteria_and_the_same_optimum():
    """Ipopt at tol 1e-10 against the LM at 1e-6 is not compared (no data); pairs whose fits end at
    different objective values are left out (at best partly)."""
    out = sc.claim_speed({"bilevel": rows(tol=(1e-10, 1e-6))})
    assert out.verdict == "no data" and "stopping criteria not matched" in out.measured
    assert sc.claim_speed({"bilevel": rows().drop(columns=["param_tol"])}).verdict == "no data"
    df = rows()
    first = (df["method"] == "single-level") & (df["seed"] == 0)
    df.loc[first, "objective"] *= 1.01  # a different optimum at seed 0
    out = sc.claim_speed({"bilevel": df})
    assert out.verdict == "partly" and "2 pairs at different objectives left out" in out.measured
    assert "over 4 pairs" in out.measured
    assert sc.claim_speed({"bilevel": rows(objective=2.0)}).verdict == "no data"


def test_a_failed_cell_makes_it_partly_and_no_rows_no_data():
    df = rows()
    df.loc[(df["method"] == "single-level") & (df["noise"] > 0), "status"] = "failed"
    df.loc[(df["method"] == "single-level") & (df["noise"] > 0) & (df["seed"] > 0), "status"] = "ok"
    assert sc.claim_accuracy({"bilevel": df}).verdict == "partly"
    assert sc.claim_accuracy({}).verdict == "no data" and sc.claim_speed({}).verdict == "no data"


def test_registered_under_the_names_the_study_lists():
    from iocbench.report.registry import Context, get_claim
    from iocbench.study import load_study

    names = [n for n in load_study("beyond_bilevel_full").report["claims"] if n.startswith("single_level_")]
    assert names == ["single_level_accuracy", "single_level_speed"]
    ctx = Context({"bilevel": rows()}, "bilevel")
    got = [get_claim(n).fn(ctx) for n in names]
    assert [c.verdict if isinstance(c, dict) else c.verdict for c in got] == ["holds"] * 2
