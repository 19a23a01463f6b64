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
    (tmp_path / "out").mkdir()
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


def test_the_last_line_says_pass_or_fail_first_and_explains_no_data():
    from iocbench.commands.report import outcome_lines

    summary = {
        "line": "the paper's claims: 8 claims: 7 hold, 0 partly, 0 do not hold, 1 no data",
        "reference_differs": 0,
        "no_data": [{"claim": "A better estimate generalises better", "why": "12 cells, no group with 3 seeds"}],
    }
    lines = outcome_lines(summary)
    assert lines[-1].startswith("PASS: 0 verdict(s) differ") and "8 claims" in lines[-1] and "no data" in lines[-1]
    assert lines[0] == 'no data: "A better estimate generalises better": 12 cells, no group with 3 seeds'
    assert outcome_lines({**summary, "reference_differs": 2})[-1].startswith("FAIL: 2 verdict(s) differ")
    # not compared with a reference (the full profile, a user's study): the counts, no PASS/FAIL
    assert outcome_lines({"line": "x: 1 claims"}) == ["claims: x: 1 claims"]
