"""`iocbench report` / `reproduce` end by saying where the report is (absolute path, file:// URL) and how
the paper's claims fared; `report --reference` without reference results fails in one line."""

import re
from pathlib import Path

import pytest

from iocbench.cli import main
from iocbench.report.reference import README_MARKERS


@pytest.mark.slow
def test_report_reference_ends_with_the_url_and_the_verdicts(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["report", "--reference", "--out", "out/r.html"]) == 0
    err = capsys.readouterr().err
    path = (tmp_path / "out" / "r.html").resolve()
    assert f"report: {path}" in err and f"open it: {path.as_uri()}" in err
    # the same counts as the claims table of docs/claims.md, written from the reference by `iocbench reference`
    readme = (Path(__file__).resolve().parent.parent / "docs" / "claims.md").read_text()
    block = readme[readme.index(README_MARKERS[0]) : readme.index(README_MARKERS[1])]
    # two tables: the paper's claims, then the suite's own checks, each counted on its own
    paper, suite = block.split("**The suite's own checks**")
    lines = []
    for title, part in (("the paper's claims", paper), ("the suite's own checks", suite)):
        verdicts = re.findall(r"\| \*\*(holds|partly|does not hold|no data)\*\* \|", part)
        n = {v: verdicts.count(v) for v in ("holds", "partly", "does not hold", "no data")}
        lines.append(
            f"{title}: {len(verdicts)} claims: {n['holds']} hold, {n['partly']} partly, "
            f"{n['does not hold']} do not hold, {n['no data']} no data"
        )
    expected = "claims: " + "; ".join(lines)
    assert len(re.findall(r"\*\*holds\*\*", block)) > 7 and expected in err, (expected, err)


def test_report_reference_without_reference_results_fails_in_one_line(tmp_path, capsys):
    assert main(["report", "--reference", "--results", str(tmp_path / "none"), "--out", str(tmp_path / "r.html")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no reference results" in err
    assert not (tmp_path / "r.html").exists()
