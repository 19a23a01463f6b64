"""The trajectory-matching figures draw every method of fabricated rows (no solver runs) in its style,
one panel per system, with the noise-free cells visible on the log noise axis."""

import matplotlib
import numpy as np
import pandas as pd
import pytest

from iocbench.report.figures import trajectory as tf
from iocbench.report.registry import Context, get_figure

matplotlib.use("Agg")
METHODS = ("ttd-ioc", "spioc", "bilevel")
NOISE = (0.0, 0.003, 0.01)


@pytest.fixture(scope="module")
def df():
    out = []
    for system in ("sys1", "spring1"):
        for noise in NOISE:
            for seed in (0, 1):
                for k, method in enumerate(METHODS):
                    out.append(
                        {
                            "status": "ok",
                            "evaluated_on": "test",
                            "system": system,
                            "profile": "theta_m1",
                            "noise": noise,
                            "D_train": 5,
                            "seed": seed,
                            "method": method,
                            "method_color": f"C{k}",
                            "test_error": max(noise, 1e-14) * (1 + k),
                            "weight_error_max": 0.1 * (1 + k),
                            "fit_wall_s": 0.01 * 10**k,
                        }
                    )
    failed = dict(out[-1], status="failed", test_error=np.nan, method="sliding-window-kf")
    return pd.DataFrame(out + [failed])


def test_noise_zero_sits_left_of_the_smallest_level():
    pos = tf.noise_positions([0.0, 0.003, 0.01])
    assert pos[0.003] == 0.003 and pos[0.01] == 0.01
    assert 0 < pos[0.0] < 0.003
    assert tf.noise_positions([0.0])[0.0] > 0


@pytest.mark.parametrize("name,column", [("bilevel_error", "test_error"), ("bilevel_weights", "weight_error_max")])
def test_against_noise_one_panel_per_system_every_method_styled(df, name, column):
    ctx = Context({"bilevel": df}, "bilevel")
    fig = get_figure(name).fn(df, ctx)
    assert len(fig.axes) == 4 and all(ax.get_xscale() == "log" for ax in fig.axes)
    top, bottom = fig.axes[:2], fig.axes[2:]  # row-major: values, then ratios to TTD-IOC
    assert [ax.get_title().split(",")[0] for ax in top] == ["spring1", "sys1"]
    for ax in top:
        assert ax.get_yscale() == "log"
        assert min(ax.get_xticks()) < 0.003  # the '0' tick, left of the smallest noise level
        lines = {line.get_label(): line for line in ax.get_lines() if not line.get_label().startswith("_")}
        assert set(lines) == {ctx.style(m).label for m in METHODS}  # the failed method draws nothing
        for m in METHODS:
            line = lines[ctx.style(m).label]
            assert matplotlib.colors.same_color(line.get_color(), ctx.style(m).color)
            noisy = df[(df["method"] == m) & (df["noise"] > 0)]
            np.testing.assert_allclose(line.get_ydata(), noisy.groupby("noise")[column].median())
    for ax in bottom:  # the shared noise axis is labelled here; spIOC, bilevel: 2x, 3x TTD-IOC
        assert [t.get_text() for t in ax.get_xticklabels()] == ["0", "0.003", "0.01"]
        drawn = [line for line in ax.get_lines() if line.get_marker() not in ("None", "", None)]  # not the guides
        ratios = sorted(tuple(np.round(line.get_ydata(), 9)) for line in drawn)
        assert ratios == [(1.0, 1.0), (2.0, 2.0), (3.0, 3.0)]


def test_cost_figure_is_log_log_with_one_median_per_method(df):
    ctx = Context({"bilevel": df}, "bilevel")
    fig = get_figure("bilevel_cost").fn(df, ctx)
    assert len(fig.axes) == 2
    for ax in fig.axes:
        assert ax.get_xscale() == ax.get_yscale() == "log"
        labelled = [c for c in ax.collections if not c.get_label().startswith("_")]
        assert sorted(c.get_label() for c in labelled) == sorted(ctx.style(m).label for m in METHODS)
        for c in labelled:
            assert len(c.get_offsets()) == 1


def test_no_rows_draws_an_empty_figure():
    for name in ("bilevel_error", "bilevel_weights", "bilevel_cost"):
        fig = get_figure(name).fn(pd.DataFrame(), None)
        assert "no results" in fig.axes[0].texts[0].get_text()


def test_the_study_files_name_these_figures():
    from iocbench.study import load_study

    for study in ("beyond_bilevel_quick", "beyond_bilevel_full"):
        assert load_study(study).report["figures"] == ["bilevel_error", "bilevel_weights", "bilevel_cost"]
