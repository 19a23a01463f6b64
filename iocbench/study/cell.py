"""A cell as a pure function of its parameters (docs/design.md, "Protocol").

``run_cell(cell) -> rows``: generate train/val/test demonstrations (seeds derived from the data
parameters and the role, see :mod:`iocbench.study.keys`), build the Problem, instantiate the method,
``skip`` check, fit, score. One row for the training point (``evaluated_on = "test"``) plus one row per
evaluation point (``"eval"``: the estimate re-scored on NEW demonstrations of D_test demos at that
Ts/N). Every row carries all parameters, the cell metrics and the eval metrics of its point:

    val_error                 paper eq. (9) on the (observed) validation demos: what model selection sees
    test_error                eq. (9) on the NOISE-FREE test demos (the true trajectories from the true
                              endpoints; identical to the observed ones without noise): scored against
                              the truth
    test_error_observed       eq. (9) on the observed (noisy) test demos
    test_error_truth          eq. (9) of the TRUE Theta on the noise-free test demos: the numerical
                              precision of the error itself (forward-solve tolerance, ~1e-14)
    error_floor               the smallest error that means anything: max(10 test_error_truth,
                              sqrt(eps) x RMS of the test trajectories); an estimate is located by
                              least squares of the KKT residual only to ~sqrt(eps) relative
    noise_floor               noise * sqrt(n + m): the RMS distance of an observed demo from the truth,
                              the floor of test_error_observed
    score_reason              why an error is NaN (failed forward solves, e.g. "not convex"), else ""
    weight_error_max/_rms     |Theta_hat - Theta| at the test demos' stage times, relative to max |Theta|
    weight_error_varying/_const   the max over the time-varying weight / over the constant ones
    eval_error, eval_weight_error_max/_rms   the same on that row's (noise-free) evaluation demos
    ident_*                   identifiability at the estimate (:mod:`iocbench.core.identifiability`): rank,
                              p, condition number, smallest relative singular value and the
                              undetermined (``null``) / weakly determined (``weak``) coefficients and
                              weights, of the constant-weight regressor (``ident_const_*``) and of the
                              method's model linearised at the estimate (``ident_model_*``); the
                              model's coefficients undetermined by construction (``ident_model_unseen``,
                              names, and ``_unseen_count``: state weights at step 0 of a per-step model)
    sel_param, sel_value, sel_grid, sel_at_edge   a validation-selected hyperparameter (TTD-IOC's beta,
                              the sliding window's window), its grid, and "low"/"high" when the selected
                              value is the grid's first/last ("" inside, None without a selection)
    unc_kind, unc_noise_std, unc_std   the estimate's ``uncertainty`` field (:mod:`iocbench.core.uncertainty`):
                              its kind, residual std and standard errors (JSON list; null = infinite)
    unc_coverage, unc_n       the fraction of the unc_n (training instant, free weight) pairs with a FINITE
                              standard error whose true Theta lies in Theta_hat +- 1.96 std (the pointwise
                              band for a time-varying model); NaN without any finite one
    unc_no_interval           the number of those pairs without an interval (std missing or infinite),
                              never counted as covering. unc_undetermined, unc_poorly: names
    fit_wall_s [s], iterations, objective, method_status (from method.diagnostics_)
    estimate                  the estimate dict as JSON (diagnostics' wall_s removed: it is fit_wall_s;
                              provenance removed: the row's prov_* columns carry it)

Noise (if any) is applied to the observed demonstrations (training, validation, test); the test
errors and weight errors compare with the truth. ``execute_cell`` never raises: exceptions become
``failed`` rows. A cell with a scenario draws its data through :mod:`iocbench.scenario.celldata`; a
method that cannot run on what is observed gives ``not applicable`` rows with the reason.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
import re
import time
import traceback as _tb

import numpy as np

from iocbench import plugins
from iocbench.core.identifiability import diagnose, weights_of
from iocbench.core.metrics import validation_report, weight_error
from iocbench.core.plaintext import failure
from iocbench.core.problem import Problem
from iocbench.estimate import check_finite, to_dict
from iocbench.metric import ScoringCell, ScoringDemos
from iocbench.provenance import provenance
from iocbench.scenario import capabilities, celldata
from iocbench.scoring import columns
from iocbench.study.cellspec import Cell, data_parameters
from iocbench.study.democache import demo_pair, truth_error
from iocbench.study.keys import derive_seed
from iocbench.study.scoring import evaluate_metrics, metric_columns

#: numeric score columns (NaN until scored), text columns (None until scored), timings: as declared in
#: :mod:`iocbench.scoring.columns`
METRICS = columns.of_dtype("float", ("score", "metric", "identifiability", "uncertainty"))
TEXT = ("score_reason", *columns.of_dtype("str", ("identifiability", "selection", "uncertainty")))
TIMING_COLUMNS = columns.TIMING_COLUMNS


def _now() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="milliseconds")


def _scalar(v):
    return v if v is None or isinstance(v, (bool, int, float, str)) else json.dumps(v)


def demo_seed(cell: Cell, role: str, Ts=None, N=None) -> int:
    """Seed of the demos of ``role`` (train/val/test, or "eval" at the evaluation point (Ts [s], N)):
    a hash of the cell's data parameters (:func:`iocbench.study.cellspec.data_parameters`: every one
    that defines its data, none under ``pairing = "common"``), its seed and the role; never the method.
    So no two cells of a study share a draw unless the study asks for common random numbers."""
    point = [] if role != "eval" else [float(Ts), int(N)]
    return derive_seed("demos", data_parameters(cell), cell.seed, role, *point)


def base_rows(cell: Cell) -> list[dict]:
    """Parameter columns of the cell's rows (one per evaluation point), metrics empty."""
    row = {
        "study": cell.study,
        "cell_id": cell.cell_id,
        "key": cell.key,
        "system": cell.system,
        "profile": cell.profile,
        "Ts": cell.Ts,
        "N": cell.N,
        "D_train": cell.D_train,
        "D_val": cell.D_val,
        "D_test": cell.D_test,
        "noise": cell.noise,
        "scenario": celldata.scenario_column(dict(cell.scenario)),
        "seed": cell.seed,
        "method": cell.method,
        "method_label": cell.method_label,
        "method_color": cell.method_color,
        "method_marker": cell.method_marker,
        "method_spec": cell.method_spec,
        "method_params": json.dumps(cell.method_params, sort_keys=True),
        **{f"param_{k}": _scalar(v) for k, v in sorted(cell.method_params.items())},
        **{f"hash_{k}": v for k, v in cell.code.items()},
        "seed_train": demo_seed(cell, "train"),
        "seed_val": demo_seed(cell, "val"),
        "seed_test": demo_seed(cell, "test"),
        "status": None,
        "reason": "",
        "traceback": "",
        **{m: math.nan for m in METRICS},
        **{c: None for c in TEXT},
        **{c.name: c.missing for c in _metric_columns(cell)},
        "metric_reason": None,
        "method_status": None,
        "fit_converged": None,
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
    for i, (Ts, N) in enumerate(cell.evaluate, start=1):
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


def _metric_columns(cell: Cell) -> tuple:
    """The cell's metric columns; () when a study's metric plugin cannot be loaded (the cell's own
    failure says why)."""
    try:
        return metric_columns(cell)
    except Exception:  # noqa: BLE001 - a metric plugin may raise anything on import
        return ()


#: a ``method_status`` that means the fit did not converge (case-insensitive search)
NOT_CONVERGED = re.compile(
    r"max|abnormal|poor-fit|fail|stopped|infeasible|error|exceeded|restoration|not converged|diverg|nan", re.I
)


def fit_converged(status) -> bool:
    """False when the method's status says its fit did not converge (:data:`NOT_CONVERGED`: max-iter,
    ABNORMAL, poor-fit, failed solves...); True for none, "ok" and any other status."""
    return status is None or not NOT_CONVERGED.search(str(status))


def failure_rows(
    cell: Cell, status: str, reason: str, traceback: str = "", started_at=None, wall=math.nan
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


def _scores(system, profile, demos, theta_fn, rep=None) -> tuple[float, dict, str]:
    """(e_v, weight errors, reason e_v is NaN or "") of ``theta_fn`` on ``demos`` (``rep``: their
    :func:`validation_report`, when already computed)."""
    t = np.unique(demos.t[:, :-1].ravel())
    rep = validation_report(system, demos, theta_fn) if rep is None else rep
    true = system.true_theta(profile, t)
    w = weight_error(theta_fn(t), true)
    hat = np.asarray(theta_fn(t), float)
    scale = np.max(np.abs(true))
    j = list(system.weight_names).index(system.varying) if system.varying in system.weight_names else None
    diff = np.abs(hat - true) / scale
    w["varying"] = float(diff[:, j].max()) if j is not None else math.nan
    others = [k for k in range(system.q) if k != j]
    w["const"] = float(diff[:, others].max()) if others else math.nan
    return rep["error"], w, rep["reason"]


def error_floor(truth_error: float, demos) -> float:
    """max(10 x the true weights' error, sqrt(eps) x RMS of the trajectories) (module docstring)."""
    rms = float(np.sqrt(np.mean(np.sum(demos.x[:, :-1] ** 2, axis=2) + np.sum(demos.u**2, axis=2))))
    return max(10 * truth_error, float(np.sqrt(np.finfo(float).eps)) * rms)


def identifiability_columns(problem, cls, estimate: dict) -> dict:
    """The ident_* row columns (see module docstring)."""
    diag = diagnose(
        problem.kkt,
        problem.system.weight_names,
        problem.norm_index,
        problem.normalization.value,
        cls,
        estimate["model"],
        problem.system,
    )
    out = {}
    for kind in ("const", "model"):
        d = diag[kind]
        if d is None:
            continue
        out.update(
            {
                f"ident_{kind}_rank": d["rank"],
                f"ident_{kind}_p": d["p"],
                f"ident_{kind}_cond": d["cond"],
                f"ident_{kind}_smin": d["smin_rel"],
                f"ident_{kind}_null": _names(d["null"]),
                f"ident_{kind}_weak": _names(d["weak"]),
            }
        )
        if kind == "model":
            out["ident_model_unseen"] = _names(d.get("unseen", []))
            out["ident_model_unseen_count"] = len(d.get("unseen", []))
            out["ident_model_null_weights"] = ", ".join(weights_of(d["null"]))
            out["ident_model_weak_weights"] = ", ".join(weights_of(d["weak"]))
    return out


def _names(names: list[str], limit: int = 400) -> str:
    text = ", ".join(names)
    return text if len(text) <= limit else text[:limit] + f"... ({len(names)} in all)"


def selection_columns(cls, estimate: dict) -> dict:
    """sel_* columns: the validation-selected hyperparameter of the estimate (``cls.selection``), if any."""
    sel = cls.selection(estimate.get("model") or {})
    if not sel:
        return {}
    grid, value, param = list(sel["grid"]), sel["value"], str(sel["param"])
    edge = "low" if value == min(grid) else "high" if value == max(grid) else ""
    return {"sel_param": param, "sel_value": str(value), "sel_grid": json.dumps(grid), "sel_at_edge": edge}


def uncertainty_columns(system, profile, estimate: dict) -> dict:
    """unc_* columns (module docstring) from ``estimate["uncertainty"]``, whatever the method."""
    from iocbench.core.uncertainty import Z95

    unc = estimate.get("uncertainty")
    if not unc:
        return {}
    out = {
        "unc_kind": str(unc.get("kind")),
        "unc_noise_std": _num(unc.get("noise_std")),
        "unc_std": json.dumps(unc.get("std")),
        "unc_undetermined": ", ".join(unc.get("undetermined") or []),
        "unc_poorly": ", ".join(unc.get("poorly_determined") or []),
    }
    t, hat = np.asarray(estimate["t"], float), np.asarray(estimate["theta"], float)
    q = hat.shape[1]
    free = [j for j, w in enumerate(estimate["weight_names"]) if w != estimate["normalization"]["weight"]]
    if unc.get("band"):
        std = np.array([[np.inf if v is None else v for v in row] for row in unc["band"]["std"]], float)
    elif unc.get("std") is not None and len(unc["std"]) == q:
        std = np.tile([np.inf if v is None else v for v in unc["std"]], (t.size, 1)).astype(float)
    else:  # no standard errors at all: every pair is without an interval
        std = np.full(hat.shape, np.inf)
    return {**out, **coverage(hat[:, free], system.true_theta(profile, t)[:, free], std[:, free], Z95)}


def coverage(hat: np.ndarray, true: np.ndarray, std: np.ndarray, z: float) -> dict:
    """unc_coverage, unc_n, unc_no_interval of (instant, weight) arrays of one shape: the fraction of the
    ``unc_n`` pairs with a FINITE standard error whose truth lies in hat +- z std, and the number of pairs
    without an interval (std missing, infinite or NaN), which never count as covering. Coverage is NaN
    when no pair has an interval."""
    finite = np.isfinite(std)
    inside = (np.abs(hat - true) <= z * std) & finite
    n = int(finite.sum())
    return {
        "unc_coverage": float(inside.sum() / n) if n else math.nan,
        "unc_n": float(n),
        "unc_no_interval": float(finite.size - n),
    }


def run_cell(cell: Cell) -> list[dict]:
    """Run one cell (may raise). Returns its rows (see module docstring)."""
    started, t0 = _now(), time.perf_counter()
    rows = base_rows(cell)
    system = plugins.get_system(cell.system_ref)
    profile = plugins.get_profile(cell.profile_ref)
    Ts, N, noise = cell.Ts, cell.N, cell.noise
    refs = (cell.system_ref, cell.profile_ref)
    scn = None  # the scenario stages (iocbench.scenario.celldata) draw the data of a scenario cell
    if cell.scenario:
        seeds = {role: rows[0][f"seed_{role}"] for role in ("train", "val", "test")}
        scn = celldata.draw(cell, system, profile, seeds, lambda *a: demo_pair(*refs, *a))
    pairs = scn.pairs if scn else {
        role: demo_pair(*refs, Ts, N, getattr(cell, f"D_{role}"), rows[0][f"seed_{role}"], noise)
        for role in ("train", "val", "test")
    }  # fmt: skip
    demos = {role: pair[1] for role, pair in pairs.items()}
    clean_test = pairs["test"][0]
    why_na = capabilities.not_applicable(plugins.method_class(cell.method_ref), demos["train"]) if scn else ""
    if why_na:
        for r in rows:
            r.update(status=capabilities.NOT_APPLICABLE, reason=why_na, started_at=started, finished_at=_now())
            r.update(cell_wall_s=time.perf_counter() - t0)
        return rows
    problem = Problem.build(system, demos["train"], demos["val"])
    method = plugins.method_class(cell.method_ref)(**cell.method_params)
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
        val_err, _, val_reason = _scores(system, profile, demos["val"], method.theta)
        test_rep = validation_report(system, clean_test, method.theta)
        test_err, test_w, test_reason = _scores(system, profile, clean_test, method.theta, test_rep)
        partial = not capabilities.fully_observed(demos["test"])  # scored on its observed channels only
        observed = (
            test_err
            if noise == 0 and not (scn and scn.noise_std) and not partial
            else _scores(system, profile, demos["test"], method.theta)[0]
        )
        truth = scn.truth_error if scn else truth_error(*refs, Ts, N, cell.D_test, rows[0]["seed_test"])
        reasons = [f"{what}: {why}" for what, why in (("validation", val_reason), ("test", test_reason)) if why]
        common = {
            "status": "ok",
            "val_error": val_err,
            "test_error": test_err,
            "test_error_observed": observed,
            "test_error_truth": truth,
            "error_floor": error_floor(truth, clean_test),
            "noise_floor": noise * math.sqrt(capabilities.observed_channels(demos["test"])),
            "score_reason": "; ".join(reasons),
            "weight_error_max": test_w["max"],
            "weight_error_rms": test_w["rms"],
            "weight_error_varying": test_w["varying"],
            "weight_error_const": test_w["const"],
            # the KKT regressor of partly observed data has NaN rows: no identifiability diagnosis
            **(
                identifiability_columns(problem, type(method), estimate)
                if capabilities.fully_observed(demos["train"])
                else {}
            ),
            **selection_columns(type(method), estimate),
            **uncertainty_columns(system, profile, estimate),
            "iterations": _num(diag.get("iterations")),
            "objective": _num(diag.get("objective")),
            "method_status": None if diag.get("status") is None else str(diag.get("status")),
            "fit_converged": fit_converged(diag.get("status")),
            **evaluate_metrics(
                cell,
                ScoringCell(cell, system, profile, _scoring_options(cell), demo_seed(cell, "transfer")),
                method,
                ScoringDemos(demos["train"], demos["val"], demos["test"], clean_test, test_rep),
            ),
            "estimate": json.dumps(estimate, sort_keys=True),
            "fit_wall_s": fit_wall,
        }
        if scn:  # a recorded file's weight truth (or none), floors
            common.update(scn.columns(method.theta, error_floor(0.0, clean_test)))
        for r in rows:
            r.update(common)
            if r["evaluated_on"] == "test":
                e_err, e_w, e_why = test_err, test_w, test_reason
            else:  # scored on the noise-free demos at that point, like the test error
                ev = demo_pair(*refs, r["eval_Ts"], r["eval_N"], cell.D_test, r["seed_eval"], 0.0)[0]
                e_err, e_w, e_why = _scores(system, profile, ev, method.theta)
            r.update(eval_error=e_err, eval_weight_error_max=e_w["max"], eval_weight_error_rms=e_w["rms"])
            if e_why and r["evaluated_on"] == "eval":
                r["score_reason"] = "; ".join(filter(None, [r["score_reason"], f"eval: {e_why}"]))
    wall, finished = time.perf_counter() - t0, _now()
    extra = _metric_columns(cell)
    for r in rows:
        r.update(started_at=started, finished_at=finished, cell_wall_s=wall)
        columns.check_row(r, extra)  # every column declared, of its dtype
    return rows


def _scoring_options(cell: Cell) -> dict:
    """The cell's study ``[scoring]`` table ({} without one)."""
    return dict(getattr(cell, "scoring", None) or {})


def _num(v) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def execute_cell(cell: Cell) -> list[dict]:
    """``run_cell`` with exceptions recorded as ``failed`` rows (reason + traceback)."""
    started, t0 = _now(), time.perf_counter()
    try:
        return run_cell(cell)
    except Exception as exc:  # noqa: BLE001 - a method may raise anything; record it
        return failure_rows(cell, "failed", failure(exc), _tb.format_exc(), started, time.perf_counter() - t0)
    except SystemExit as exc:  # a plugin ending the interpreter: a failed cell, not a finished (or dead) runner
        why = f"the cell's code called sys.exit({exc.code!r})"
        return failure_rows(cell, "failed", why, _tb.format_exc(), started, time.perf_counter() - t0)
