"""The robustness study's claims, axes and figures on synthetic rows: each claim holds on rows that
support it, does not hold on rows that contradict it, and is "not decidable" (no data) where a side
cannot run; the severity of every axis is read from the rows."""

import json

import numpy as np
import pandas as pd
import pytest

from iocbench.report import board
from iocbench.report import severity as V
from iocbench.report.claims import robustness as R
from iocbench.report.figures.robustness import fig_robustness_breakdown, fig_robustness_breakdown_test

SEEDS = range(6)
POSITIONS = json.dumps({"observation": {"states": ["x1", "x2", "x3"]}})
XS = ["x1", "x2", "x3"]
NOISY_POSITIONS = json.dumps({"observation": {"states": ["x1", "x2", "x3"], "noise": 0.003}})
MPC = json.dumps({"demonstrator": {"kind": "mpc", "horizon": 5}})


def row(method, seed, err, profile="constant", scenario="", status="ok", reason=""):
    return {
        "system": "sys1", "profile": profile, "scenario": scenario, "Ts": 0.1, "N": 20, "D_train": 5, "D_val": 2,
        "D_test": 2, "noise": 0.0, "seed": seed, "method": method, "method_label": method, "status": status,
        "reason": reason, "weight_error_max": err if status == "ok" else np.nan, "test_error": err / 10,
        "weight_error_scale_free": err, "regret": err, "fit_wall_s": 0.1, "error_floor": 1e-12,
        "evaluated_on": "test",
    }  # fmt: skip


def frame(errors: dict, **kw) -> dict:
    """{"robustness": rows}: method -> error per seed (a number, or "n/a")."""
    rows = []
    for method, err in errors.items():
        for s in SEEDS:
            if err == "n/a":
                rows.append(row(method, s, np.nan, status="not applicable", reason="needs the full state", **kw))
            else:
                rows.append(row(method, s, err * (1 + 0.01 * s), **kw))
    return {"robustness": pd.DataFrame(rows)}


def only(claims):
    assert len(claims) == 1
    return claims[0]


def test_multiphase_claim_holds_fails_and_is_per_method():
    good = frame({"recovery-matrix": 0.01, "phase-ioc": 0.5, "spioc": 0.3, "maxent-ioc": 0.2}, profile="sys1_phases3")
    got = {c["id"]: c for c in R.claim_multiphase(good)}
    assert got["robust_multiphase_recovery-matrix"]["verdict"] == "holds"
    assert got["robust_multiphase_recovery-matrix"]["p"] <= 0.05
    assert got["robust_multiphase_phase-ioc"]["verdict"] == "does not hold"  # worse than both rivals
    # the same errors on a one-phase profile are not on the axis: nothing to decide
    flat = frame({"recovery-matrix": 0.01, "spioc": 0.3}, profile="constant")
    assert only(R.claim_multiphase(flat))["verdict"] == "no data"


def test_positions_only_claim_is_not_decidable_while_trajectory_matching_cannot_run():
    na = frame({"bilevel": "n/a", "spioc": "n/a", "ttd-ioc": "n/a"}, scenario=POSITIONS)
    c = only(R.claim_positions_only(na))
    assert c["verdict"] == "no data" and c["measured"].startswith("not decidable: bilevel not applicable")
    # once bilevel runs on partial observation: decided against the residual methods that run too
    ran = frame({"bilevel": 0.01, "spioc": 0.3, "ttd-ioc": 0.2}, scenario=POSITIONS)
    assert only(R.claim_positions_only(ran))["verdict"] == "holds"
    worse = frame({"bilevel": 0.5, "spioc": 0.3, "ttd-ioc": 0.2}, scenario=POSITIONS)
    assert only(R.claim_positions_only(worse))["verdict"] == "does not hold"
    # bilevel runs, no residual method can: not decidable, and the text says which
    alone = frame({"bilevel": 0.01, "spioc": "n/a"}, scenario=POSITIONS)
    c = only(R.claim_positions_only(alone))
    assert c["verdict"] == "no data" and "not decidable: spioc not applicable" in c["measured"]


def test_positions_only_claim_is_decided_on_the_noisy_axis_where_the_noise_free_one_ties():
    """Noise-free, both sides recover the weights to rounding (below the floor: ties the sign test drops);
    the noisy positions-only rows decide, for or against trajectory matching."""
    tied = frame({"bilevel": 1e-14, "smoothed": 1e-15}, scenario=POSITIONS)
    c = only(R.claim_positions_only(tied))
    assert c["verdict"] == "does not hold" and "0 wins, 6 ties, 0 losses" in c["measured"]

    def both(bilevel, smoothed):
        noisy = frame({"bilevel": bilevel, "smoothed": smoothed}, scenario=NOISY_POSITIONS)["robustness"]
        return {"robustness": pd.concat([tied["robustness"], noisy], ignore_index=True)}

    c = only(R.claim_positions_only(both(0.01, 0.03)))
    assert c["verdict"] == "holds" and "6 wins, 6 ties, 0 losses of 12 pairs" in c["measured"]
    assert "'states hidden, noisy'" in c["basis"]
    assert only(R.claim_positions_only(both(0.03, 0.01)))["verdict"] == "does not hold"


def test_suboptimal_claim_holds_and_fails():
    assert only(R.claim_suboptimal(frame({"maxent-ioc": 0.05, "spioc": 0.3}, scenario=MPC)))["verdict"] == "holds"
    worse = frame({"maxent-ioc": 0.5, "spioc": 0.3}, scenario=MPC)
    assert only(R.claim_suboptimal(worse))["verdict"] == "does not hold"
    assert only(R.claim_suboptimal(frame({"maxent-ioc": 0.05, "spioc": 0.3})))["verdict"] == "no data"  # nominal only


@pytest.mark.parametrize(
    "system, profile, scenario, axis, severity",
    [
        ("sys1", "constant", "", V.NOMINAL, 0.0),
        ("sys1", "constant", {"observation": {}}, V.NOMINAL, 0.0),
        ("sys1", "constant", {"observation": {"states": ["x1", "x2", "x3"]}}, "states hidden", 0.5),
        ("sys1", "constant", {"observation": {"states": XS, "noise": 0.003}}, "states hidden, noisy", 0.5),
        ("sys1", "constant", {"observation": {"states": XS, "noise": 0.0}}, "states hidden", 0.5),
        ("sys1", "constant", {"observation": {"states": XS, "every": 2, "noise": 0.01}}, V.COMBINED, np.nan),
        ("sys1", "constant", {"observation": {"every": 4}}, "every k", 4.0),
        ("sys1", "constant", {"observation": {"missing": 0.3}}, "missing", 0.3),
        ("sys1", "constant", {"observation": {"noise": {"x1": 0.001, "x1dot": 0.01}}}, "noise per channel", 0.01),
        ("sys1", "constant", {"observation": {"outliers": {"fraction": 0.1, "scale": 0.05}}}, "outliers", 0.1),
        ("sys1", "constant", {"observation": {"outliers": {"fraction": 0.0, "scale": 0.05}}}, V.NOMINAL, 0.0),
        ("sys1", "constant", {"demonstrator": {"kind": "mpc", "horizon": 5}}, "MPC demonstrator", 0.2),
        ("sys1", "constant", {"demonstrator": {"kind": "noisy", "actuation_noise": 0.2}}, "noisy demonstrator", 0.2),
        ("sys1", "constant", {"demonstrator": {"kind": "noisy", "actuation_noise": 0.0}}, V.NOMINAL, 0.0),
        ("sys1", "constant", {"mismatch": {"m1": 1.5, "m2": 1.5}}, "model mismatch", 0.5),
        ("sys1", "constant", {"mismatch": {"m1": 1.0}}, V.NOMINAL, 0.0),
        ("sys1", "sys1_phases4", "", "multiphase weights", 4.0),
        ("planar-reach", "reach_brake", "", "multiphase weights", 2.0),
        ("sys1", "theta_m1", "", V.NOMINAL, 0.0),
        ("sys1", "sys1_phases2", {"observation": {"every": 2}}, V.COMBINED, np.nan),
    ],
)
def test_axis_and_severity_of_a_row(system, profile, scenario, axis, severity):
    sc = json.dumps(scenario) if isinstance(scenario, dict) else scenario
    got = V.annotate(pd.DataFrame([{"system": system, "profile": profile, "scenario": sc}]))
    assert got["axis"][0] == axis
    assert got["severity"][0] == pytest.approx(severity, nan_ok=True)


def _study_rows():
    rows = []
    for method, base in (("spioc", 0.01), ("bilevel", 0.02)):
        for s in SEEDS[:2]:
            rows.append(row(method, s, base))
            for k, sc in ((2, {"observation": {"every": 2}}), (4, {"observation": {"every": 4}})):
                rows.append(row(method, s, base * k * (3 if method == "spioc" else 1), scenario=json.dumps(sc)))
            rows.append(row(method, s, base * 5, profile="sys1_phases3"))
            rows.append(row(method, s, 0, scenario=POSITIONS, status="not applicable", reason="needs the full state"))
    return pd.DataFrame(rows)


def test_axis_rows_put_the_nominal_cells_on_every_axis():
    panels = V.axis_rows(_study_rows())
    assert list(panels) == ["states hidden", "every k", "multiphase weights"]
    assert sorted(panels["every k"]["severity"].unique()) == [0.0, 2.0, 4.0]
    assert (panels["multiphase weights"]["severity"] == 0).sum() == 4  # 2 methods x 2 seeds of nominal


def test_a_leaderboard_per_axis():
    lb = board.axis_frame(_study_rows(), n_boot=20)
    assert set(lb["axis"]) == {"states hidden", "every k", "multiphase weights"}
    every = lb[lb["axis"] == "every k"]
    assert list(every["method"])[0] == "bilevel"  # 3x worse than bilevel at every severity, better at nominal
    hidden = lb[lb["axis"] == "states hidden"]
    assert (hidden["not applicable runs"] == 2).all()
    # a study without robustness axes gets no per-axis table
    assert board.axis_frame(_study_rows().assign(scenario="", profile="constant")).empty


def test_breakdown_figures_draw_one_panel_per_axis():
    df = _study_rows()
    for fn in (fig_robustness_breakdown, fig_robustness_breakdown_test):
        fig = fn(df)
        titles = [ax.get_title() for ax in fig.axes]
        assert titles[0] == "states hidden (4 runs n/a)" and titles[1:] == ["every k", "multiphase weights"]
        ticks = [t.get_text() for t in fig.axes[1].get_xticklabels()]
        assert ticks == ["nominal", "every 2", "every 4"]
    empty = fig_robustness_breakdown(df.assign(scenario="", profile="constant"))
    assert "no results" in empty.axes[0].texts[0].get_text()


def test_the_leaderboard_of_a_robustness_study_has_its_per_axis_table():
    headings = [t.get("heading") for t in board.leaderboard_tables(_study_rows(), "k")]
    assert "By robustness axis" in headings
    flat = _study_rows().assign(scenario="", profile="constant")
    assert "By robustness axis" not in [t.get("heading") for t in board.leaderboard_tables(flat, "k")]
