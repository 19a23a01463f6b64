"""The HTML report opens from disk in headless Chromium as a reader sees it: no console errors, no request
leaving the file, every image loaded, every table-of-contents link landing on an element, every figure with
a caption and alt text, one claims row per claim. Full-page screenshots at 1280 px (and one of the first
screen) go to the test's tmp_path, and to $IOCBENCH_ARTIFACTS when set.

Needs Debian's chromium (/usr/bin/chromium, installed by .ci/run) and Playwright's Python API.
"""

import os
import re
import shutil
from pathlib import Path

import pytest
from report_fixtures import fabricated_frames

from iocbench.report.claims import paper_claims
from iocbench.report.html import build_report

pytestmark = pytest.mark.slow

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
WIDTH = 1280
#: the tables (by id or first header cell) inside a box, their own or an ancestor's, shorter than its content
BOXED_JS = """els => els.filter(t => {
  for (let e = t; e && e !== document.body; e = e.parentElement) {
    const oy = getComputedStyle(e).overflowY;
    if (oy !== 'visible' && e.scrollHeight > e.clientHeight + 1) return true;
  }
  return false;
}).map(t => t.id || t.querySelector('th')?.textContent)"""


def inspect_in_browser(path: Path, shots: Path, name: str) -> dict:
    from playwright.sync_api import sync_playwright

    errors, failed, outside = [], [], []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        page = browser.new_page(viewport={"width": WIDTH, "height": 900})
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.on("requestfailed", lambda r: failed.append(r.url))
        page.on("request", lambda r: None if r.url.startswith(("file:", "data:")) else outside.append(r.url))
        page.goto(path.resolve().as_uri(), wait_until="load")
        got = {
            "images": page.eval_on_selector_all("img", "els => els.map(e => [e.complete, e.naturalWidth])"),
            "claims": page.eval_on_selector_all("#claims tbody tr", "els => els.length"),
            "external": page.eval_on_selector_all(
                "script, link[href], img[src]:not([src^='data:']), [style*='url(']", "els => els.length"
            ),
            "toc": page.eval_on_selector_all(
                "nav.toc a", "els => els.map(a => [a.getAttribute('href'), !!document.getElementById(a.hash.slice(1))])"
            ),
            "figures": page.eval_on_selector_all(
                "figure",
                "els => els.map(f => [f.id, !!f.querySelector('figcaption') && f.querySelector('figcaption')"
                ".textContent.trim().length > 0, (f.querySelector('img')?.alt || '').trim().length > 0])",
            ),
            "header": page.inner_text("header.top"),
            "leaderboard": page.eval_on_selector_all(
                "section.leaderboard table[id$='-leaderboard'] tbody tr", "els => els.map(e => e.innerText)"
            ),
            "csv_links": page.eval_on_selector_all("a[download]", "els => els.map(a => a.download)"),
            "toc_sticky": page.eval_on_selector("nav.toc", "e => getComputedStyle(e).position"),
            # every table whose box, or a box around it, is shorter than its content (a scroll box)
            "boxed": page.eval_on_selector_all("main table", BOXED_JS),
            "captions": page.eval_on_selector_all("figcaption", "els => els.map(e => e.textContent.trim())"),
        }
        page.emulate_media(media="print")
        got["print_hidden"] = page.eval_on_selector_all(
            "main table", "els => els.filter(t => t.getClientRects().length === 0 || t.offsetHeight === 0).length"
        )
        got["print_toc"] = page.eval_on_selector("nav.toc", "e => getComputedStyle(e).display")
        page.pdf(path=str(shots / f"{name}.pdf"), format="A4", print_background=True)  # the supervisor's printout
        page.emulate_media(media="screen")
        shots.mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(shots / f"{name}-first-screen.png"))
        page.screenshot(path=str(shots / f"{name}.png"), full_page=True)
        # one figure section as a reader sees it: the noise study (beyond the paper), else the first study
        page.evaluate(
            "(document.getElementById('study-noise') || document.querySelector('section h2'))"
            ".scrollIntoView({behavior: 'instant'})"
        )
        page.screenshot(path=str(shots / f"{name}-figure.png"))
        browser.close()
    return {**got, "errors": errors, "failed": failed, "outside": outside}


def check(report: Path, n_claims: int, name: str, tmp_path: Path):
    got = inspect_in_browser(report, tmp_path / "shots", name)
    if os.environ.get("IOCBENCH_ARTIFACTS"):
        dest = Path(os.environ["IOCBENCH_ARTIFACTS"])
        dest.mkdir(parents=True, exist_ok=True)
        for png in [*(tmp_path / "shots").glob("*.png"), *(tmp_path / "shots").glob("*.pdf")]:
            shutil.copyfile(png, dest / png.name)
    assert got["errors"] == [], got["errors"]
    assert got["failed"] == [] and got["outside"] == [], (got["failed"], got["outside"])
    assert got["external"] == 0
    assert len(got["images"]) >= 8
    assert all(done and width > 0 for done, width in got["images"]), got["images"]
    assert got["claims"] == n_claims
    assert len(got["toc"]) >= 10 and all(found for _, found in got["toc"]), [h for h, ok in got["toc"] if not ok]
    assert got["figures"] and all(cap and alt for _, cap, alt in got["figures"]), got["figures"]
    assert got["toc_sticky"] == "sticky"
    assert "profile" in got["header"] and "commit" in got["header"] and "hold" in got["header"]
    assert got["boxed"] == [], got["boxed"]  # every table at its full height, none in a scroll box
    numbers = [re.match(r"Fig\. (\d+)\. ", c) for c in got["captions"]]
    assert all(numbers), [c[:40] for c, m in zip(got["captions"], numbers) if not m]
    assert [int(m.group(1)) for m in numbers] == list(range(1, len(numbers) + 1))  # numbered in order
    assert got["print_hidden"] == 0 and got["print_toc"] == "none"  # printed: every table, folded ones too
    assert (tmp_path / "shots" / f"{name}.png").stat().st_size > 10_000
    assert (tmp_path / "shots" / f"{name}.pdf").stat().st_size > 10_000
    return got


def test_report_from_fabricated_results_in_chromium(tmp_path):
    frames = fabricated_frames(True)
    report = build_report(frames, tmp_path / "report.html", extra_provenance={"profile": "fabricated"})
    got = check(report, len(paper_claims(frames)), "report-fabricated", tmp_path)
    assert "fabricated" in got["header"]


def test_reference_report_in_chromium(tmp_path):
    """The report of the committed reference results (quick profile), as a user sees it."""
    from iocbench.report.reproduce import REFERENCE_ROOT, build, load_frames

    report = build("quick", tmp_path / "report.html", REFERENCE_ROOT, reference=True)
    got = check(
        report, len(paper_claims(load_frames("quick", REFERENCE_ROOT, reference=True))), "report-reference", tmp_path
    )
    assert "quick" in got["header"]


def test_user_study_report_in_chromium(tmp_path, monkeypatch):
    """A user's study: the leaderboard heads the page, the performance profiles load, no paper claims."""
    from leaderboard_fixtures import STUDY, known_rows

    from iocbench.report.studyreport import report_study
    from iocbench.study import load_study

    monkeypatch.setenv("IOCBENCH_CACHE_DIR", str(tmp_path / "cache"))
    (tmp_path / "mine.toml").write_text(STUDY)
    study = report_study(load_study(tmp_path / "mine.toml"), set())
    report = build_report({"mine": known_rows()}, tmp_path / "r.html", studies=[study], paper=False,
                          title="iocbench report: mine")  # fmt: skip
    got = inspect_in_browser(report, tmp_path / "shots", "report-user-study")
    assert got["errors"] == [], got["errors"]
    assert got["failed"] == [] and got["outside"] == [] and got["external"] == 0
    assert [row.split("\t")[:2] for row in got["leaderboard"]] == [["1", "A"], ["2", "B"], ["3", "C"]]
    ids = [f[0] for f in got["figures"]]
    assert "fig-performance_profiles_mine" in ids and "fig-critical_difference_mine" in ids
    assert all(done and width > 0 for done, width in got["images"]), got["images"]
    assert got["claims"] == 0 and "holds" not in got["header"]
    assert "lb-mine-leaderboard.csv" in got["csv_links"]
    assert all(found for _, found in got["toc"]), [h for h, ok in got["toc"] if not ok]
