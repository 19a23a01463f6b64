"""Storing the committed reference (iocbench.report.reference.save_reference) on the shipped ``tiny``
study, standing in for a reproduction's studies: a study with cells missing for the current code is
refused (its table would decide the claims on part of the grid), and ``studies`` rewrites only the
named tables and keeps the others byte for byte."""

import pytest

from iocbench.api import run_study
from iocbench.report import reference
from iocbench.report.reference import MANIFEST, save_reference, verify_manifest


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    summary = run_study("tiny", results=root)
    assert summary["counts"].get("ok") == summary["total"]
    return root


@pytest.fixture
def one_study(monkeypatch):
    monkeypatch.setattr(reference, "study_names", lambda profile: {"tiny": "tiny"})


def test_saves_every_study_with_a_manifest(results, one_study, tmp_path):
    manifest = save_reference("quick", tmp_path, results)
    assert manifest == tmp_path / MANIFEST
    assert manifest.read_text().split()[1] == "tiny/table.parquet"
    assert verify_manifest(tmp_path) == []


def test_refuses_a_study_with_cells_missing(results, one_study, tmp_path):
    import shutil

    partial = tmp_path / "runs"
    shutil.copytree(results, partial)
    cell = sorted((partial / "tiny").rglob("*.parquet"))[0]
    cell.unlink()
    with pytest.raises(ValueError, match=r"study 'tiny': 1 of its 8 cells have no results for the current code"):
        save_reference("quick", tmp_path / "ref", partial)
    assert not (tmp_path / "ref" / MANIFEST).exists()


def test_studies_keeps_the_other_tables(results, one_study, tmp_path):
    save_reference("quick", tmp_path, results)
    table = tmp_path / "tiny" / "table.parquet"
    before = table.read_bytes()
    table.write_bytes(before + b"")  # the same bytes, a new modification time
    save_reference("quick", tmp_path, tmp_path / "no-results-here", studies=[])
    assert table.read_bytes() == before and verify_manifest(tmp_path) == []


def test_studies_names_must_be_of_the_profile_and_kept_tables_must_exist(results, one_study, tmp_path):
    with pytest.raises(ValueError, match=r"studies \['paper_compare_full'\] are not studies of the quick"):
        save_reference("quick", tmp_path, results, studies=["paper_compare_full"])
    with pytest.raises(ValueError, match=r"study 'tiny': no committed table at .* to keep"):
        save_reference("quick", tmp_path, results, studies=[])


def test_reference_command_passes_studies(results, one_study, tmp_path, monkeypatch):
    from iocbench.cli import main

    assert main(["reference", "--profile", "quick", "--results", str(results), "--to", str(tmp_path),
                 "--figures", "", "--readme", ""]) == 0  # fmt: skip
    calls = []
    monkeypatch.setattr(reference, "save_reference", lambda *a: calls.append(a) or tmp_path / MANIFEST)
    assert main(["reference", "--to", str(tmp_path), "--studies", "tiny", "--figures", "", "--readme", ""]) == 0
    assert calls[-1][3] == ["tiny"]
