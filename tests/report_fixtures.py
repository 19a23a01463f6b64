"""Fabricated result rows (the study runner's schema) for report tests: no solver runs."""

from __future__ import annotations

import json
from functools import cache

import numpy as np
import pandas as pd

from iocbench import plugins
from iocbench.core.trig import omega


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


CELL_KEYS = ("system", "profile", "method", "E", "seed", "D_train", "noise", "param_beta_scale", "param_omega_i")
SEEDS = (0, 1, 2, 3, 4)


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
        "error_floor": 1e-8,
        "test_error_truth": 1e-15,
        "noise": 0.0,
        "ident_const_rank": 8,
        "ident_const_p": 8,
        "ident_const_cond": 5.0,
        "ident_const_null": "",
        "ident_model_rank": np.nan,
        "ident_model_p": np.nan,
        "ident_model_null_weights": None,
        "sel_param": None,
        "sel_value": None,
        "sel_grid": None,
        "sel_at_edge": None,
        "estimate": None,
        "param_solver": None,
        "prov_git_commit": "abc",
        "prov_python": "3.11",
    }
    base.update(kw)
    base.setdefault("cell_id", "-".join(str(base.get(k)) for k in CELL_KEYS))
    base.setdefault("test_error_observed", base["test_error"])
    base.setdefault("noise_floor", base["noise"] * 3.0)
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
    const = next(k for k, w in enumerate(sysobj.weight_names) if w != sysobj.varying and k > 0)
    A[1, const] = extra  # a constant weight's frequency pair: unused by the truth
    W = [2.0, 3.0, 4.0, 5.0][:E]
    return A, W


LITERAL = {
    "paper sys1": {
        "param_beta_scale": "absolute",
        "param_omega_i": 0.5,
        "param_omega_f": 2.5,
        "param_omega_s": 2.0,
        "param_beta_i": 0.04,
        "param_beta_f": 0.06,
        "param_beta_s": 0.01,
    },
    "paper sys2": {
        "param_beta_scale": "absolute",
        "param_omega_i": 0.11,
        "param_omega_f": 0.11,
        "param_omega_s": 0.0,
        "param_beta_i": 0.058,
        "param_beta_f": 0.061,
        "param_beta_s": 0.003,
    },
    "paper sys1, relative beta": {
        "param_beta_scale": "relative",
        "param_omega_i": 0.5,
        "param_omega_f": 2.5,
        "param_omega_s": 2.0,
        "param_beta_i": 0.04,
        "param_beta_f": 0.06,
        "param_beta_s": 0.01,
    },
    "paper sys2, relative beta": {
        "param_beta_scale": "relative",
        "param_omega_i": 0.11,
        "param_omega_f": 0.11,
        "param_omega_s": 0.0,
        "param_beta_i": 0.058,
        "param_beta_f": 0.061,
        "param_beta_s": 0.003,
    },
    "suite default": {
        "param_beta_scale": "relative",
        "param_omega_i": 0.5,
        "param_omega_f": 2.5,
        "param_omega_s": 1.0,
        "param_beta_i": 0.0,
        "param_beta_f": 0.02,
        "param_beta_s": 0.01,
    },
}


def _ttd(system, E=2, extra=0.0, **kw):
    A, W = _ttd_A(system, E, extra)
    sysobj = plugins.get_system(system)
    p = (2 * E + 1) * (sysobj.q - 1) + E
    return _row(
        system=system,
        method="ttd-ioc",
        E=E,
        _A=A,
        _W=W,
        ident_model_rank=p,
        ident_model_p=p,
        ident_model_null_weights="",
        **kw,
    )


def _with_selection(estimate: str, inside: bool) -> str:
    """TTD-IOC's beta line search / the sliding window's process-noise table, the choice inside the
    grid (``inside``) or on its upper edge with the error still falling there."""
    est = json.loads(estimate)
    errors = [3.0, 1.0, 2.0] if inside else [3.0, 2.0, 1.0]
    pick = 1 if inside else 2
    if est["method"] == "ttd-ioc":
        est["model"]["per_beta"] = [{"beta": 0.01 * k, "val_error": e} for k, e in enumerate(errors)]
        est["model"]["beta"] = 0.01 * pick
    elif est["method"] == "sliding-window-kf":
        qs = [1e-4, 1e-2, 1.0]
        est["model"] = {"window": 20, "q_process": qs[pick], "stride": 1, "smoother": True}
        est["model"]["selection"] = [
            {"window": 20, "stride": 1, "smoother": True, "q_process": q, "val_error": e} for q, e in zip(qs, errors)
        ]
    return json.dumps(est)


def fabricated_frames(ttd_wins: bool = True, seeds=SEEDS) -> dict:
    """:func:`_fabricated_frames`, built once per process for each (ttd_wins, seeds): a fresh copy of
    every frame on each call, so a test may change what it gets."""
    return {role: df.copy() for role, df in _fabricated_frames(bool(ttd_wins), tuple(seeds)).items()}


@cache
def _fabricated_frames(ttd_wins: bool, seeds: tuple) -> dict:
    """Result frames for every report role, 5 seeds per cell; ``ttd_wins=False`` makes every claim
    fail: TTD-IOC loses every comparison, E = 3, 4 degrade, unused coefficients are large, the sliding
    window improves with nonlinearity, a method's weights are undetermined in every cell, beta hits
    its grid's upper edge, every selection sits at its grid's edge and the lasso is never used."""
    good, bad = 1e-6, 1e-2
    ttd_err, sp_err = (good, bad) if ttd_wins else (bad, good)
    jit = lambda seed: 1 + 0.1 * seed  # noqa: E731 - seed-to-seed spread
    compare, E_rows, transfer, sliding, literal = [], [], [], [], []
    for system in ("sys1", "sys2"):
        q1 = plugins.get_system(system).q - 1
        for profile in ("theta_m1", "theta_m2", "theta_m3"):
            for seed in seeds:
                e_t, e_s = ttd_err * jit(seed), sp_err * jit(seed)
                compare.append(
                    _ttd(
                        system,
                        profile=profile,
                        seed=seed,
                        val_error=e_t,
                        test_error=e_t,
                        ident_const_rank=q1,
                        ident_const_p=q1,
                    )
                )
                compare.append(
                    _row(
                        system=system,
                        profile=profile,
                        method="spioc",
                        seed=seed,
                        val_error=e_s,
                        test_error=e_s,
                        ident_const_p=q1,
                        ident_const_rank=q1,
                    )
                )
    for seed in seeds:
        for E in (1, 2, 3, 4):
            err = {1: 1e-3, 2: 1e-7, 3: 1e-7, 4: 1e-7}[E] if ttd_wins else {1: 1e-1, 2: 1e-7, 3: 1e-3, 4: 1e-3}[E]
            err *= jit(seed)
            E_rows.append(
                _ttd("sys1", E, 1e-5 if ttd_wins else 1.0, profile="theta_m1", seed=seed, val_error=err, test_error=err)
            )
        E_rows.append(
            _row(
                system="sys1",
                profile="theta_m1",
                method="spioc",
                seed=seed,
                val_error=1e-2 * jit(seed),
                test_error=1e-2 * jit(seed),
            )
        )
    for profile in ("theta_m1", "theta_m2", "theta_m3"):
        for method, err in (("ttd-ioc", ttd_err), ("spioc", sp_err)):
            for seed in seeds:
                e = err * jit(seed)
                extra = {"_A": _ttd_A("sys1", 2)[0], "_W": _ttd_A("sys1", 2)[1], "E": 2} if method == "ttd-ioc" else {}
                common = dict(system="sys1", profile=profile, method=method, seed=seed, test_error=e, val_error=e)
                transfer.append(_row(**common, **extra))
                for k, (ts, n) in enumerate([(0.05, 60), (0.2, 60), (0.1, 30), (0.1, 120)], start=1):
                    transfer.append(
                        _row(
                            **common, row=k, evaluated_on="eval", eval_Ts=ts, eval_N=n, eval_error=e * (1 + k), **extra
                        )
                    )
    for k in range(5):
        for seed in seeds:
            err = (1e-4 * 10**k if ttd_wins else 1e-2 / 10**k) * jit(seed)
            sliding.append(
                _row(
                    system="spring1",
                    profile=f"nonlin{k}",
                    method="sliding-window-kf",
                    seed=seed,
                    val_error=err,
                    test_error=err,
                    sel_param="window",
                    sel_value=str(10 + 10 * k),
                )
            )
            sp = 1e-3 * 2**k * jit(seed)
            sliding.append(
                _row(system="spring1", profile=f"nonlin{k}", method="spioc", seed=seed, val_error=sp, test_error=sp)
            )
    for system in ("sys1", "sys2"):
        for profile in ("theta_m1", "theta_m2", "theta_m3"):
            for noise in (0.0, 0.01):
                for seed in seeds:
                    for params in LITERAL.values():
                        e = (ttd_err if ttd_wins else sp_err) * jit(seed) + noise
                        beta = ("0.05" if noise else "0.04") if ttd_wins else "0.0"
                        literal.append(
                            _ttd(
                                system,
                                2,
                                1e-5 if ttd_wins else 1.0,
                                profile=profile,
                                seed=seed,
                                noise=noise,
                                val_error=e,
                                test_error=e,
                                sel_param="beta",
                                sel_value=beta,
                                sel_at_edge="",
                                **params,
                            )
                        )
                    e = sp_err * jit(seed) + noise
                    literal.append(
                        _row(
                            system=system,
                            profile=profile,
                            method="spioc",
                            seed=seed,
                            noise=noise,
                            val_error=e,
                            test_error=e,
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
            **(
                {
                    "_A": A,
                    "_W": W,
                    "E": 2,
                    "sel_param": "beta",
                    "sel_value": "0.15",
                    "sel_grid": "[0.0, 0.15, 0.3, 0.45]",
                    "sel_at_edge": "" if ttd_wins else "high",
                }
                if method == "ttd-ioc"
                else {}
            ),
        )
        for method in ("ttd-ioc", "spioc")
        for D in (5, 20)
        for sigma in (0.0, 1e-3, 1e-2)
    ]
    frames = {
        "compare": pd.DataFrame(compare),
        "E": pd.DataFrame(E_rows),
        "transfer": pd.DataFrame(transfer),
        "sliding": pd.DataFrame(sliding),
        "noise": pd.DataFrame(noise),
        "literal": pd.DataFrame(literal),
    }
    for df in frames.values():  # a selection record: inside its grid when TTD wins, at the edge otherwise
        df["estimate"] = [_with_selection(e, ttd_wins) for e in df["estimate"]]
    if not ttd_wins:  # spIOC's weights undetermined in every cell
        for df in frames.values():
            sp = df["method"] == "spioc"
            df.loc[sp, "ident_const_rank"] = df.loc[sp, "ident_const_p"] - 1
            df.loc[sp, "ident_const_null"] = "x2"
    return frames
