"""A cell is a pure function of its parameters: seeds, keys, rows, estimate JSON."""

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from iocbench.estimate import from_dict as estimate_from_dict
from iocbench.study import keys
from iocbench.study.cell import execute_cell, run_cell
from iocbench.study.spec import load_study

PLUGINS = Path(__file__).parent / "plugins"

STUDY = f"""
name = "cell"
systems = ["spring1"]
profiles = ["nonlin1"]
Ts = 0.1
N = 20
D_train = 3
D_val = 2
D_test = 2
seeds = [0, 1]
evaluate = {{"Ts, N" = [[0.05, 20], [0.1, 40]]}}
methods = ["{PLUGINS / "lsq.py"}:ConstantLSQ", "{PLUGINS / "misbehave.py"}:Raises",
           "{PLUGINS / "misbehave.py"}:Skips"]
"""


@pytest.fixture(scope="module")
def cells(tmp_path_factory):
    path = tmp_path_factory.mktemp("cell") / "cell.toml"
    path.write_text(STUDY)
    return load_study(path).cells()


def strip(rows):
    return [
        {k: v for k, v in r.items() if k not in ("fit_wall_s", "cell_wall_s", "started_at", "finished_at", "prov_pid")}
        for r in rows
    ]


def test_rows_metrics_and_determinism(cells):
    lsq = cells[0]
    rows = run_cell(lsq)
    assert [r["row"] for r in rows] == [0, 1, 2]
    assert [(r["eval_Ts"], r["eval_N"], r["evaluated_on"]) for r in rows] == [
        (0.1, 20, "test"),
        (0.05, 20, "eval"),
        (0.1, 40, "eval"),
    ]
    r0 = rows[0]
    assert r0["status"] == "ok" and r0["method"] == "test_lsq"
    for m in ("val_error", "test_error", "weight_error_max", "weight_error_rms", "fit_wall_s"):
        assert np.isfinite(r0[m]) and r0[m] >= 0, m
    assert r0["eval_error"] == r0["test_error"]
    assert rows[1]["eval_error"] != r0["test_error"]  # new demonstrations at the other Ts
    assert r0["iterations"] == 1
    assert strip(run_cell(lsq)) == strip(rows)  # pure: same parameters, same row


def test_estimate_json_redraws_theta(cells):
    row = run_cell(cells[0])[0]
    est = estimate_from_dict(json.loads(row["estimate"]), allow_path_plugins=True)  # the test plugin is a file
    t = np.linspace(0, 3, 7)
    assert est.theta(t).shape == (7, 3)
    assert "wall_s" not in json.loads(row["estimate"])["diagnostics"]


def test_seeds_from_data_parameters_only(cells):
    by = {(c.method, c.seed): c for c in cells}
    a, b = run_cell(by["test_lsq", 0])[0], execute_cell(by["test_raises", 0])[0]
    assert (a["seed_train"], a["seed_val"], a["seed_test"]) == (b["seed_train"], b["seed_val"], b["seed_test"])
    assert len({a["seed_train"], a["seed_val"], a["seed_test"]}) == 3
    c = run_cell(by["test_lsq", 1])[0]
    assert c["seed_train"] != a["seed_train"]


def test_failed_and_skipped_rows(cells):
    by = {(c.method, c.seed): c for c in cells}
    failed = execute_cell(by["test_raises", 0])
    assert len(failed) == 3 and {r["status"] for r in failed} == {"failed"}
    assert "always raises" in failed[0]["reason"] and "Traceback" in failed[0]["traceback"]
    skipped = execute_cell(by["test_skips", 0])
    assert {r["status"] for r in skipped} == {"skipped"} and skipped[0]["reason"] == "not for N=20"
    with pytest.raises(RuntimeError):
        run_cell(by["test_raises", 0])


def test_keys_follow_parameters_and_code(cells):
    c = cells[0]
    assert keys.cell_id(c) == c.cell_id
    assert keys.content_key(c, c.code) == c.key
    assert keys.content_key(replace(c, N=21), c.code) != c.key
    assert keys.content_key(c, {**c.code, "method": "0" * 16}) != c.key
    assert keys.content_key(c, {**c.code, "core": "0" * 16}) != c.key
    assert keys.cell_id(replace(c, study="renamed")) == c.cell_id


def test_a_cell_is_frozen_typed_and_survives_pickling(cells):
    import pickle

    c = cells[0]
    with pytest.raises(AttributeError):
        c.N = 21  # frozen
    assert isinstance(c.Ts, float) and isinstance(c.N, int) and isinstance(c.evaluate, tuple)
    back = pickle.loads(pickle.dumps(c))
    assert back == c and keys.cell_id(back) == c.cell_id
    assert keys.derive_seed("a", 1) == keys.derive_seed("a", 1) != keys.derive_seed("a", 2)


def test_cells_sharing_their_data_reuse_one_generation_and_give_the_rows_of_a_fresh_process(cells):
    """The methods of a study share demonstration sets: a cell process generates each once
    (iocbench.study.democache) and every cell still gets the rows it gets alone."""
    from iocbench.study import democache

    lsq = cells[0]
    democache._pair.cache_clear()
    democache.truth_error.cache_clear()
    first = run_cell(lsq)
    fresh = strip(first)
    made = democache._pair.cache_info().misses
    assert made == 5  # train, val, test and the two evaluation points' sets
    again = strip(run_cell(lsq))
    assert democache._pair.cache_info().misses == made and democache._pair.cache_info().hits >= 5
    assert democache.truth_error.cache_info().hits == 1
    assert again == fresh
    # what a method gets is a copy: changing it changes no later cell's data
    seed = first[0]["seed_train"]
    hits = democache._pair.cache_info().hits
    pair = democache.demo_pair(lsq.system_ref, lsq.profile_ref, lsq.Ts, lsq.N, lsq.D_train, seed, lsq.noise)
    pair[1].x[:] = 1e9
    assert democache._pair.cache_info().hits == hits + 1  # it was the training set
    assert strip(run_cell(lsq)) == fresh
    # another seed is another set
    other = next(c for c in cells if c.seed != lsq.seed and c.method == lsq.method)
    run_cell(other)
    assert democache._pair.cache_info().misses > made
