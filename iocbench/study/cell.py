"""A cell as a pure function of its parameters (docs/design.md, "Protocol").

``run_cell(cell) -> rows``: generate train/val/test demonstrations (seeds derived from the data
parameters and the role, see :mod:`iocbench.study.keys`), build the Problem, instantiate the method,
``skip`` check, fit, score. One row for the training point (``evaluated_on = "test"``) plus one row per
evaluation point (``"eval"``: the estimate re-scored on NEW demonstrations of D_test demos at that
Ts/N). Every row carries all parameters, the cell metrics and the eval metrics of its point:

    val_error, test_error     paper eq. (9) on the validation / test demos (state & input units)
    weight_error_max/_rms     |Theta_hat - Theta| at the test demos' stage times, relative to max |Theta|
    eval_error, eval_weight_error_max/_rms   the same on that row's evaluation demos
    fit_wall_s [s], iterations, objective, method_status (from method.diagnostics_)
    estimate                  the estimate dict as JSON (diagnostics' wall_s removed: it is fit_wall_s;
                              provenance removed: the row's prov_* columns carry it)

Noise (if any) is applied to all demonstrations (they are what one observes); weight errors compare
with the true Theta(t). ``execute_cell`` never raises: exceptions become ``failed`` rows.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
import time
import traceback as _tb

import numpy as np

from iocbench import plugins
from iocbench.estimate import check_finite, to_dict
from iocbench.generate import generate_demos
from iocbench.metrics import validation_error, weight_error
from iocbench.problem import Problem
from iocbench.study.keys import derive_seed
from iocbench.study.provenance import provenance

METRICS = (
    "val_error",
    "test_error",
    "weight_error_max",
    "weight_error_rms",
    "eval_error",
    "eval_weight_error_max",
    "eval_weight_error_rms",
    "iterations",
    "objective",
)
TIMING_COLUMNS = ("fit_wall_s", "cell_wall_s", "started_at", "finished_at")
STATUSES = ("ok", "failed", "skipped", "timeout")


def _now() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="milliseconds")


def _scalar(v):
    return v if v is None or isinstance(v, (bool, int, float, str)) else json.dumps(v)


def demo_seed(cell: dict, role: str, Ts=None, N=None) -> int:
    """Seed of the demos of ``role`` (train/val/test/eval): data parameters only, never the method."""
    return derive_seed(
        "demos",
        cell["system"],
        cell["profile"],
        float(cell["Ts"] if Ts is None else Ts),
        int(cell["N"] if N is None else N),
        int(cell["seed"]),
        role,
    )


def base_rows(cell: dict) -> list[dict]:
    """Parameter columns of the cell's rows (one per evaluation point), metrics empty."""
    row = {
        "study": cell["study"],
        "cell_id": cell["cell_id"],
        "key": cell["key"],
        "system": cell["system"],
        "profile": cell["profile"],
        "Ts": float(cell["Ts"]),
        "N": int(cell["N"]),
        "D_train": int(cell["D_train"]),
        "D_val": int(cell["D_val"]),
        "D_test": int(cell["D_test"]),
        "noise": float(cell["noise"]),
        "seed": int(cell["seed"]),
        "method": cell["method"],
        "method_label": cell["method_label"],
        "method_color": cell.get("method_color"),
        "method_marker": cell.get("method_marker"),
        "method_spec": cell["method_spec"],
        "method_params": json.dumps(cell["method_params"], sort_keys=True),
        **{f"param_{k}": _scalar(v) for k, v in sorted(cell["method_params"].items())},
        **{f"hash_{k}": v for k, v in cell["code"].items()},
        "seed_train": demo_seed(cell, "train"),
        "seed_val": demo_seed(cell, "val"),
        "seed_test": demo_seed(cell, "test"),
        "status": None,
        "reason": "",
        "traceback": "",
        **{m: math.nan for m in METRICS},
        "method_status": None,
        "estimate": None,
        "fit_wall_s": math.nan,
        "cell_wall_s": math.nan,
        "started_at": None,
        "finished_at": None,
        **provenance(),
        "prov_pid": os.getpid(),
    }
    rows = [
        {
            **row,
            "row": 0,
            "evaluated_on": "test",
            "eval_Ts": row["Ts"],
            "eval_N": row["N"],
            "seed_eval": row["seed_test"],
        }
    ]
    for i, (Ts, N) in enumerate(cell["evaluate"], start=1):
        rows.append(
            {
                **row,
                "row": i,
                "evaluated_on": "eval",
                "eval_Ts": float(Ts),
                "eval_N": int(N),
                "seed_eval": demo_seed(cell, "eval", Ts, N),
            }
        )
    return rows


def failure_rows(
    cell: dict, status: str, reason: str, traceback: str = "", started_at=None, wall=math.nan
) -> list[dict]:
    rows = base_rows(cell)
    for r in rows:
        r.update(
            status=status,
            reason=reason,
            traceback=traceback,
            started_at=started_at,
            finished_at=_now(),
            cell_wall_s=wall,
        )
    return rows


def _scores(system, profile, demos, theta_fn) -> tuple[float, dict]:
    t = np.unique(demos.t[:, :-1].ravel())
    return (validation_error(system, demos, theta_fn), weight_error(theta_fn(t), system.true_theta(profile, t)))


def run_cell(cell: dict) -> list[dict]:
    """Run one cell (may raise). Returns its rows (see module docstring)."""
    started, t0 = _now(), time.perf_counter()
    rows = base_rows(cell)
    system = plugins.get_system(cell["_system"])
    profile = plugins.get_profile(cell["_profile"])
    Ts, N, noise = float(cell["Ts"]), int(cell["N"]), float(cell["noise"])
    demos = {
        role: generate_demos(system, profile, Ts, N, int(cell[f"D_{role}"]), rows[0][f"seed_{role}"], noise)
        for role in ("train", "val", "test")
    }
    problem = Problem.build(system, demos["train"], demos["val"])
    method = plugins.method_class(cell["_method"])(**cell["method_params"])
    skip, reason = method.skip(problem)
    if skip:
        for r in rows:
            r.update(status="skipped", reason=str(reason))
    else:
        f0 = time.perf_counter()
        method.fit(problem)
        fit_wall = time.perf_counter() - f0
        diag = dict(getattr(method, "diagnostics_", {}) or {})
        check_finite(method)
        estimate = to_dict(method)
        estimate["diagnostics"].pop("wall_s", None)
        estimate.pop("provenance", None)  # the row's prov_* columns carry it
        val_err, _ = _scores(system, profile, demos["val"], method.theta)
        test_err, test_w = _scores(system, profile, demos["test"], method.theta)
        common = {
            "status": "ok",
            "val_error": val_err,
            "test_error": test_err,
            "weight_error_max": test_w["max"],
            "weight_error_rms": test_w["rms"],
            "iterations": _num(diag.get("iterations")),
            "objective": _num(diag.get("objective")),
            "method_status": None if diag.get("status") is None else str(diag.get("status")),
            "estimate": json.dumps(estimate, sort_keys=True),
            "fit_wall_s": fit_wall,
        }
        for r in rows:
            r.update(common)
            if r["evaluated_on"] == "test":
                e_err, e_w = test_err, test_w
            else:
                ev = generate_demos(
                    system, profile, r["eval_Ts"], r["eval_N"], int(cell["D_test"]), r["seed_eval"], noise
                )
                e_err, e_w = _scores(system, profile, ev, method.theta)
            r.update(eval_error=e_err, eval_weight_error_max=e_w["max"], eval_weight_error_rms=e_w["rms"])
    wall, finished = time.perf_counter() - t0, _now()
    for r in rows:
        r.update(started_at=started, finished_at=finished, cell_wall_s=wall)
    return rows


def _num(v) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def execute_cell(cell: dict) -> list[dict]:
    """``run_cell`` with exceptions recorded as ``failed`` rows (reason + traceback)."""
    started, t0 = _now(), time.perf_counter()
    try:
        return run_cell(cell)
    except Exception as exc:  # noqa: BLE001 - a method may raise anything; record it
        return failure_rows(
            cell, "failed", f"{type(exc).__name__}: {exc}", _tb.format_exc(), started, time.perf_counter() - t0
        )
