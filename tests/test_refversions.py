"""The one-line note when the installed numeric stack differs from the one a reference was computed with."""

import json

import pandas as pd

from iocbench.commands.report import _versions_note
from iocbench.report.refversions import (
    NUMERIC_STACK,
    computed_with,
    installed_versions,
    recorded_versions,
    reference_mismatch,
    write_versions,
)


def _fabricated(tmp_path, **changed):
    versions = {**installed_versions(), **changed}
    write_versions(tmp_path, versions)
    (tmp_path / "MANIFEST.sha256").write_text("")
    return tmp_path


def test_no_line_when_every_version_matches(tmp_path, capsys):
    ref = _fabricated(tmp_path)
    assert reference_mismatch(ref, "the committed quick reference") is None
    _versions_note(ref, "the committed quick reference")
    assert capsys.readouterr().err == ""


def test_the_line_names_both_versions_of_each_differing_package(tmp_path, capsys):
    now = installed_versions()
    ref = _fabricated(tmp_path, numpy="1.0.0", casadi="0.1")
    _versions_note(ref, "the committed quick reference")
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert f"numpy {now['numpy']}" in err and "numpy 1.0.0" in err
    assert f"casadi {now['casadi']}" in err and "casadi 0.1" in err
    assert "scipy" not in err and "pandas" not in err  # only the differing ones
    assert "the committed quick reference" in err


def test_an_unrecorded_stack_or_a_broken_file_is_no_mismatch(tmp_path):
    assert recorded_versions(tmp_path) == {}
    (tmp_path / "versions.json").write_text("[1, 2]")
    assert recorded_versions(tmp_path) == {}
    (tmp_path / "versions.json").write_text(json.dumps({"numpy": 2, "left-pad": "1", "scipy": "\x1b[31m"}))
    assert recorded_versions(tmp_path) == {}  # non-strings, unknown packages, terminal escapes ignored


def test_versions_come_from_the_rows_when_they_agree():
    rows = pd.DataFrame({"prov_numpy": ["9.9.9", "9.9.9"], "prov_casadi": ["1.0", "2.0"]})
    got = computed_with([rows])
    assert got["numpy"] == "9.9.9"
    assert got["casadi"] == installed_versions()["casadi"]  # two versions: not one stack
    assert set(got) == set(NUMERIC_STACK)


def test_the_committed_references_record_their_stack():
    from iocbench.report.studies import reference_root

    for profile in ("quick", "full"):
        rec = recorded_versions(reference_root(profile))
        assert {"casadi", "numpy"} <= set(rec), profile
