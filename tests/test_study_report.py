"""The report of a user's study: leaderboard on top, its figures (nothing outside the canvas, integer
rank ticks, one colour per method), no paper claims, incremental rebuilds from the figure/table cache,
and the CLI (``iocbench report STUDY``, ``--reference``'s own default file, ``iocbench run``'s hint)."""

import io
import re
import shutil
from pathlib import Path

import pytest
from leaderboard_fixtures import STUDY, known_rows
from report_fixtures import fabricated_frames

from iocbench.cli import main
from iocbench.report.registry import Context

ROOT = Path(__file__).resolve().parents[1]


def outside_canvas(fig) -> list[str]:
    """What reaches outside a figure's canvas (would be clipped): each axes (with its tick labels,
    axis labels, title and texts, as drawn) by its title, and each figure legend or text."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    box = fig.bbox
    items = [(f"axes {ax.get_title()!r}", ax.get_tightbbox(renderer)) for ax in fig.axes]
    items += [(f"legend {i}", leg.get_window_extent(renderer)) for i, leg in enumerate(fig.legends)]
    items += [(f"text {t.get_text()!r}", t.get_window_extent(renderer)) for t in fig.texts if t.get_text()]
    return [
        what
        for what, bb in items
        if bb is not None and (bb.x0 < box.x0 - 1 or bb.y0 < box.y0 - 1 or bb.x1 > box.x1 + 1 or bb.y1 > box.y1 + 1)
    ]


@pytest.fixture
def study(tmp_path):
    from iocbench.report.studyreport import report_study
    from iocbench.study import load_study

    path = tmp_path / "mine.toml"
    path.write_text(STUDY)
    return report_study(load_study(path), set())


def test_leaderboard_figures_fit_their_canvas_with_integer_rank_ticks_and_method_colours():
    import matplotlib.pyplot as plt

    from iocbench.report.figures.leaderboard import fig_critical_difference, fig_performance_profiles

    df = known_rows()
    ctx = Context({"mine": df}, "mine")
    pp = fig_performance_profiles(df, ctx)
    assert [ax.get_title() for ax in pp.axes] == [
        "scale-free weight error [relative]",
        "regret [relative true cost]",
        "test error e_v [state/input units]",
        "fit time [s]",
    ]
    # the rows have no scale-free weight error or regret: those panels say so, the others are drawn
    assert [t.get_text() for t in pp.axes[0].texts] == ["no results"]
    assert all(ax.get_xlabel() and ax.get_ylabel() == "fraction of problems" for ax in pp.axes[2:])
    colours = {ln.get_label(): ln.get_color() for ln in pp.axes[2].get_lines()}
    assert colours == {"A": ctx.style("spioc").color, "B": ctx.style("per-step-kkt").color,
                       "C": ctx.style("ttd-ioc").color}  # fmt: skip
    assert len(set(colours.values())) == 3
    cd = fig_critical_difference(df, ctx)
    assert [t.get_text() for t in cd.axes[0].texts] == ["scale-free weight error [relative]: no results"]
    ticks = [t.get_text() for t in cd.axes[2].texts if re.fullmatch(r"\d+", t.get_text())]
    assert ticks == ["1", "2", "3"]  # ranks 1..k, integers only
    assert cd.axes[2].get_title().startswith("ranked by test error") and "Friedman" in cd.axes[2].get_title()
    for fig in (pp, cd):
        assert outside_canvas(fig) == []
        plt.close(fig)


def test_clipping_check_catches_a_label_outside_the_canvas():
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(2, 2), layout="none")
    ax.set_title("t")
    ax.text(1.8, 0.5, "far right label", transform=ax.transAxes)
    assert outside_canvas(fig) == ["axes 't'"]
    plt.close(fig)


@pytest.mark.slow
def test_user_study_report_has_the_leaderboard_no_paper_claims_and_rebuilds_from_cache(study, tmp_path, monkeypatch):
    from iocbench.report.html import build_report

    monkeypatch.setenv("IOCBENCH_CACHE_DIR", str(tmp_path / "cache"))

    def build(rows, out):
        stream = io.StringIO()
        build_report({"mine": rows}, out, studies=[study], paper=False, progress=stream, title="iocbench report: mine")
        return out.read_text(), stream.getvalue()

    html, log = build(known_rows(), tmp_path / "a" / "r.html")
    assert 'id="lb-mine-leaderboard"' in html and 'id="lb-mine-wtl"' in html and 'id="lb-mine-cells"' in html
    assert 'id="fig-performance_profiles_mine"' in html and 'id="fig-critical_difference_mine"' in html
    assert 'id="claims"' not in html and "paper&#39;s claims" not in html and "paper's claims" not in html
    assert 'id="performance"' not in html
    assert html.count('download="lb-mine-leaderboard.csv"') == 1
    table = html[html.index('id="lb-mine-leaderboard"') :]
    table = table[: table.index("</table>")]
    places = re.findall(r"<tr><td class=\"num\">(\d)</td><td>([ABC])</td>", table)
    assert places == [("1", "A"), ("2", "B"), ("3", "C")]
    # every figure drawn (by the figure processes, in the order they finish), each counted once: the
    # leaderboard's two and the study's own (its grid axes, its Theta(t))
    drawn = re.findall(r"figure (\d)/4: (\w+) \(drawn", log)
    assert sorted(n for _, n in drawn) == ["critical_difference_mine", "grid_axes_mine", "performance_profiles_mine",
                                           "theta_cells_mine"]  # fmt: skip
    assert sorted(k for k, _ in drawn) == ["1", "2", "3", "4"]
    assert 'id="fig-grid_axes_mine_noise"' in html and 'id="fig-grid_axes_mine_system"' in html
    assert (tmp_path / "a" / "figures" / "performance_profiles_mine.svg").is_file()
    # nothing changed: every figure from the cache, the same page (but for the build time)
    html2, log2 = build(known_rows(), tmp_path / "b" / "r.html")
    assert log2.count("(cached)") == 4 and "drawn" not in log2
    assert (tmp_path / "b" / "figures" / "critical_difference_mine.png").is_file()
    strip = re.compile(r"\d{4}-\d\d-\d\d \d\d:\d\d UTC")
    assert strip.sub("", html2) == strip.sub("", html)
    # changed rows: drawn again
    rows = known_rows()
    rows.loc[rows["method_label"] == "B", "test_error"] = 1e-9
    html3, log3 = build(rows, tmp_path / "c" / "r.html")
    assert log3.count("drawn") == 4 and html3 != html


def test_report_study_drops_registered_claims_of_a_user_study(tmp_path):
    from iocbench.report.studyreport import is_paper_study, report_study
    from iocbench.study import load_study

    path = tmp_path / "mine.toml"
    path.write_text(STUDY + '\n[report]\nclaims = ["ttd_below_spioc", "my_checks.py:check"]\n')
    (tmp_path / "my_checks.py").write_text("def check(ctx):\n    return []\n")
    s = report_study(load_study(path), set())
    assert not is_paper_study(s)
    assert [c.rpartition(":")[2] for c in s.report["claims"]] == ["check"]
    assert s.report["table"] == ["system", "profile", "noise", "method"]
    assert is_paper_study(load_study("paper_compare_quick"))


def test_report_reference_writes_its_own_default_file(tmp_path, monkeypatch):
    import iocbench.report.reproduce as reproduce

    def fake_build(profile, out, root=None, *args, **kw):
        Path(out).write_text(f"<html>{profile}</html>")
        return Path(out)

    monkeypatch.setattr(reproduce, "build", fake_build)
    monkeypatch.chdir(tmp_path)
    assert main(["report", "--reference"]) == 0
    assert (tmp_path / "reports/output/reference.html").read_text() == "<html>full</html>"
    assert not (tmp_path / "reports/output/report.html").exists()


def test_report_study_rejects_paper_only_options(tmp_path, capsys):
    path = tmp_path / "mine.toml"
    path.write_text(STUDY)
    assert main(["report", str(path), "--reference"]) == 2
    err = capsys.readouterr().err
    assert "--reference" in err and "without STUDY" in err and "Traceback" not in err


@pytest.mark.slow
def test_user_study_with_its_own_system_file_runs_and_reports(tmp_path, capsys, monkeypatch):
    """The acceptance: a system file of the user's, three registered methods, noise 0 and 1e-2, 2 seeds."""
    monkeypatch.setenv("IOCBENCH_CACHE_DIR", str(tmp_path / "cache"))
    shutil.copy(ROOT / "tests/plugins/damped_pendulum.py", tmp_path / "pendulum.py")
    study = STUDY.replace('systems = ["spring1"]', 'systems = ["pendulum.py:DampedPendulum"]').replace(
        "seeds = 3", "seeds = 2"
    )
    (tmp_path / "mine.toml").write_text(study)
    monkeypatch.chdir(tmp_path)
    assert main(["run", "mine.toml", "--results", "runs", "--workers", "0"]) == 0
    assert "report it: iocbench report mine.toml --results runs" in capsys.readouterr().err
    assert main(["report", "mine.toml", "--results", "runs", "--out", "r.html"]) == 0
    html = (tmp_path / "r.html").read_text()
    for label in ("TTD-IOC", "spIOC", "per-step KKT"):
        assert f"<td>{label}</td>" in html
    assert "max weight error [relative]: median (IQR)" in html
    assert 'id="fig-performance_profiles_mine"' in html and 'id="claims"' not in html
    assert (tmp_path / "figures" / "performance_profiles_mine.png").is_file()
    capsys.readouterr()
    assert main(["report", "mine.toml", "--results", "runs", "--out", "r.html"]) == 0  # nothing changed
    assert "report unchanged" in capsys.readouterr().err and (tmp_path / "r.html").read_text() == html
    assert main(["report", "mine.toml", "--results", "runs", "--out", "r2.html"]) == 0  # another page
    assert capsys.readouterr().err.count("(cached)") == 4  # the leaderboard's 2, the grid axes', Theta(t)


def test_quick_verdicts_beside_the_reference_flag_differences():
    import pandas as pd

    from iocbench.report.html import reference_comparison

    mine = pd.DataFrame(
        [
            {"id": "a", "claim": "A below B", "measured": "5 wins", "verdict": "holds", "basis": ""},
            {"id": "b", "claim": "C below D", "measured": "2 wins", "verdict": "partly", "basis": ""},
            {"id": "c", "claim": "new", "measured": "1", "verdict": "holds", "basis": ""},
        ]
    )
    ref = mine.iloc[:2].assign(verdict=["holds", "holds"], measured=["5 wins", "4 wins"])
    got = reference_comparison(mine, ref)
    assert got["differ"] == 2 and got["note"].startswith("2 of 3 verdicts differ")
    rows = {r[0]["text"]: [c["text"] for c in r] for r in got["table"]["rows"]}
    cols = got["table"]["columns"]
    assert rows["A below B"][cols.index("differs")] == ""  # same verdict: not flagged
    assert rows["C below D"][cols.index("differs")] == "DIFFERS"
    assert rows["C below D"][cols.index("measured (reference)")] == "4 wins"
    assert rows["new"][cols.index("verdict (reference)")] == "not in the reference"


def test_smoke_banner_and_reference_section_render(tmp_path, monkeypatch):
    import pandas as pd

    from iocbench.report.html import build_report
    from iocbench.report.reproduce import SMOKE

    monkeypatch.setenv("IOCBENCH_CACHE_DIR", "")
    ref = pd.DataFrame([{"id": "a", "claim": "A below B", "measured": "5", "verdict": "holds", "basis": ""}])
    html = build_report({}, tmp_path / "r.html", studies=[], banner={"title": "Smoke run.", "text": SMOKE},
                        reference_claims=ref).read_text()  # fmt: skip
    assert 'id="smoke-banner"' in html and "one seed per cell" in html
    assert 'id="reference-comparison"' in html and 'href="#reference-comparison"' in html


def test_figures_are_numbered_in_order_and_keep_the_papers_number_in_the_caption(tmp_path):
    """Fig. 1, Fig. 2, ... down the page (leaderboards, sections, performance); a figure the paper has names
    the paper's number in its caption, never as its own number."""
    import re

    from iocbench.report.html import build_report

    html = build_report(fabricated_frames(True), tmp_path / "r.html").read_text()
    caps = re.findall(r"<figcaption><b>(.*?)\.</b> (.*?)</figcaption>", html, re.S)
    assert [n for n, _ in caps] == [f"Fig. {i}" for i in range(1, len(caps) + 1)]
    compare = [c for n, c in caps if c.startswith("Held-out error of every method")]
    assert compare and all("the paper's Fig. 3" in c or "the paper&#39;s Fig. 3" in c for c in compare)
    assert not re.search(r"<b>Figure ", html)


USER_STUDY = """
name = "own"
description = "my system and my method"
systems = ["{plugins}/damped_pendulum.py:DampedPendulum"]
profiles = ["constant"]
Ts = 0.1
N = 15
D_train = [2, 3]
D_val = 1
D_test = 1
noise = [0.0, 0.01]
seeds = 1
[[methods]]
name = "{plugins}/lsq.py:ConstantLSQ"
ridge = [0.0, 0.1]
[[methods]]
name = "spioc"
"""


@pytest.mark.slow
def test_a_users_study_report_is_as_rich_as_the_shipped_ones(tmp_path, monkeypatch, capsys):
    """Run a study of the user's own system and method (two settings), then report it: a figure per grid axis
    it varies, estimated vs true Theta(t) per method setting, the user's plugins in the Methods and Systems
    tables with their parameters, one results row per method setting."""
    monkeypatch.setenv("IOCBENCH_CACHE_DIR", str(tmp_path / "cache"))
    plugins = Path(__file__).resolve().parent / "plugins"
    path = tmp_path / "own.toml"
    path.write_text(USER_STUDY.replace("{plugins}", str(plugins)))
    root, out = str(tmp_path / "runs"), tmp_path / "own.html"
    assert main(["run", str(path), "--workers", "0", "--results", root, "--quiet"]) == 0
    assert main(["report", str(path), "--results", root, "--out", str(out), "--no-cache"]) == 0
    html = out.read_text()
    figs = re.findall(r'<figure id="fig-([^"]+)"', html)
    assert {"grid_axes_own_noise", "grid_axes_own_D_train", "theta_cells_own"} <= set(figs), figs
    caps = re.findall(r"<figcaption><b>Fig\. (\d+)\.</b>", html)
    assert caps == [str(i) for i in range(1, len(caps) + 1)]
    methods = html[html.index('<section id="methods">') : html.index('<section id="systems">')]
    assert "test_lsq" in methods and "lsq.py:ConstantLSQ" in methods and "ridge=0" in methods
    systems = html[html.index('<section id="systems">') : html.index('<section id="protocol">')]
    assert "damped_pendulum" in systems and "damped_pendulum.py:DampedPendulum" in systems and "goal=0.4" in systems
    results = html[html.index('id="study-own"') : html.index('<section id="methods">')]
    for setting in ("test_lsq (ridge=0)", "test_lsq (ridge=0.1)"):
        assert f"<td>{setting}</td>" in results, setting
    # the figures themselves: the truth found through the user's own system, and nothing a reader objects to
    from figure_lint import findings

    from iocbench.report.figures.grid import fig_grid_axes, fig_theta_cells
    from iocbench.study import load_study, study_results

    study = load_study(path)
    rows = study_results(study, root)
    ctx = Context({"own": rows}, "own", specs=dict(study.resolved))
    theta = fig_theta_cells(rows, ctx)
    assert len(theta.axes) == 3 and not [t.get_text() for ax in theta.axes for t in ax.texts]
    assert all(len(ax.get_lines()) >= 2 * 3 for ax in theta.axes)  # true and estimate of each of 3 weights
    grid = fig_grid_axes(rows, ctx)
    assert sorted(grid) == ["D_train", "noise"]
    bad = {name: findings(fig) for name, fig in [("theta", theta), *grid.items()]}
    assert all(v == [] for v in bad.values()), bad
