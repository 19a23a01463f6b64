"""`iocbench report` / `reproduce` end by saying where the report is (absolute path, file:// URL) and how
the paper's claims fared; `report --reference` without reference results fails in one line."""

import pytest

from iocbench.cli import main


@pytest.mark.slow
def test_report_reference_ends_with_the_url_and_the_verdicts(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["report", "--reference", "--out", "out/r.html"]) == 0
    err = capsys.readouterr().err
    path = (tmp_path / "out" / "r.html").resolve()
    assert f"report: {path}" in err and f"open it: {path.as_uri()}" in err
    assert "paper claims: 7 claims: 7 hold, 0 partly, 0 do not hold, 0 no data" in err


def test_report_reference_without_reference_results_fails_in_one_line(tmp_path, capsys):
    assert main(["report", "--reference", "--results", str(tmp_path / "none"), "--out", str(tmp_path / "r.html")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no reference results" in err
    assert not (tmp_path / "r.html").exists()
