"""CLI: iocbench studies / run (dry run, serial) / results (--csv, --compact); user errors exit 2."""

import pandas as pd
import pytest

from iocbench.cli import main


def test_studies_lists_shipped_with_sizes(capsys):
    assert main(["studies"]) == 0
    line = next(l for l in capsys.readouterr().out.splitlines() if l.startswith("tiny "))
    assert "8 cells" in line


def test_dry_run_then_run_then_results(tmp_path, capsys):
    root = str(tmp_path / "runs")
    assert main(["run", "tiny", "--dry-run", "--results", root]) == 0
    out = capsys.readouterr().out
    assert "tiny: 8 cells (grid), 8 would run, 0 already stored" in out
    assert main(["run", "tiny", "--workers", "0", "--results", root]) == 0  # shipped tiny: spioc, per-step
    assert "ok 8" in capsys.readouterr().err
    assert main(["run", "tiny", "--dry-run", "--results", root]) == 0
    assert "0 would run, 8 already stored" in capsys.readouterr().out
    csv = tmp_path / "tiny.csv"
    assert main(["results", "tiny", "--results", root, "--csv", str(csv), "--compact"]) == 0
    out = capsys.readouterr().out
    assert "tiny: 8 of 8 cells stored, 20 rows" in out and "cells by status: ok 8" in out
    assert "cells by method and status:" in out and "why cells did not give a result" not in out
    df = pd.read_csv(csv)
    assert len(df) == 20 and set(df["method_label"]) == {"spIOC", "per-step KKT"}
    assert {"val_error", "test_error", "eval_error", "weight_error_max", "prov_git_commit"} <= set(df.columns)
    assert list((tmp_path / "runs" / "tiny").iterdir()) != []


def test_user_errors_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(
        'name = "bad"\nsystems = ["spring1"]\nprofiles = ["constant"]\nTs = -1.0\nN = 10\n'
        'D_train = 1\nD_val = 1\nD_test = 1\nmethods = ["spioc"]\n'
    )
    assert main(["run", str(bad), "--dry-run"]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "'Ts'" in err and "-1.0" in err
    assert main(["run", "tiny", "--cell-timeout", "0", "--results", str(tmp_path)]) == 2
    with pytest.raises(SystemExit):
        main(["run", "tiny", "--workers", "1", "--scheduler", "tcp://127.0.0.1:1"])


def test_failed_cells_give_exit_status_3(tmp_path, capsys):
    """A study whose cells fail still finishes (rows stored) but `iocbench run` exits 3."""
    from iocbench.commands.studies import EXIT_CELLS_FAILED
    from iocbench.plugins import load_object

    text = load_object(str(__import__("pathlib").Path(__file__).parent / "plugins" / "tiny_studies.py") + ":MISBEHAVE")
    raises_only = text.split("[[methods]]")[0] + "[[methods]]" + text.split("[[methods]]")[1]
    study = tmp_path / "raises.toml"
    study.write_text(raises_only.replace('name = "misbehave"', 'name = "raises"', 1))
    assert main(["run", str(study), "--workers", "0", "--results", str(tmp_path / "runs")]) == EXIT_CELLS_FAILED
    assert "1 cell(s) failed or timed out" in (err := capsys.readouterr().err) and "exit status 3" in err
    # the run says which cell failed and why (the reason's first line), and the command that shows the rest
    line = next(ln for ln in err.splitlines() if ln.strip().startswith("failed: cell"))
    assert "spring1" in line and "seed 0" in line and "this method always raises" in line, line
    assert f"iocbench results {study} --failed --results {tmp_path / 'runs'}" in err
    assert main(["results", str(study), "--results", str(tmp_path / "runs")]) == 0
    out = capsys.readouterr().out
    assert "cells by status: failed 1" in out and "why cells did not give a result" in out
    reason = next(ln for ln in out.splitlines() if ln.strip().startswith("1 cell(s): "))
    assert reason.strip() != "1 cell(s): (no reason stored)", reason
    assert main(["results", str(study), "--failed", "--results", str(tmp_path / "runs")]) == 0
    out = capsys.readouterr().out
    assert out.startswith("failed: cell") and "reason:" in out and "traceback:" in out


def test_report_without_results_says_what_to_run(tmp_path, capsys):
    out = tmp_path / "r.html"
    assert main(["report", "--results", str(tmp_path / "none"), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "no stored results" in err and "iocbench reproduce --profile quick" in err and "--reference" in err
    assert out.is_file() and "no data" in out.read_text()
