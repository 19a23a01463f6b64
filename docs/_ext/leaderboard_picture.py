"""The README's picture: the leaderboard table and the critical-difference diagram of a report's comparison
study, screenshot in Chromium (Playwright, a test extra; Debian's ``chromium``).

    iocbench report --reference --out /tmp/ref/report.html
    python docs/_ext/leaderboard_picture.py /tmp/ref/report.html docs/_static/leaderboard.png

Rerun both after the report's leaderboard changes or the reference is regenerated.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

#: ids of the report's elements the picture keeps (the rest of the leaderboard section is hidden)
SECTION, TABLE, FIGURE = "leaderboard-compare", "lb-compare-leaderboard", "fig-critical_difference_compare"

HIDE = """([section, table, figure]) => {
  const sec = document.getElementById(section);
  if (!sec) throw new Error('no element #' + section);
  let seenTable = false;
  for (const ch of Array.from(sec.children)) {
    const has = (id) => ch.id === id || ch.querySelector('#' + id);
    if (has(table)) { seenTable = true; continue; }
    if (ch.tagName === 'H2' || has(figure)) continue;
    if (!seenTable && ch.tagName === 'P') continue;  // the study's one-line introduction
    if ((ch.textContent || '').trim().startsWith('Friedman test')) continue;
    ch.style.display = 'none';
  }
}"""


def main(report: str, out: str) -> int:
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=shutil.which("chromium"), args=["--no-sandbox"])
        page = browser.new_page(viewport={"width": 1100, "height": 900})
        page.goto(Path(report).resolve().as_uri())
        page.evaluate(HIDE, [SECTION, TABLE, FIGURE])
        page.locator(f"#{SECTION}").screenshot(path=out)
        browser.close()
    print(out)
    return 0


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit("usage: python docs/_ext/leaderboard_picture.py REPORT.html OUT.png")
    sys.exit(main(sys.argv[1], sys.argv[2]))
