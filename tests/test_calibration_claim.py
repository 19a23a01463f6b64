"""The calibration claim (iocbench.report.claims.calibration), its figure and the cell's unc_* columns,
on fabricated rows: the verdict must follow the coverage, including where it fails."""

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from iocbench.plugins import get_profile, get_system
from iocbench.report.claims.calibration import claim_calibrated, coverage_table
from iocbench.report.figures.calibration import fig_calibration_coverage
from iocbench.report.registry import get_claim
from iocbench.study.cell import uncertainty_columns


def rows(coverage: dict, noise=(0.01, 0.03), seeds=3, n=80) -> pd.DataFrame:
    out = []
    for method, cov in coverage.items():
        for system in ("sys1", "sys2"):
            for v in noise:
                for seed in range(seeds):
                    out.append(
                        {
                            "method": method,
                            "system": system,
                            "noise": v,
                            "seed": seed,
                            "status": "ok",
                            "evaluated_on": "test",
                            "unc_coverage": cov,
                            "unc_n": float(n),
                            "profile": "constant",
                        }
                    )
    return pd.DataFrame(out)


def verdict(df) -> str:
    return claim_calibrated({"calibration": df}).verdict


def test_verdict_follows_the_coverage_and_can_fail():
    assert verdict(rows({"bilevel": 0.95, "spioc": 0.93})) == "holds"
    assert verdict(rows({"bilevel": 0.95, "spioc": 0.40})) == "partly"
    assert verdict(rows({"bilevel": 0.70, "spioc": 0.40})) == "does not hold"
    assert verdict(rows({"bilevel": 1.0})) == "does not hold"  # too wide is not calibrated either
    assert verdict(rows({"bilevel": 0.95}, noise=(0.0,))) == "no data"  # noise-free cells have no std
    assert verdict(None) == "no data"


def test_pooling_weights_cells_by_their_number_of_intervals():
    df = rows({"bilevel": 0.9})
    df.loc[df["noise"] == 0.03, ["unc_coverage", "unc_n"]] = [1.0, 240.0]
    tab = coverage_table(df).set_index("method")
    assert abs(tab.loc["bilevel", "coverage"] - (0.9 * 80 + 240) / 320) < 1e-12
    assert tab.loc["bilevel", "low"] == 0.9 and tab.loc["bilevel", "high"] == 1.0


def test_methods_without_standard_errors_are_named():
    df = rows({"bilevel": 0.95})
    extra = df.iloc[:2].assign(method="other", unc_coverage=np.nan)
    out = claim_calibrated({"calibration": pd.concat([df, extra])})
    assert out.verdict == "holds" and "no finite interval: other" in out.measured
    assert get_claim("intervals_calibrated").fn.__name__ == "_calibrated"


def test_figure_draws_one_panel_per_system():
    fig = fig_calibration_coverage(rows({"bilevel": 0.95, "spioc": 0.5}))
    assert len(fig.axes) == 2 and all(ax.get_lines() for ax in fig.axes)
    plt.close(fig)


def test_cell_coverage_columns_from_the_estimate_alone():
    """Two of the eight free weights sit 3 std from the truth, the rest on it: coverage 6/8."""
    s = get_system("sys1")
    truth = s.true_theta(get_profile("constant"), [0.0, 0.1])
    hat, std = truth.copy(), np.full(s.q, 0.1)
    std[0] = 0.0  # the normalised weight x1
    hat[:, [1, 2]] += 0.3
    est = {
        "t": [0.0, 0.1],
        "theta": hat.tolist(),
        "weight_names": list(s.weight_names),
        "normalization": {"weight": "x1", "value": 7.0},
        "uncertainty": {"kind": "test", "noise_std": 0.01, "std": std.tolist(), "poorly_determined": ["x2"]},
    }
    cols = uncertainty_columns(s, get_profile("constant"), est)
    assert cols["unc_coverage"] == 6 / 8 and cols["unc_n"] == 16 and cols["unc_poorly"] == "x2"
    assert cols["unc_no_interval"] == 0
    est["uncertainty"]["std"] = None
    cols = uncertainty_columns(s, get_profile("constant"), est)
    assert np.isnan(cols["unc_coverage"]) and cols["unc_n"] == 0 and cols["unc_no_interval"] == 16


def test_an_infinite_interval_never_covers_it_is_counted_as_no_interval():
    """A cell whose every standard error is infinite (JSON null) and whose estimate is far off scores no
    coverage (NaN, not 1.0): its 16 pairs are "no interval"; a cell with some infinite ones counts
    only the finite ones."""
    s = get_system("sys1")
    truth = s.true_theta(get_profile("constant"), [0.0, 0.1])
    est = {
        "t": [0.0, 0.1],
        "theta": (2 * truth).tolist(),  # weight error 1.0
        "weight_names": list(s.weight_names),
        "normalization": {"weight": "x1", "value": 7.0},
        "uncertainty": {"kind": "test", "noise_std": 0.01, "std": [None] * s.q},
    }
    cols = uncertainty_columns(s, get_profile("constant"), est)
    assert not cols["unc_coverage"] == 1.0 and np.isnan(cols["unc_coverage"])
    assert cols["unc_n"] == 0 and cols["unc_no_interval"] == 16
    est["uncertainty"]["std"] = [0.0] + [1e-3] * 4 + [None] * (s.q - 5)  # 4 finite, wrong; 4 infinite
    cols = uncertainty_columns(s, get_profile("constant"), est)
    assert cols["unc_coverage"] == 0.0 and cols["unc_n"] == 8 and cols["unc_no_interval"] == 8
    # the claim pools finite intervals only and names the pairs without one
    df = rows({"bilevel": 0.95}).assign(unc_no_interval=3.0)
    df = pd.concat([df, df.iloc[:2].assign(unc_coverage=np.nan, unc_n=0.0, unc_no_interval=16.0)])
    tab = coverage_table(df).set_index("method")
    assert tab.loc["bilevel", "coverage"] == 0.95 and tab.loc["bilevel", "no_interval"] == 12 * 3 + 2 * 16
    assert "68 pairs without one" in claim_calibrated({"calibration": df}).measured


def test_a_method_run_in_two_settings_is_judged_per_setting():
    df = pd.concat(
        [
            rows({"spioc": 0.5}).assign(method_params='{"bootstrap": 0}'),
            rows({"spioc": 0.94}).assign(method_params='{"bootstrap": 200}'),
        ]
    )
    out = claim_calibrated({"calibration": df})
    assert out.verdict == "partly" and "spioc bootstrap=200 0.94" in out.measured
    assert "spioc bootstrap=0 0.5" in out.measured
