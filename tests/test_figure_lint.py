"""Every figure of the report, rendered from fabricated results, passes the reader's checks of
:mod:`figure_lint` (no overlapping tick labels, no two series alike in one axes, no series hidden under
another, no legend entry without a visible series, no empty panel, no legend wider than the panels); and
each check rejects the figure it is there to reject."""

import matplotlib.pyplot as plt
import pytest
from figure_lint import (
    duplicate_looks,
    empty_panels,
    findings,
    hidden_series,
    invisible_entries,
    overlapping_ticks,
    wide_legends,
)
from report_fixtures import fabricated_frames

from iocbench.report.figures import save
from iocbench.report.registry import FIGURES, Context, discover
from iocbench.report.studies import report_studies


def reference_frames():
    from iocbench.report.reproduce import REFERENCE_ROOT, load_frames

    return load_frames("quick", REFERENCE_ROOT, reference=True)


def every_figure(frames):
    """(name, Figure) of every figure the quick report draws from ``frames``, leaderboards included."""
    from iocbench.report import board
    from iocbench.report.registry import get_figure

    discover()
    ctx = Context(frames)
    for study in report_studies("quick"):
        role = study.report["role"]
        specs = list(study.report["figures"]) + (list(board.FIGURES) if role == "compare" else [])
        for spec in specs:
            entry = FIGURES.get(spec) or get_figure(spec)
            out = entry.fn(frames.get(role), Context(frames, role, ctx.styles))
            for suffix, fig in out.items() if isinstance(out, dict) else [("", out)]:
                yield f"{spec}_{suffix}" if suffix else spec, fig


@pytest.mark.slow
@pytest.mark.parametrize("source", ["fabricated", "committed quick reference"])
def test_every_report_figure_passes_the_readers_checks(tmp_path, source):
    frames = fabricated_frames(True) if source == "fabricated" else reference_frames()
    bad = {}
    for name, fig in every_figure(frames):
        from iocbench.report.figures.ticklabels import plain_log_labels

        plain_log_labels(fig)  # as save() draws it
        got = findings(fig)
        if got:
            bad[name] = got
        save(fig, tmp_path / name)  # and it still saves
    assert bad == {}, "\n".join(f"{k}: {v}" for k, v in bad.items())


def _fig(n=1):
    fig, axes = plt.subplots(1, n, figsize=(4 * n, 3), squeeze=False)
    return fig, list(axes[0])


def test_overlapping_tick_labels_are_found():
    fig, (ax,) = _fig()
    ax.set_xticks(range(6), [f"a long method label {k}" for k in range(6)])
    assert overlapping_ticks(fig)
    ax.set_xticks(range(2), ["a", "b"])
    assert overlapping_ticks(fig) == []
    plt.close(fig)


def test_two_series_alike_are_found():
    fig, (ax,) = _fig()
    ax.plot([0, 1], [0, 1], "-", color="tab:blue", label="A")
    ax.plot([0, 1], [1, 2], "-", color="tab:blue", label="B")
    assert duplicate_looks(fig)
    ax.get_lines()[1].set_linestyle("--")
    assert duplicate_looks(fig) == []
    # one point each: the line styles are never seen, only the markers
    ax.plot([0.5], [1], "o-", color="tab:green", label="C")
    ax.plot([0.7], [1], "o--", color="tab:green", label="D")
    assert duplicate_looks(fig) and "'C' and 'D'" in duplicate_looks(fig)[0]
    ax.get_lines()[3].set_markerfacecolor("white")
    assert duplicate_looks(fig) == []
    plt.close(fig)


def test_a_series_under_another_is_found_unless_offset_or_transparent():
    import matplotlib.transforms as mtransforms

    fig, (ax,) = _fig()
    ax.plot([0, 1, 2], [1, 2, 3], "-", color="tab:blue", label="under")
    top = ax.plot([0, 1, 2], [1, 2, 3], "-", color="tab:red", label="over")[0]
    assert hidden_series(fig) == ["axes: 'under' is hidden under 'over'"]
    top.set_alpha(0.6)
    assert hidden_series(fig) == []
    top.set_alpha(None)
    top.set_transform(mtransforms.offset_copy(ax.transData, fig=fig, y=2, units="points"))
    assert hidden_series(fig) == []
    plt.close(fig)


def test_legend_entries_without_a_visible_series_and_empty_panels_are_found():
    fig, (a, b) = _fig(2)
    a.plot([0, 1], [0, 1], label="seen")
    a.plot([float("nan")] * 2, [0, 1], label="not drawn")
    a.plot([0.5], [0.5], "--", label="one point, no marker")
    assert invisible_entries(fig) == [
        "axes: 'not drawn' draws nothing inside the axes",
        "axes: 'one point, no marker' draws nothing inside the axes",
    ]
    assert empty_panels(fig) == ["axes: empty panel"]
    b.plot([0, 1], [0, 1])
    assert empty_panels(fig) == []
    plt.close(fig)


def test_a_legend_wider_than_the_panel_is_found():
    fig, (ax,) = _fig()
    ax.plot([0, 1], [0, 1], label="a label as long as the panel it explains is wide")
    fig.legend(loc="outside right upper")
    assert wide_legends(fig)
    plt.close(fig)
    fig, (ax,) = _fig()
    ax.plot([0, 1], [0, 1], label="short")
    fig.legend(loc="outside right upper")
    assert wide_legends(fig) == []
    plt.close(fig)
