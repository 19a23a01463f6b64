"""How the report draws its figures: plain-text log tick labels, one layout per figure, and the figures drawn
in parallel processes the same as in one."""

import re

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402
from report_fixtures import fabricated_frames  # noqa: E402

from iocbench.report import figures as F  # noqa: E402
from iocbench.report.figures.ticklabels import PlainLogLabels, plain, plain_log_labels, power_of_ten  # noqa: E402


@pytest.mark.parametrize(
    ("mathtext", "text"),
    [
        (r"$\mathdefault{10^{-2}}$", "10⁻²"),
        (r"$\mathdefault{10^{0}}$", "10⁰"),
        (r"$\mathdefault{10^{15}}$", "10¹⁵"),
        (r"$\mathdefault{2\times10^{-2}}$", "2×10⁻²"),
        (r"$\mathdefault{-10^{3}}$", "−10³"),
        (r"$\mathdefault{1}$", "1"),
        (r"$10^{4}$", "10⁴"),
        ("", ""),
        ("theta_m1", "theta_m1"),  # not a power: unchanged
        (r"$\beta^{2}$", r"$\beta^{2}$"),
    ],
)
def test_log_tick_labels_read_the_same_in_plain_text(mathtext, text):
    assert plain(mathtext) == text
    assert power_of_ten(-12) == "10⁻¹²" and power_of_ten(3) == "10³"


def _tick_texts(fig, axis="y"):
    fig.draw_without_rendering()
    ax = fig.axes[0]
    return [t.get_text() for t in getattr(ax, f"get_{axis}ticklabels")() if t.get_text()]


def test_every_log_axis_gets_plain_labels_and_linear_axes_keep_theirs():
    fig, (ax,) = F.subplots(1)
    ax.plot([1, 10, 100], [1e-6, 1e-3, 1.0])
    ax.set_yscale("log")
    before = _tick_texts(fig)
    assert before and all(t.startswith("$") for t in before)  # what matplotlib writes: mathtext
    linear = ax.xaxis.get_major_formatter()
    plain_log_labels(fig)
    assert isinstance(ax.yaxis.get_major_formatter(), PlainLogLabels)
    assert ax.xaxis.get_major_formatter() is linear
    after = _tick_texts(fig)
    assert after == [plain(t) for t in before] and not any("$" in t for t in after)
    assert "10⁻³" in after
    plt.close(fig)


def test_save_lays_the_figure_out_once_and_crops_both_files_alike(tmp_path, monkeypatch):
    from matplotlib import layout_engine

    calls = []
    real = layout_engine.do_constrained_layout
    monkeypatch.setattr(layout_engine, "do_constrained_layout", lambda *a, **k: calls.append(1) or real(*a, **k))
    fig, (ax,) = F.subplots(1)
    ax.plot([1, 10], [1e-3, 1e2], label="a")
    ax.set_yscale("log")
    F.legend_outside(fig, [ax])
    svg, png = F.save(fig, tmp_path / "f")
    assert len(calls) == 1  # bbox_inches="tight" laid it out and drew it twice per file
    from PIL import Image

    w, h = Image.open(png).size
    sw, sh = (float(v) for v in re.search(r'width="([\d.]+)pt" height="([\d.]+)pt"', svg.read_text()).groups())
    assert abs(w / h - sw / sh) < 0.01  # one crop box for both
    assert w < F.size(1)[0] * F.DPI  # cropped to the content, not the whole canvas
    assert "10⁻²" in svg.read_text() and "mathdefault" not in svg.read_text()


def _figure_bytes(directory):
    return {p.name: p.read_bytes() for p in sorted(directory.glob("*.png"))}


def test_figures_drawn_in_parallel_equal_those_drawn_in_one_process(tmp_path, monkeypatch):
    import io

    from iocbench.report import html, tables
    from iocbench.report.html import build_report

    monkeypatch.setenv("IOCBENCH_CACHE_DIR", "")  # every figure drawn, none from the cache
    for module in (html, tables):  # one build time for both pages (it is also inside embedded files)
        monkeypatch.setattr(module, "now_utc", lambda: "2026-01-01 00:00 UTC")
    from iocbench.report import figurepool
    from iocbench.report.studies import report_studies

    pools = []
    real_init = figurepool.FigurePool.__init__

    def init(self, *args, **kw):
        real_init(self, *args, **kw)
        pools.append(self.pool is not None)

    monkeypatch.setattr(figurepool.FigurePool, "__init__", init)
    frames = fabricated_frames(True)
    studies = [s for s in report_studies("quick") if s.report["role"] in ("E", "noise")]
    serial = build_report(frames, tmp_path / "one" / "r.html", workers=1, cache=False, studies=studies)
    stream = io.StringIO()
    parallel = build_report(frames, tmp_path / "two" / "r.html", workers=2, cache=False, progress=stream,
                            studies=studies)  # fmt: skip
    assert pools == [False, True]  # one process, then a pool of drawing processes
    one, two = _figure_bytes(serial.parent / "figures"), _figure_bytes(parallel.parent / "figures")
    assert len(one) >= 4 and one.keys() == two.keys()
    differ = [name for name in one if one[name] != two[name]]
    assert differ == [], differ
    assert serial.read_text() == parallel.read_text()
    # the progress counts every figure once, whichever process drew it
    lines = re.findall(r"figure (\d+)/(\d+): (\S+)", stream.getvalue())
    total = int(lines[0][1])
    assert sorted(int(k) for k, _, _ in lines) == list(range(1, total + 1))
    assert all(n == str(total) for _, n, _ in lines)
    names = [name for _, _, name in lines]
    assert len(names) == len(set(names)) == total


def test_a_figure_failing_in_a_drawing_process_fails_the_build(tmp_path, monkeypatch):
    from iocbench.report import registry
    from iocbench.report.html import build_report

    monkeypatch.setenv("IOCBENCH_CACHE_DIR", "")
    entry = registry.get_figure("compare")

    def broken(rows, ctx):
        raise RuntimeError("figure compare: broken on purpose")

    monkeypatch.setitem(registry.FIGURES, "compare", registry.Entry(entry.name, broken, entry.caption))
    from iocbench.report.studies import report_studies

    studies = [s for s in report_studies("quick") if s.report["role"] in ("sliding", "compare")]
    with pytest.raises(RuntimeError, match="broken on purpose"):
        build_report(fabricated_frames(True), tmp_path / "r.html", workers=2, cache=False, studies=studies,
                     leaderboards=[])  # fmt: skip
    assert not (tmp_path / "r.html").exists()
