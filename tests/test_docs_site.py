"""The README and the documentation site stay true: the README is one screen with no history in it, the
generated pages follow the code and the committed records, the architecture page names the folders and
modules there are, and no page points outside the repository. (The build itself, warnings as errors and
the gallery executed, is `nox -s docs`, which CI runs.)"""

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
sys.path.insert(0, str(DOCS / "_ext"))
import iocbench_docs  # noqa: E402 - docs/_ext is not a package

README = (ROOT / "README.md").read_text()
PAGES = [ROOT / "README.md", ROOT / "CHANGELOG.md", *sorted(DOCS.glob("*.md")), *sorted(DOCS.glob("examples/*.py"))]


def test_readme_is_one_screen_of_guide_without_history():
    assert len(README.splitlines()) <= 150
    assert "pip install -e . && iocbench reproduce --profile quick\n" in README
    assert 'pip install -c constraints.txt -e ".[test]" && python -m pytest\n' in README
    assert not re.findall(r"\b20\d\d-\d\d-\d\d\b", README)  # no dates
    assert not re.findall(r"\b(?=[0-9a-f]*[a-f])(?=[0-9a-f]*\d)[0-9a-f]{7,40}\b", README)  # no commit hashes
    # no timings typed by hand: a number followed by a unit of time
    assert not re.findall(r"\d\s*(?:s|ms|us|min|h|seconds|minutes)\b", README), "timing in README"


def test_readme_rule_checks_reject_what_they_must():
    """The patterns above find a date, a hash and a timing (they are not vacuous)."""
    assert re.findall(r"\b20\d\d-\d\d-\d\d\b", "on 2026-12-18")
    assert re.findall(r"\b(?=[0-9a-f]*[a-f])(?=[0-9a-f]*\d)[0-9a-f]{7,40}\b", "at 8f902a8")
    assert re.findall(r"\d\s*(?:s|ms|us|min|h|seconds|minutes)\b", "took 1 min 11 s")


def test_readme_links_and_picture_exist():
    for target in re.findall(r"\]\(([^)#]+)\)", README):
        assert (ROOT / target).is_file(), target
    assert "docs/_static/leaderboard.png" in README


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_no_page_points_outside_the_repository(page):
    text = page.read_text()
    outside = ("../" + "shared", "shared/" + "DESIGN", "DESIGN" + ".md")  # spelled apart: this file names none
    assert not any(s in text for s in outside), page
    assert not re.search(r"\\label\{|\\ref\{|\\eqref\{", text)  # LaTeX labels
    assert not re.search(r"\bissue\s*#?\d+|(?<![\w&])#\d+\b", text, re.IGNORECASE), page


ENTRY_POINT_GROUPS = {"iocbench.methods", "iocbench.systems", "iocbench.profiles"}


def _names(text: str) -> set[str]:
    return set(re.findall(r"`(iocbench(?:\.\w+)+)(?:\(|`)", text))


@pytest.mark.parametrize("page", [p for p in PAGES if p.suffix == ".md"], ids=lambda p: p.name)
def test_every_dotted_iocbench_name_a_page_gives_exists(page):
    """`iocbench.x.y` in a page is a module or an attribute of one (``iocbench.build_report`` is not), or one
    of the entry-point groups plugins of other distributions register under."""
    import importlib.util

    for name in sorted(_names(page.read_text()) - ENTRY_POINT_GROUPS):
        parts = name.split(".")
        for cut in range(len(parts), 0, -1):
            module = ".".join(parts[:cut])
            try:
                found = importlib.util.find_spec(module) is not None
            except ImportError:
                found = False
            if not found:
                continue
            if cut == len(parts):
                break  # a module: found without running it (iocbench.__main__ would run the command)
            obj = importlib.import_module(module)
            for attr in parts[cut:]:
                assert hasattr(obj, attr), f"{page.name}: {name} does not exist"
                obj = getattr(obj, attr)
            break
        else:
            pytest.fail(f"{page.name}: {name} does not import")


def test_dotted_name_check_rejects_a_name_that_does_not_exist():
    import iocbench

    assert _names("`iocbench.build_report(studies=[...])`") == {"iocbench.build_report"}
    assert not hasattr(iocbench, "build_report")


def _folder_table() -> set[str]:
    text = (DOCS / "design.md").read_text()
    table = text[text.index("| folder | what | layer |") :].split("\n\n")[0]
    return {re.match(r"\| `([^`]+)/` \|", row).group(1) for row in table.splitlines()[2:]}


def test_architecture_page_names_every_folder_there_is():
    tracked = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    tracked = [Path(p) for p in tracked.splitlines()]
    top = {p.parts[0] for p in tracked if len(p.parts) > 1}
    package = {str(p.parent.as_posix()) for p in tracked if p.parts[0] == "iocbench" and len(p.parts) > 1}
    documented = _folder_table()
    assert top <= documented, top - documented
    assert package <= documented, package - documented
    assert all((ROOT / d).is_dir() for d in documented), [d for d in documented if not (ROOT / d).is_dir()]


def test_study_keys_page_lists_every_key_of_the_code():
    from iocbench.study import spec

    page = iocbench_docs.study_keys_page()
    for key in [*spec.TOP_KEYS, *spec.REPORT_KEYS, *spec.STYLE, *spec.MODES]:
        assert f"`{key}`" in page, key
    for axis in spec.AXES:
        assert f"`{axis}`" in page or f"`{axis}s`" in page, axis


def test_study_keys_page_example_is_a_valid_study(tmp_path):
    from iocbench.study.spec import load_study

    example = iocbench_docs.EXAMPLE.replace('"my_pendulum.py:DampedPendulum", ', "")
    path = tmp_path / "my_study.toml"
    path.write_text(example)
    study = load_study(str(path))
    assert study.name == "my_study" and len(study.cells()) > 0


def test_study_keys_page_scenario_examples_are_valid_studies(tmp_path):
    from iocbench.cli import main
    from iocbench.study.spec import load_study

    path = tmp_path / "my_scenarios.toml"
    path.write_text(iocbench_docs.SCENARIO_EXAMPLE)
    study = load_study(str(path))
    assert len(study.cells()) == 4  # demonstrator.horizon x observation.every
    demos = ["--system", "sys1", "--profile", "theta_m1", "--Ts", "0.1", "--N", "30", "--count", "9"]
    assert main(["demos", *demos, "--seed", "0", "--out", str(tmp_path / "demos.npz")]) == 0
    path = tmp_path / "my_recordings.toml"
    path.write_text(iocbench_docs.RECORDED_EXAMPLE)
    assert len(load_study(str(path)).cells()) == 2


def test_study_keys_page_tables_come_from_the_code_declarations():
    from iocbench.scenario import demonstrator, observation
    from iocbench.study import scoring, spec

    page = iocbench_docs.study_keys_page()
    for table, keys in (
        ("report", spec.REPORT_KEYS),
        ("scoring", scoring.SCORING_KEYS),
        ("demonstrator", demonstrator.KEYS),
        ("observation", observation.KEYS),
    ):
        section = page[page.index(f"## The `[{table}]` table") :].split("\n## ")[0]
        for key in keys:
            assert f"| `{key}` |" in section, (table, key)
    for pairing in ("independent", "common"):
        assert f"`{pairing}`" in page


def test_study_keys_page_refuses_a_key_it_does_not_document(monkeypatch):
    from iocbench.study import spec

    monkeypatch.setattr(spec, "TOP_KEYS", spec.TOP_KEYS | {"scenario"})
    with pytest.raises(ValueError, match="undocumented.*scenario"):
        iocbench_docs.study_keys_page()
    monkeypatch.setattr(spec, "TOP_KEYS", spec.TOP_KEYS - {"scenario", "evaluate"})
    with pytest.raises(ValueError, match="documented but unknown.*evaluate"):
        iocbench_docs.study_keys_page()


def test_cli_page_csv_example_imports(tmp_path):
    from iocbench.cli import main
    from iocbench.core.demofiles import load_npz

    text = (DOCS / "cli.md").read_text()
    csv = re.search(r"```text\n(demo,t,.*?)```", text, re.S).group(1)
    (tmp_path / "recorded.csv").write_text(csv)
    out = tmp_path / "demos.npz"
    assert "iocbench import recorded.csv demos.npz --system spring1" in text
    assert main(["import", str(tmp_path / "recorded.csv"), str(out), "--system", "spring1"]) == 0
    demos = load_npz(out)
    assert demos.D == 2 and demos.N == 2 and demos.meta["mask"].sum() == demos.meta["mask"].size - 1


def test_study_keys_page_refuses_a_table_that_is_no_study_key(monkeypatch):
    monkeypatch.setitem(iocbench_docs.TABLE_KEYS, "made_up", ("iocbench.study.spec:REPORT_KEYS", "x"))
    with pytest.raises(ValueError, match="no study key.*made_up"):
        iocbench_docs.study_keys_page()


def test_performance_page_gives_every_record_with_its_command(tmp_path):
    records = sorted((ROOT / "results" / "reference" / "perf").glob("*.json"))
    assert records
    page = iocbench_docs.performance_page(records)
    for path in records:
        rec = json.loads(path.read_text())
        assert f"## `{path.name}`" in page and f"Measured by `{rec['command']}`." in page
    bare = tmp_path / "bare.json"
    bare.write_text(json.dumps({"cells": 3}))
    assert "The record names no command." in iocbench_docs.performance_page([bare])
    rows = tmp_path / "rows.json"
    rows.write_text(json.dumps([{"case": "a", "wall_s": 1.23456}]))
    assert "| a | 1.23 |" in iocbench_docs.performance_page([rows])


def test_results_columns_page_is_generated_from_the_column_declarations():
    from iocbench.scoring import columns

    page = iocbench_docs.results_columns_page()
    for c in columns.COLUMNS:
        assert f"| `{c.name}` | {c.dtype} | {c.unit} |" in page, c.name
    # a column of a stored reference table is declared (by name or family), so the page explains it
    import pyarrow.parquet as pq

    for table in sorted((ROOT / "results" / "reference" / "full").glob("*/table.parquet"))[:1]:
        for name in pq.read_schema(table).names:
            assert columns.column(name) is not None, name


def test_results_columns_page_refuses_a_group_it_has_no_title_for(monkeypatch):
    from iocbench.scoring import columns

    extra = columns.Column("made_up", "float", "", True, "a made-up score", group="made-up group")
    monkeypatch.setattr(columns, "COLUMNS", (*columns.COLUMNS, extra))
    with pytest.raises(ValueError, match="made-up group"):
        iocbench_docs.results_columns_page()


def test_every_docs_page_is_in_a_toctree():
    index = (DOCS / "index.md").read_text()
    pages = {p.stem for p in DOCS.glob("*.md")} - {"index"}
    listed = set(re.findall(r"^([\w/]+)$", index, re.M))
    assert pages <= listed, pages - listed


def test_gallery_has_the_five_examples():
    titles = {}
    for path in sorted((DOCS / "examples").glob("plot_*.py")):
        doc = path.read_text().split('"""')[1].strip().splitlines()
        titles[path.stem] = doc[0]
        assert set(doc[1]) == {"="} and len(doc[1]) == len(doc[0]), path  # a sphinx-gallery title
    assert list(titles.values()) == [
        "Fit a shipped method",
        "Your own system",
        "Your own method",
        "Your own study and its report",
        "Reading the results in pandas",
    ]
