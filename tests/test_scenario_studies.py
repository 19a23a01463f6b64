"""Scenario keys in study files: validation at load (one line naming file, key and value, before any
cell runs), `iocbench import`, and tiny scenario studies run end to end into a report with a leaderboard."""

import glob
import textwrap

import numpy as np
import pandas as pd
import pytest

from iocbench.cli import main
from iocbench.core.demofiles import DataError, load_npz
from iocbench.scenario import capabilities, recorded
from iocbench.study.spec import StudyError, load_study

HEAD = """
name = "{name}"
systems = ["{system}"]
profiles = ["constant"]
Ts = 0.1
N = 12
D_train = 3
D_val = 2
D_test = 2
seeds = {seeds}
"""
METHODS = '\n[[methods]]\nname = "spioc"\n\n[[methods]]\nname = "per-step-kkt"\n'
POSITIONS = '["x1", "x2", "x3"]'
ALL = '["x1", "x1dot", "x2", "x2dot", "x3", "x3dot"]'


def study(tmp_path, name, body, system="sys1", seeds=1):
    path = tmp_path / f"{name}.toml"
    path.write_text(HEAD.format(name=name, system=system, seeds=seeds) + textwrap.dedent(body) + METHODS)
    return path


def demos_file(tmp_path, name="rec.npz", system="sys1", count=8, N=12):
    out = tmp_path / name
    args = ["demos", "--system", system, "--count", str(count), "--N", str(N), "--noise", "0.001", "--out", str(out)]
    assert main(args) == 0
    return out


@pytest.mark.parametrize(
    "body, key, value",
    [
        ('[observation]\nstates = ["x1", "q9"]\n', "observation.states", "'q9'"),
        ("[observation]\nevery = 0\n", "observation.every", "0"),
        ("[observation]\nmissing = 1.5\n", "observation.missing", "1.5"),
        ("[observation]\nmissing = [0.1, 1.5]\n", "observation.missing", "1.5"),
        ('[demonstrator]\nkind = "mpc"\nhorizon = -2\n', "demonstrator.horizon", "-2"),
        ("[mismatch]\nmass = 1.2\n", "mismatch.mass", "1.2"),
        ('data = "nothere.npz"\n', "data", "'.*nothere.npz'"),
        ("noise = 0.01\n[observation]\nnoise = 0.02\n", "observation.noise", "0.02"),
        ('data = "rec.npz"\n[mismatch]\nm1 = 1.2\n', "data", "'rec.npz'"),
        ("evaluate = {N = [20]}\n[mismatch]\nm1 = 1.2\n", "evaluate", r"\[\{'N': 20\}\]"),
    ],
)
def test_bad_scenario_values_fail_at_load_in_one_line(tmp_path, body, key, value):
    path = study(tmp_path, "bad", body)
    with pytest.raises(StudyError, match=rf"^{path}: key '{key}': value {value}: [^\n]+$"):
        load_study(path)


def test_a_data_file_of_other_dimensions_fails_at_load(tmp_path):
    demos_file(tmp_path, "sys2.npz", system="sys2")
    path = study(tmp_path, "dims", 'data = "sys2.npz"\n')
    with pytest.raises(StudyError, match=rf"^{path}: key 'data': value '.*sys2.npz': the file's states \[[^\n]+sys1"):
        load_study(path)


def test_a_mask_of_the_wrong_shape_fails_at_load(tmp_path):
    good = load_npz(demos_file(tmp_path))
    arrays = {k: getattr(good, k) for k in ("x", "u", "t")}
    names = {"state_names": np.array(good.state_names), "input_names": np.array(good.input_names)}
    np.savez(tmp_path / "masked.npz", **arrays, **names, Ts=np.array(good.Ts), mask=np.ones((8, 13, 5), bool))
    with pytest.raises(DataError, match=r"field 'mask': shape \(8, 13, 5\), expected \(8, 13, 6\)"):
        load_npz(tmp_path / "masked.npz")
    path = study(tmp_path, "mask", 'data = "masked.npz"\n')
    with pytest.raises(StudyError, match=rf"^{path}: key 'data': value '.*masked.npz': .*field 'mask': shape"):
        load_study(path)


def test_a_data_file_needs_enough_demos_and_the_study_grid(tmp_path):
    demos_file(tmp_path, count=5)
    with pytest.raises(StudyError, match=r"key 'data': value '.*rec.npz': the file has 5 demonstrations; D_train"):
        load_study(study(tmp_path, "few", 'data = "rec.npz"\n'))
    demos_file(tmp_path, "long.npz", count=8, N=20)
    with pytest.raises(StudyError, match=r"the file has Ts = 0.1, N = 20; the study has Ts = 0.1, N = 12"):
        load_study(study(tmp_path, "long", 'data = "long.npz"\n'))


def test_scenario_lists_are_grid_axes_stored_with_the_cells(tmp_path):
    s = load_study(study(tmp_path, "axes", f"[observation]\nstates = [{POSITIONS}, {ALL}]\nevery = [1, 2]\n"))
    cells = s.cells()
    assert len(cells) == 8 and len({c.cell_id for c in cells}) == 8
    assert {(tuple(c.scenario["observation"]["states"]), c.scenario["observation"]["every"]) for c in cells} == {
        (tuple(p), e) for p in (["x1", "x2", "x3"], ["x1", "x1dot", "x2", "x2dot", "x3", "x3dot"]) for e in (1, 2)
    }
    plain = load_study(study(tmp_path, "plain", "")).cells()
    assert all(c.scenario == {} and "scenario" not in c.identity() for c in plain)


CSV_HEAD = "demo,t,x1,x1dot,x2,x2dot,x3,x3dot,f1,f2,f3\n"


def _csv_rows(demo, steps=4, blank_state=False):
    rows = []
    for k in range(steps + 1):
        x = ["" if blank_state and k == 1 and j == 1 else f"{0.1 * j + k}" for j in range(6)]
        u = ["", "", ""] if k == steps else ["0.5", "0.1", "-0.2"]
        rows.append(",".join([str(demo), f"{0.1 * k:.1f}", *x, *u]))
    return rows


def test_import_csv_writes_a_masked_npz(tmp_path, capsys):
    src = tmp_path / "rec.csv"
    src.write_text(CSV_HEAD + "\n".join(_csv_rows(0, blank_state=True) + _csv_rows(1)) + "\n")
    assert main(["import", str(src), str(tmp_path / "rec.npz"), "--system", "sys1"]) == 0
    assert "wrote" in capsys.readouterr().out
    d = load_npz(tmp_path / "rec.npz")
    assert (d.D, d.N, d.Ts) == (2, 4, 0.1) and d.theta is None
    assert d.meta["mask"].sum() == d.meta["mask"].size - 1 and not d.meta["mask"][0, 1, 1]
    seen = recorded.load(tmp_path / "rec.npz")  # what a study's cells get: the masked entry is NaN
    assert np.isnan(seen.x[0, 1, 1]) and np.isfinite(np.delete(seen.x.reshape(-1), 7)).all()
    assert capabilities.not_applicable(object, seen) == "needs the full state; not observed: x1dot"


def test_import_reports_every_malformed_row_in_one_line_each(tmp_path, capsys):
    rows = _csv_rows(0) + _csv_rows(1)
    rows[2] = rows[2].replace("2.3", "abc", 1)  # demo 0, k = 2, column x2dot holds 2.3
    rows[6] = "1,0.1,1,2,3"  # too few cells
    rows[8] = rows[8].replace("0.5", "inf", 1)
    src = tmp_path / "bad.csv"
    src.write_text(CSV_HEAD + "\n".join(rows) + "\n")
    assert main(["import", str(src), str(tmp_path / "bad.npz"), "--system", "sys1"]) == 2
    err = [line for line in capsys.readouterr().err.splitlines() if line.startswith("import: ")]
    assert err[:3] == [
        f"import: {src}:4: column 'x2dot': value 'abc': not a number",
        f"import: {src}:8: 5 cells: expected 11 (demo,t,x1,x1dot,x2,x2dot,x3,x3dot,f1,f2,f3)",
        f"import: {src}:10: column 'f1': value 'inf': not finite",
    ]
    # what the dropped row leaves (a gap in demo 1's grid, a short demo): each named by line and value too
    assert all(line.startswith(f"import: {src}:") and ": value " in line for line in err[3:])
    assert any("step 0.19999999999999998 s is not Ts = 0.1 s" in line for line in err[3:])
    assert not (tmp_path / "bad.npz").exists()


def test_import_rejects_a_wrong_header(tmp_path, capsys):
    src = tmp_path / "h.csv"
    src.write_text("demo,t,a,b\n0,0,1,2\n")
    assert main(["import", str(src), str(tmp_path / "h.npz"), "--system", "sys1"]) == 2
    assert f"{src}:1: header ['demo', 't', 'a', 'b']: expected the columns" in capsys.readouterr().err


def _rows(root, name):
    df = pd.concat(pd.read_parquet(f) for f in glob.glob(str(root / name / "cells" / "*.parquet")))
    return df[df["evaluated_on"] == "test"]


@pytest.mark.slow
def test_scenario_studies_run_end_to_end_into_a_report_with_a_leaderboard(tmp_path, capsys):
    demos_file(tmp_path)
    studies = {
        "positions": study(tmp_path, "positions", f"[observation]\nstates = [{POSITIONS}, {ALL}]\n"),
        "mpc": study(tmp_path, "mpc", '[demonstrator]\nkind = "mpc"\nhorizon = 4\n', seeds=2),
        "mismatch": study(tmp_path, "mismatch", "[mismatch]\nm1 = 1.2\nk2 = 0.8\n"),
        "recorded": study(tmp_path, "recorded", 'data = "rec.npz"\n', seeds=2),
    }
    root = tmp_path / "runs"
    for path in studies.values():
        assert main(["run", str(path), "--workers", "0", "--results", str(root)]) == 0
    err = capsys.readouterr().err
    assert "not applicable 2" in err  # the two methods on positions only
    pos = _rows(root, "positions")
    na = pos[pos["status"] == "not applicable"]
    assert len(na) == 2 and set(na["reason"]) == {"needs the full state; not observed: x1dot, x2dot, x3dot"}
    assert (pos[pos["status"] != "not applicable"]["status"] == "ok").all()
    for name in ("mpc", "mismatch", "recorded"):
        rows = _rows(root, name)
        assert (rows["status"] == "ok").all() and np.isfinite(rows["test_error"]).all(), name
    mism = _rows(root, "mismatch")
    assert (mism["test_error_truth"] > 1e-3).all()  # the true weights under the nominal model are off
    rec = _rows(root, "recorded")
    assert np.isfinite(rec["weight_error_max"]).all()  # `iocbench demos` files carry the true weights
    assert rec.groupby("method")["seed"].nunique().eq(2).all()
    out = tmp_path / "report.html"
    assert main(["report", *map(str, studies.values()), "--results", str(root), "--out", str(out)]) == 0
    html = out.read_text()
    for name in studies:
        assert f'id="lb-{name}-leaderboard"' in html, name
    assert 'id="lb-positions-not-applicable"' in html and "needs the full state; not observed: x1dot" in html


def test_recorded_data_without_true_weights_has_no_weight_metrics(tmp_path):
    src = tmp_path / "rec.csv"
    lines = []
    good = load_npz(demos_file(tmp_path, "gen.npz"))
    for d in range(good.D):
        for k in range(good.N + 1):
            u = ["", "", ""] if k == good.N else [repr(float(v)) for v in good.u[d, k]]
            lines.append(",".join([str(d), repr(float(good.t[d, k])), *map(repr, map(float, good.x[d, k])), *u]))
    src.write_text(CSV_HEAD + "\n".join(lines) + "\n")
    assert main(["import", str(src), str(tmp_path / "rec.npz"), "--system", "sys1"]) == 0
    path = study(tmp_path, "notruth", 'data = "rec.npz"\n')
    root = tmp_path / "runs"
    assert main(["run", str(path), "--workers", "0", "--results", str(root)]) == 0
    rows = _rows(root, "notruth")
    assert (rows["status"] == "ok").all() and np.isfinite(rows["test_error"]).all()
    assert rows["weight_error_max"].isna().all()
    assert rows["score_reason"].str.contains("the data file has no true weights").all()


def test_observation_noise_per_channel_sets_the_noise_floor_and_the_observed_error(tmp_path):
    from iocbench.study.cell import run_cell

    cells = load_study(study(tmp_path, "chan", "[observation]\nnoise = {x1 = 0.01, f1 = 0.02}\n")).cells()
    row = run_cell(cells[0])[0]
    assert row["status"] == "ok" and row["noise_floor"] == pytest.approx((0.01**2 + 0.02**2) ** 0.5)
    assert row["test_error_observed"] != row["test_error"] and row["scenario"].startswith('{"observation"')


def test_an_ablation_varies_a_scenario_axis_around_its_first_value(tmp_path):
    body = "[base]\nN = 12\n[observation]\nevery = [1, 2]\n"
    path = study(tmp_path, "abl", body)
    path.write_text(path.read_text().replace("N = 12\n", 'mode = "ablation"\nN = [12, 16]\n', 1))
    cells = [c for c in load_study(path).cells() if c.method == "spioc"]
    assert [(c.N, c.scenario["observation"]["every"]) for c in cells] == [(12, 1), (16, 1), (12, 2)]
