"""Results store (atomic per-cell parquet, compaction) and the resume rules."""

from pathlib import Path

import pandas as pd
import pytest

from iocbench.study.cellspec import RunOptions
from iocbench.study.runner import plan, run_study
from iocbench.study.spec import load_study
from iocbench.study.store import Store, comparable, study_results

PLUGINS = Path(__file__).parent / "plugins"

STUDY = f"""
name = "store"
systems = ["spring1"]
profiles = ["nonlin1"]
Ts = 0.1
N = [20, 30]
D_train = 2
D_val = 2
D_test = 2
seeds = 1
methods = ["{PLUGINS / "lsq.py"}:ConstantLSQ", "{PLUGINS / "misbehave.py"}:Raises",
           "{PLUGINS / "misbehave.py"}:Skips"]
"""


@pytest.fixture()
def study(tmp_path):
    path = tmp_path / "store.toml"
    path.write_text(STUDY)
    return load_study(path)


def test_write_load_compact(tmp_path):
    store = Store("s", tmp_path)
    store.write("k1", [{"key": "k1", "row": 0, "status": "failed", "x": 1.0}])
    store.write(
        "k2", [{"key": "k2", "row": 0, "status": "ok", "x": 2.0}, {"key": "k2", "row": 1, "status": "ok", "x": 3.0}]
    )
    (store.cells_dir / ".k3.123.tmp").write_bytes(b"half a parq")  # a crash mid-write
    assert store.statuses() == {"k1": "failed", "k2": "ok"}
    assert sorted(store.load()["x"]) == [1.0, 2.0, 3.0]
    store.compact()
    assert store.cell_files() == [] and not list(store.cells_dir.glob(".*.tmp"))
    assert sorted(store.load()["x"]) == [1.0, 2.0, 3.0]
    store.write("k1", [{"key": "k1", "row": 0, "status": "ok", "x": 9.0}])  # a retry wins
    assert store.statuses() == {"k1": "ok", "k2": "ok"}
    assert sorted(store.load()["x"]) == [2.0, 3.0, 9.0]


def test_resume_rules_and_failures_never_ok(study, tmp_path):
    root = tmp_path / "runs"
    out = run_study(study, RunOptions(workers=0, root=root, progress=False))
    assert out["counts"] == {"ok": 2, "failed": 2, "skipped": 2}
    store = Store(study.name, root)
    first = {p.name: p.stat().st_mtime_ns for p in store.cell_files()}
    assert plan(study, store)[1] == []  # nothing left to do
    assert run_study(study, RunOptions(workers=0, root=root, progress=False))["run"] == 0
    assert {p.name: p.stat().st_mtime_ns for p in store.cell_files()} == first
    todo = plan(study, store, retry_failed=True)[1]
    assert sorted(c.method for c in todo) == ["test_raises"] * 2
    out = run_study(study, RunOptions(workers=0, root=root, retry_failed=True, progress=False))
    assert out["counts"] == {"failed": 2}
    df = study_results(study, root)
    assert (df[df.method == "test_raises"].status == "failed").all()
    assert len(plan(study, store, force=True)[1]) == 6
    assert list(df["cell"]) == list(range(6))


def test_stale_rows_hidden_unless_all(study, tmp_path):
    root = tmp_path / "runs"
    run_study(study, RunOptions(workers=0, root=root, progress=False))
    Store(study.name, root).write("oldkey", [{"key": "oldkey", "row": 0, "status": "ok"}])
    assert "oldkey" not in set(study_results(study, root)["key"])
    assert "oldkey" in set(study_results(study, root, all_rows=True)["key"])
    a = comparable(study_results(study, root))
    assert not any(c.startswith("prov_") or c.endswith("wall_s") for c in a.columns)
    assert isinstance(a, pd.DataFrame) and len(a) == 6


def test_tables_of_cells_with_mixed_parameter_types_can_be_stored(tmp_path):
    """A parameter that is "select" in one cell and 1 in another (the sliding window's stride) is one
    parquet column of text in a table of several cells; numbers and missing values are kept."""
    import pandas as pd

    from iocbench.study.store import parquet_safe

    df = pd.DataFrame({"param_stride": ["select", 1, None], "param_E": [1, 2, 3], "x": [0.5, 1.0, 2.0]})
    with pytest.raises(Exception, match="param_stride"):
        df.to_parquet(tmp_path / "raw.parquet")
    safe = parquet_safe(df)
    safe.to_parquet(tmp_path / "t.parquet")
    back = pd.read_parquet(tmp_path / "t.parquet")
    assert back["param_stride"].tolist()[:2] == ["select", "1"] and back["param_stride"].isna().tolist()[2]
    assert back["param_E"].tolist() == [1, 2, 3]
    assert df["param_stride"].tolist() == ["select", 1, None]  # the caller's frame is left alone


def test_rows_joined_in_arrow_equal_pandas_concat_with_mixed_and_missing_columns():
    """Store.load joins the cell files in Arrow; a column of several types (a parameter "select" in
    one cell, 1 in another) and columns missing from some files come out as pandas.concat gives them."""
    import pyarrow as pa

    from iocbench.study.store import concat_frames, fast_frame

    frames = [
        pd.DataFrame({"key": ["a", "a"], "param_stride": ["select", "select"], "x": [1.0, 2.0], "ok": [True, False]}),
        pd.DataFrame({"key": ["b"], "param_stride": [1], "y": ["only here"]}),
        pd.DataFrame({"key": ["c"], "x": [3.0], "empty": [None]}),
    ]
    tables = [pa.Table.from_pandas(f, preserve_index=False) for f in frames]
    got = concat_frames(tables)
    pd.testing.assert_frame_equal(fast_frame(got), fast_frame(pd.concat(frames, ignore_index=True)), check_exact=True)
    assert got["param_stride"].tolist()[:3] == ["select", "select", 1]  # values kept, not cast to text
    uniform = concat_frames(tables[:1] + tables[2:])  # no mixed column: joined in Arrow alone
    pd.testing.assert_frame_equal(fast_frame(uniform), fast_frame(pd.concat([frames[0], frames[2]], ignore_index=True)))
