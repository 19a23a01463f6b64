"""Fabricated result rows (the study runner's schema) for report tests: no solver runs."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd

from iocbench import plugins
from iocbench.trig import omega


def _estimate(system: str, method: str, E: int | None, A=None, W=None):
    sysobj = plugins.get_system(system)
    t = np.arange(60) * 0.1
    model = {}
    theta = np.tile([sysobj.weights[w] for w in sysobj.weight_names], (60, 1))
    if method == "ttd-ioc":
        model = {"frequencies": list(W), "A": A.tolist()}
        theta = omega(np.asarray(W), t) @ A
    return json.dumps(
        {
            "format": "iocbench-estimate/1",
            "method": method,
            "method_class": "",
            "parameters": {},
            "system": sysobj.describe(),
            "weight_names": list(sysobj.weight_names),
            "normalization": {"weight": sysobj.weight_names[0], "value": 7.0},
            "extension": "",
            "t": t.tolist(),
            "theta": theta.tolist(),
            "model": model,
            "diagnostics": {},
        }
    )


def _row(**kw):
    base = {
        "status": "ok",
        "evaluated_on": "test",
        "row": 0,
        "Ts": 0.1,
        "N": 60,
        "E": None,
        "seed": 0,
        "D_train": 10,
        "reason": "",
        "fit_wall_s": 0.5,
        "eval_Ts": 0.1,
        "eval_N": 60,
        "val_error": np.nan,
        "test_error": np.nan,
        "eval_error": np.nan,
        "weight_error_max": 0.01,
        "estimate": None,
        "param_solver": None,
        "prov_git_commit": "abc",
        "prov_python": "3.11",
    }
    base.update(kw)
    if base["estimate"] is None:
        base["estimate"] = _estimate(
            base.get("system", "sys1"), base["method"], base["E"], base.pop("_A", None), base.pop("_W", None)
        )
    base.pop("_A", None), base.pop("_W", None)
    base["param_E"] = base.pop("E")  # a method parameter, as the study runner stores it
    return base


def _ttd_A(system, E, extra=0.0):
    sysobj = plugins.get_system(system)
    A = np.zeros((2 * E + 1, sysobj.q))
    A[0] = [sysobj.weights[w] for w in sysobj.weight_names]
    j = sysobj.weight_names.index(sysobj.varying)
    A[1, j], A[3 if E > 1 else 1, j] = 1.5, 1.5
    for e in range(2, E):
        A[1 + 2 * e, j] = extra
    W = [2.0, 3.0, 4.0, 5.0][:E]
    return A, W


def fabricated_frames(ttd_wins: bool = True) -> dict:
    """Result frames for every report role; ``ttd_wins=False`` makes TTD-IOC lose every comparison."""
    good, bad = 1e-6, 1e-2
    ttd_err, sp_err = (good, bad) if ttd_wins else (bad, good)
    compare, E_rows, transfer, sliding = [], [], [], []
    for system in ("sys1", "sys2"):
        for profile in ("theta_m1", "theta_m2", "theta_m3"):
            for seed in (0, 1):
                A, W = _ttd_A(system, 2)
                compare.append(
                    _row(
                        system=system,
                        profile=profile,
                        method="ttd-ioc",
                        E=2,
                        seed=seed,
                        val_error=ttd_err,
                        test_error=ttd_err,
                        _A=A,
                        _W=W,
                    )
                )
                compare.append(
                    _row(system=system, profile=profile, method="spioc", seed=seed, val_error=sp_err, test_error=sp_err)
                )
    for E in (1, 2, 3, 4):
        A, W = _ttd_A("sys1", E, extra=1e-5 if ttd_wins else 1.0)
        err = {1: 1e-3, 2: 1e-7, 3: 1e-7, 4: 1e-7}[E] if ttd_wins else {1: 1e-1, 2: 1e-7, 3: 1e-3, 4: 1e-3}[E]
        E_rows.append(
            _row(system="sys1", profile="theta_m1", method="ttd-ioc", E=E, val_error=err, test_error=err, _A=A, _W=W)
        )
    E_rows.append(_row(system="sys1", profile="theta_m1", method="spioc", val_error=1e-2, test_error=1e-2))
    for profile in ("theta_m1", "theta_m2", "theta_m3"):
        for method, err in (("ttd-ioc", ttd_err), ("spioc", sp_err)):
            A, W = _ttd_A("sys1", 2)
            extra = {"_A": A, "_W": W, "E": 2} if method == "ttd-ioc" else {}
            transfer.append(_row(system="sys1", profile=profile, method=method, test_error=err, **extra))
            for k, (ts, n) in enumerate([(0.05, 60), (0.2, 60), (0.1, 30), (0.1, 120)], start=1):
                transfer.append(
                    _row(
                        system="sys1",
                        profile=profile,
                        method=method,
                        row=k,
                        evaluated_on="eval",
                        eval_Ts=ts,
                        eval_N=n,
                        test_error=err,
                        eval_error=err * (1 + k),
                        **extra,
                    )
                )
    for k in range(5):
        for seed in (0, 1):
            err = 1e-4 * 10**k if ttd_wins else 1e-2 / 10**k
            sliding.append(
                _row(
                    system="spring1",
                    profile=f"nonlin{k}",
                    method="sliding-window-kf",
                    seed=seed,
                    val_error=err * (1 + 0.1 * seed),
                    test_error=err,
                )
            )
    A, W = _ttd_A("sys1", 2)
    noise = [
        _row(
            system="sys1",
            profile="theta_m1",
            method=method,
            D_train=D,
            noise=sigma,
            test_error=max(sigma, 1e-12) * (1 if method == "ttd-ioc" else 10),
            val_error=sigma,
            **({"_A": A, "_W": W, "E": 2} if method == "ttd-ioc" else {}),
        )
        for method in ("ttd-ioc", "spioc")
        for D in (5, 20)
        for sigma in (0.0, 1e-3, 1e-2)
    ]
    return {
        "compare": pd.DataFrame(compare),
        "E": pd.DataFrame(E_rows),
        "transfer": pd.DataFrame(transfer),
        "sliding": pd.DataFrame(sliding),
        "noise": pd.DataFrame(noise),
    }
