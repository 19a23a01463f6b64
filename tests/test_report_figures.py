"""Figure functions draw what the rows say (beyond-the-paper noise figure; empty input is explicit)."""

import numpy as np
import pandas as pd
from report_fixtures import fabricated_frames

from iocbench.report.figures.beyond import fig_noise


def test_noise_figure_has_a_panel_per_training_size_and_a_median_line_per_method():
    df = fabricated_frames(True)["noise"]
    fig = fig_noise(df)
    axes = fig.axes
    assert [ax.get_title() for ax in axes] == ["sys1, theta_m1, D_train = 5", "sys1, theta_m1, D_train = 20"]
    assert [t.get_text() for t in axes[0].get_xticklabels()] == ["0", "0.001", "0.01"]
    lines = {ln.get_label(): ln for ln in axes[1].get_lines()}
    assert set(lines) == {"TTD-IOC", "spIOC"}
    expected = df[(df["D_train"] == 20) & (df["method"] == "spioc")].sort_values("noise")["test_error"]
    np.testing.assert_allclose(lines["spIOC"].get_ydata(), expected.to_numpy())
    assert axes[0].get_yscale() == "log"


def test_figures_of_missing_results_say_so():
    fig = fig_noise(pd.DataFrame())
    assert "no" in " ".join(t.get_text() for ax in fig.axes for t in ax.texts).lower()


def test_median_interval_from_order_statistics():
    from scipy.stats import binom

    from iocbench.report.tables import median_ci

    lo, hi, cov = median_ci([5.0, 1.0, 4.0, 2.0, 3.0])
    assert (lo, hi) == (1.0, 5.0) and cov == 1 - 2 * 0.5**5  # n = 5: only (min, max)
    x = np.arange(20.0)
    lo, hi, cov = median_ci(x, level=0.9)
    k = int(lo) + 1
    assert hi == x[20 - k] and cov >= 0.9
    assert 1 - 2 * binom.cdf(k, 20, 0.5) < 0.9  # one step narrower falls short
    assert np.isnan(median_ci([])[0])
