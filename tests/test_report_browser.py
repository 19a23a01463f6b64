import pytest

"""The HTML report opens from disk in headless Chromium: no console errors, no failed requests,
every image loaded, one claims row per claim; a full-page screenshot is saved as a test artifact.

Needs Debian's chromium (/usr/bin/chromium, installed by .ci/run) and Playwright's Python API.
"""

import os
import shutil
from pathlib import Path

from report_fixtures import fabricated_frames

from iocbench.report.claims import paper_claims
from iocbench.report.html import build_report

pytestmark = pytest.mark.slow  # separate processes / real solves: the full-suite run covers them

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
ARTIFACTS = Path(os.environ.get("IOCBENCH_ARTIFACTS", Path(__file__).resolve().parent.parent / "test-artifacts"))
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


def inspect_in_browser(path: Path, screenshot: Path) -> dict:
    from playwright.sync_api import sync_playwright

    errors, failed = [], []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        page = browser.new_page()
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.on("requestfailed", lambda r: failed.append(r.url))
        page.goto(path.resolve().as_uri(), wait_until="load")
        images = page.eval_on_selector_all("img", "els => els.map(e => [e.complete, e.naturalWidth])")
        claims = page.eval_on_selector_all("#claims tbody tr", "els => els.length")
        external = page.eval_on_selector_all(
            "script[src], link[href], img[src]:not([src^='data:'])", "els => els.length"
        )
        screenshot.parent.mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(screenshot), full_page=True)
        browser.close()
    return {"errors": errors, "failed": failed, "images": images, "claims": claims, "external": external}


def check(report: Path, n_claims: int, name: str):
    got = inspect_in_browser(report, ARTIFACTS / f"{name}.png")
    assert got["errors"] == [], got["errors"]
    assert got["failed"] == [], got["failed"]
    assert got["external"] == 0
    assert len(got["images"]) >= 8
    assert all(done and width > 0 for done, width in got["images"]), got["images"]
    assert got["claims"] == n_claims
    assert (ARTIFACTS / f"{name}.png").stat().st_size > 10_000


def test_report_from_fabricated_results_in_chromium(tmp_path):
    frames = fabricated_frames(True)
    report = build_report(frames, tmp_path / "report.html")
    check(report, len(paper_claims(frames)), "report-fabricated")


def test_reference_report_in_chromium(tmp_path):
    """The report of the committed reference results (quick profile), as a user sees it."""
    from iocbench.report.reproduce import REFERENCE_ROOT, build, load_frames

    report = build("quick", tmp_path / "report.html", REFERENCE_ROOT, reference=True)
    check(report, len(paper_claims(load_frames("quick", REFERENCE_ROOT, reference=True))), "report-reference")
