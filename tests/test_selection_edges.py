"""The selection-edge check: a validation-selected hyperparameter at its grid's edge, where the error
still fell toward the edge, in 10 % of a study's cells or more fails it; ties and natural bounds
(beta = 0, a window of the whole horizon, the shortest informative window, stride 1) are not edges."""

import json

import pandas as pd

from iocbench.report.claims.grids import candidates, claim_selection_edges, edge_table, edges


def ttd_estimate(errors, chosen):
    per_beta = [{"beta": 0.01 * k, "val_error": e} for k, e in enumerate(errors)]
    return {"method": "ttd-ioc", "model": {"per_beta": per_beta, "beta": chosen}}


def test_ttd_beta_edges():
    at_top = ttd_estimate([3.0, 2.0, 1.0], 0.02)
    assert edges(*candidates(at_top)) == {"beta": "high"}
    flat = ttd_estimate([3.0, 1.0, 1.0 - 1e-6], 0.02)  # within the tie tolerance: not needed
    assert edges(*candidates(flat)) == {"beta": ""}
    zero = ttd_estimate([1.0, 2.0, 3.0], 0.0)  # beta = 0 is a natural bound
    assert edges(*candidates(zero)) == {"beta": ""}
    inside = ttd_estimate([3.0, 1.0, 2.0], 0.01)
    assert edges(*candidates(inside)) == {"beta": ""}


def test_ttd_pruned_beta_counts_by_its_error_bound():
    """TTD-IOC's beta line search records a pruned beta's lower bound (val_error None, val_error_bound above
    twice the least error): the candidates carry it, and the edge rule is decided by the bound as by the
    error (a bound within the tie tolerance would be no edge)."""
    at_top = ttd_estimate([3.0, 2.5, 1.0], 0.02)
    pruned = ttd_estimate([3.0, None, 1.0], 0.02)
    pruned["model"]["per_beta"][1]["val_error_bound"] = 2.1  # 1.0 < 2.1 <= 2.5: what the pruning records
    assert candidates(pruned)[0][1]["val_error_bound"] == 2.1
    assert edges(*candidates(pruned)) == edges(*candidates(at_top)) == {"beta": "high"}
    tie = ttd_estimate([3.0, None, 1.0], 0.02)
    tie["model"]["per_beta"][1]["val_error_bound"] = 1.0 + 1e-6
    assert edges(*candidates(tie)) == {"beta": ""}
    low = ttd_estimate([1.0, None, None], 0.0)  # beta = 0 chosen, the others pruned: a natural bound
    for e, b in zip(low["model"]["per_beta"][1:], (2.5, 4.0)):
        e["val_error_bound"] = b
    assert edges(*candidates(low)) == {"beta": ""}
    inside = ttd_estimate([None, 1.0, None], 0.01)
    inside["model"]["per_beta"][0]["val_error_bound"] = inside["model"]["per_beta"][2]["val_error_bound"] = 2.2
    assert edges(*candidates(inside)) == {"beta": ""}


def sw_estimate(window, q, errs):
    """A sliding-window selection table over windows (5, 10, 60) x q (1e-4, 1e-2), stride 1."""
    table = [
        {"window": M, "stride": 1, "smoother": True, "q_process": qq, "val_error": errs[(M, qq)]}
        for M in (5, 10, 60)
        for qq in (1e-4, 1e-2)
    ]
    return {"model": {"selection": table, "window": window, "q_process": q, "stride": 1, "smoother": True}}


def test_sliding_window_edges_along_the_chosen_slice():
    errs = {(5, 1e-4): 1.0, (5, 1e-2): 2.0, (10, 1e-4): 1.5, (10, 1e-2): 2.5, (60, 1e-4): 3.0, (60, 1e-2): 3.0}
    est = sw_estimate(5, 1e-4, errs)
    assert edges(*candidates(est), N=60, min_window=3) == {"window": "low", "q_process": "low"}
    assert edges(*candidates(est), N=60, min_window=5)["window"] == ""  # the shortest informative window
    errs60 = {**errs, (60, 1e-4): 0.5}
    assert edges(*candidates(sw_estimate(60, 1e-4, errs60)), N=60, min_window=3) == {"window": ""}  # the horizon


def test_a_process_noise_of_independent_windows_is_a_natural_bound():
    """Noise-free, the error keeps falling as q grows (the walk's pull between windows ~ 1/q): a top of
    1e6 stands for independent windows (q -> inf) and is no edge; a top of 100 is one."""

    def est(qs):
        table = [{"window": 3, "stride": 1, "q_process": q, "val_error": 1.0 / (1.0 + q)} for q in qs]
        return {"model": {"selection": table, "window": 3, "q_process": qs[-1], "stride": 1}}

    assert edges(*candidates(est([0.0, 1.0, 100.0])), N=60, min_window=2) == {"q_process": "high"}
    assert edges(*candidates(est([0.0, 1e4, 1e6])), N=60, min_window=2) == {"q_process": ""}


def kernel_estimate(bandwidth, reg, errs):
    """A kernel-kkt selection table over bandwidth (0.01, 0.1, 0.3) x reg (0, 1e-4)."""
    table = [
        {"bandwidth": h, "reg": r, "val_error": errs.get((h, r), 5.0)} for h in (0.01, 0.1, 0.3) for r in (0.0, 1e-4)
    ]
    return {"model": {"selection": table, "bandwidth": bandwidth, "reg": reg}}


def test_kernel_reg_zero_and_a_one_step_bandwidth_are_natural_bounds():
    best_low = kernel_estimate(0.01, 0.0, {(0.01, 0.0): 1.0, (0.1, 0.0): 2.0, (0.01, 1e-4): 2.0})
    assert edges(*candidates(best_low), N=200) == {"bandwidth": "low", "reg": ""}  # 0.01 x 199 steps: 2 steps
    assert edges(*candidates(best_low), N=60) == {"bandwidth": "", "reg": ""}  # 0.01 x 59 steps: under one
    best_high = kernel_estimate(0.3, 1e-4, {(0.3, 1e-4): 1.0, (0.1, 1e-4): 2.0, (0.3, 0.0): 2.0})
    assert edges(*candidates(best_high), N=100) == {"bandwidth": "high", "reg": "high"}


def rows(n_edge, n=10, literal=False):
    out = []
    for k in range(n):
        errors = [3.0, 2.0, 1.0] if k < n_edge else [3.0, 1.0, 2.0]
        est = ttd_estimate(errors, 0.02 if k < n_edge else 0.01)
        row = {"method": "ttd-ioc", "status": "ok", "evaluated_on": "test", "N": 60, "system": "sys1"}
        row |= {"estimate": json.dumps(est), "seed": k}
        if literal:
            row |= {"param_beta_scale": "absolute", "param_omega_i": 0.5, "param_omega_f": 2.5, "param_omega_s": 2.0}
            row |= {"param_beta_i": 0.04, "param_beta_f": 0.06, "param_beta_s": 0.01}
        out.append(row)
    return pd.DataFrame(out)


def test_ten_percent_at_the_edge_fails():
    assert claim_selection_edges({"E": rows(0)}, "E")["verdict"] == "holds"
    assert claim_selection_edges({"E": rows(1, n=11)}, "E")["verdict"] == "holds"  # 9 %
    result = claim_selection_edges({"E": rows(1)}, "E")  # 10 %
    assert result["verdict"] == "does not hold" and "1 of 10 cells at an edge" in result["measured"]
    table = edge_table(rows(3))
    assert table.loc[0, ["cells", "high", "low"]].tolist() == [10, 3, 0]


def test_the_papers_own_grid_is_reported_not_judged():
    df = pd.concat([rows(0), rows(5, literal=True)], ignore_index=True)
    result = claim_selection_edges({"literal": df}, "literal")
    assert result["verdict"] == "holds" and "paper's own grid (not judged): 5 of 10" in result["measured"]


def test_no_selection_is_no_data():
    df = rows(0).assign(estimate=json.dumps({"model": {"A": [[1.0]]}}))
    assert claim_selection_edges({"E": df}, "E")["verdict"] == "no data"


def kernel_rows(n_degenerate, n=10, N=60):
    """Kernel-kkt test rows: n_degenerate cells choose bandwidth 0.01 (under one step for N = 60) with
    reg 0 (per-step KKT), the others bandwidth 0.1 with reg 1e-4 (the interior minimum, a tie in reg)."""
    out = []
    for k in range(n):
        deg = k < n_degenerate
        errs = {(0.01, 0.0): 1.0, (0.1, 0.0): 2.0, (0.01, 1e-4): 2.0} if deg else {(0.1, 1e-4): 1.0, (0.1, 0.0): 1.0}
        est = kernel_estimate(0.01, 0.0, errs) if deg else kernel_estimate(0.1, 1e-4, errs)
        out.append({"method": "kernel-kkt", "status": "ok", "evaluated_on": "test", "N": N, "system": "sys1"})
        out[-1] |= {"estimate": json.dumps(est), "seed": k}
    return pd.DataFrame(out)


def test_a_selection_that_degenerates_into_per_step_kkt_is_flagged():
    from iocbench.report.claims.grids import degenerates_into

    assert degenerates_into({"bandwidth": 0.01, "reg": 0.0}, 60) == ("bandwidth", "per-step-kkt")
    assert degenerates_into({"bandwidth": 0.01, "reg": 1e-4}, 60) is None  # smoothed: not per-step KKT
    assert degenerates_into({"bandwidth": 0.01, "reg": 0.0}, 200) is None  # two steps wide
    assert degenerates_into({"beta": 0.0}, 60) is None
    table = edge_table(kernel_rows(3))
    bw = table[table["param"] == "bandwidth"].iloc[0]
    assert (bw["cells"], bw["low"], bw["degenerate"], bw["fraction"]) == (10, 0, 3, 0.3)
    result = claim_selection_edges({"E": kernel_rows(3)}, "E")
    assert result["verdict"] == "does not hold" and "degenerate 3: another method" in result["measured"]
    assert claim_selection_edges({"E": kernel_rows(0)}, "E")["verdict"] == "holds"


def test_a_pruned_candidate_counts_by_its_error_bound():
    """The sliding-window KF stops a candidate's validation once it cannot win (val_error None, a lower
    bound val_error_bound): the bound decides the edge rule when it clears the tie tolerance, a bound
    within it is no edge, and the bound is never taken for a selected parameter."""
    errs = {(5, 1e-4): 1.0, (5, 1e-2): 2.0, (10, 1e-4): 1.5, (10, 1e-2): 2.5, (60, 1e-4): 3.0, (60, 1e-2): 3.0}
    exact = sw_estimate(5, 1e-4, errs)
    pruned = sw_estimate(5, 1e-4, errs)
    for row in pruned["model"]["selection"]:
        if (row["window"], row["q_process"]) != (5, 1e-4):
            # pruned once its partial mean passed the best error: best < bound < its exhaustive error
            row["val_error_bound"], row["val_error"] = 1.0 + 0.5 * (row["val_error"] - 1.0), None
    assert pruned["model"]["selection"][0]["val_error"] == 1.0  # the chosen one is exact
    assert edges(*candidates(pruned)) == edges(*candidates(exact)) == {"window": "low", "q_process": "low"}
    cands, chosen = candidates(pruned)
    assert "val_error_bound" not in chosen
    tie = sw_estimate(5, 1e-4, errs)
    for row in tie["model"]["selection"]:
        if (row["window"], row["q_process"]) == (10, 1e-4):  # the next window: bound within the tolerance
            row["val_error_bound"], row["val_error"] = 1.0 + 1e-6, None
    assert edges(*candidates(tie))["window"] == ""
    none = sw_estimate(5, 1e-4, errs)  # a candidate without error nor bound (a failed fit) is worse
    none["model"]["selection"][2]["val_error"] = None
    assert edges(*candidates(none))["window"] == "low"
