"""How often a validation-selected hyperparameter sits at the edge of its grid (the suite's own check).

A selection on a grid is only a selection if the choice lies inside it: a choice on the grid's edge
where the validation error still fell toward that edge means the best value may lie outside.
From each estimate's record of its candidates (TTD-IOC's ``per_beta``, the sliding window's
``selection`` table, bilevel's ``runs``), for every selected parameter P:

- the 1-D slice: the candidates that share the chosen candidate's other parameters;
- the choice is "at the edge" when P is the smallest / largest value of that slice AND the slice's
  next value inside has a validation error larger by more than TIE_RTOL (relative): the error still
  fell toward the edge (an error flat within the tolerance is a tie: the edge value is not needed);
- natural bounds are never edges: beta = 0, a prox weight, a process noise or a kernel
  regularisation of 0 (no smaller value exists), a process noise of INDEPENDENT_Q or more (independent
  windows, the limit of an ever larger one), a kernel bandwidth of at most one step (a per-step
  model), a window of the whole horizon N or the shortest informative one (M m > n), a slide by one
  step (stride 1) or by a whole window (disjoint blocks); with one window of the whole horizon the
  process noise and the stride select nothing (no walk between windows) and are not counted.

A natural bound can still be a degenerate choice: a selection that turns the method into another one
(:func:`degenerates_into`; the kernel KKT's bandwidth of at most one step with no regularisation is
per-step KKT) is flagged "degenerate" and counted like an edge: the grid then selected a different
method, not a hyperparameter of this one.

Verdict per study: holds when every (method, parameter) has its choice at an edge or degenerate in
fewer than EDGE_LIMIT of its cells; does not hold otherwise.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd

from iocbench.report.claims import stats as S
from iocbench.report.registry import claim

EDGE_LIMIT = 0.10
#: a process noise [weight^2 per window] from which the sliding window's windows are independent (10^4 x
#: its default prior variance p0, 10^8 x a window's measurement variance r_meas): the limit q -> inf
INDEPENDENT_Q = 1e6


def candidates(estimate: dict) -> tuple[list[dict], dict]:
    """(candidate dicts {param: value, ..., "val_error": e}, the chosen {param: value}) of one estimate;
    ([], {}) without a selection."""
    model = estimate.get("model") or {}
    if len(model.get("per_beta") or []) > 1:
        cands = [
            {"beta": float(b["beta"]), "val_error": b.get("val_error"), "val_error_bound": b.get("val_error_bound")}
            for b in model["per_beta"]
        ]
        return cands, {"beta": float(model["beta"])}
    table = model.get("selection")
    if isinstance(table, list) and len(table) > 1:  # a list of candidates (bilevel's is a dict: its model choice)
        # "failed": a candidate without a fit; "val_error_bound": a pruned candidate's lower bound
        keys = [k for k in table[0] if k not in ("val_error", "failed", "val_error_bound")]
        params = [k for k in keys if len({json.dumps(r.get(k)) for r in table}) > 1]
        return [dict(r) for r in table], {k: model.get(k, model.get(f"{k}_")) for k in params}
    runs = model.get("runs") or []
    if len(runs) > 1 and all("prox" in r for r in runs):
        return [{"prox": float(r["prox"]), "val_error": r.get("val_error")} for r in runs], {"prox": model["prox"]}
    return [], {}


def _natural(param: str, value, N: int | None, min_window: int | None, window=None) -> bool:
    """A value no grid can go beyond (module docstring); ``window``: the chosen window (a stride of a
    whole window gives disjoint blocks, the largest stride that leaves no gap)."""
    if isinstance(value, bool) or value is None:
        return True
    if param in ("beta", "prox", "q_process", "reg") and float(value) == 0:
        return True
    if param == "q_process" and float(value) >= INDEPENDENT_Q:
        return True  # independent windows: the grid's top stands for q -> inf
    if param == "bandwidth" and N is not None and float(value) * (int(N) - 1) <= 1:
        return True  # a kernel no wider than one step (a share of the span): a per-step model
    if param == "window" and N is not None and int(value) >= int(N):
        return True
    if param == "window" and min_window is not None and int(value) <= min_window:
        return True
    return param == "stride" and (int(value) == 1 or (window is not None and int(value) >= int(window)))


def degenerates_into(model: dict, N: int | None) -> tuple[str, str] | None:
    """(parameter, the method the choice turns this one into) when a stored model's selected
    hyperparameters make it another method, else None. Kernel KKT (a ``bandwidth`` as a share of the
    span and a ``reg``): a kernel no wider than one step, bandwidth (N - 1) <= 1, with reg = 0 leaves
    every step its own weights unsmoothed: per-step KKT."""
    h, reg = model.get("bandwidth"), model.get("reg")
    if N is None or h is None or reg is None or isinstance(h, bool) or isinstance(reg, bool):
        return None
    if float(reg) == 0 and float(h) * (int(N) - 1) <= 1:
        return "bandwidth", "per-step-kkt"
    return None


def edges(cands: list[dict], chosen: dict, N: int | None = None, min_window: int | None = None) -> dict[str, str]:
    """{param: "low" / "high" / ""} for every selected parameter of one estimate (module docstring);
    N: the horizon, min_window: the shortest informative window (M m > n)."""
    out = {}
    single = N is not None and chosen.get("window") is not None and int(chosen["window"]) >= int(N)
    for param, value in chosen.items():
        if single and param in ("q_process", "stride"):  # one window: no walk between windows to tune
            continue
        others = {k: v for k, v in chosen.items() if k != param}
        line = [c for c in cands if all(c.get(k) == v for k, v in others.items()) and c.get(param) is not None]
        if isinstance(value, bool) or value is None or len({c[param] for c in line}) < 2:
            continue
        errs: dict[float, float] = {}  # parameter value -> best validation error
        for c in line:
            e = c.get("val_error")
            if e is None and c.get("val_error_bound") is not None:
                # a candidate whose validation was stopped once it could not win (the sliding-window
                # KF, TTD-IOC's beta line search): its error is at least the bound, and the bound
                # decides the edge rule whenever it clears the tie tolerance; below it the comparison
                # is undecided and not an edge
                e = float(c["val_error_bound"])
            e = math.inf if e is None or not np.isfinite(float(e)) else float(e)
            errs[float(c[param])] = min(errs.get(float(c[param]), math.inf), e)
        grid = sorted(errs)
        v = float(value)
        side = "low" if v == grid[0] else "high" if v == grid[-1] else ""
        if side and not _natural(param, value, N, min_window, chosen.get("window")):
            inner = grid[1] if side == "low" else grid[-2]
            if errs[inner] > errs[v] * (1 + S.TIE_RTOL) + 1e-300:
                out[param] = side
                continue
        out[param] = ""
    return out


def _min_window(system) -> int | None:
    """The shortest window with more inputs than terminal-constraint directions (M m > n)."""
    from iocbench import plugins

    try:
        sysobj = plugins.get_system(system)
    except (KeyError, ValueError, TypeError):
        return None
    return sysobj.n // sysobj.m + 1


def edge_table(df: pd.DataFrame) -> pd.DataFrame:
    """One row per (method, param) of the "ok" test rows of ``df`` with a selection: cells, at the low
    edge, at the high edge, fraction at an edge, the grid (values seen)."""
    rows = []
    cols = ["method", "param", "cells", "low", "high", "degenerate", "fraction", "grid"]
    if df is None or df.empty or "estimate" not in df:
        return pd.DataFrame(columns=cols)
    sub = df[(df["evaluated_on"] == "test") if "evaluated_on" in df else slice(None)]
    sub = sub[sub["status"] == "ok"] if "status" in sub else sub
    for r in sub.itertuples(index=False):
        if not isinstance(r.estimate, str):
            continue
        est = json.loads(r.estimate)
        cands, chosen = candidates(est)
        if not cands:
            continue
        N = getattr(r, "N", None)
        deg = degenerates_into(est.get("model") or {}, N)
        for param, side in edges(cands, chosen, N, _min_window(getattr(r, "system", None))).items():
            grid = sorted({c[param] for c in cands if c.get(param) is not None})
            if deg is not None and param == deg[0] and not side:
                side = "degenerate"
            rows.append({"method": r.method, "param": param, "side": side, "grid": json.dumps(grid)})
    if not rows:
        return pd.DataFrame(columns=cols)
    t = pd.DataFrame(rows)
    out = t.groupby(["method", "param"]).agg(
        cells=("side", "size"),
        low=("side", lambda s: int((s == "low").sum())),
        high=("side", lambda s: int((s == "high").sum())),
        degenerate=("side", lambda s: int((s == "degenerate").sum())),
        grid=("grid", lambda g: " / ".join(sorted(set(g)))[:160]),
    )
    out["fraction"] = (out["low"] + out["high"] + out["degenerate"]) / out["cells"]
    return out.reset_index()


def _papers_grid(df: pd.DataFrame) -> pd.Series:
    """Rows whose grid is the paper's own setting (the literal study's paper settings): reported, not judged."""
    from iocbench.report.claims.beyond import setting_of

    if df is None or df.empty:
        return pd.Series(dtype=bool)
    return pd.Series([setting_of(r).startswith("paper") for r in df.to_dict("records")], index=df.index)


def claim_selection_edges(frames, role: str) -> dict:
    df = frames.get(role)
    fixed = _papers_grid(df)
    table = edge_table(df[~fixed] if fixed.any() else df)
    parts = [
        f"{r.method} {r.param}: {r.low + r.high} of {r.cells} cells at an edge ({r.fraction:.0%} with the "
        f"degenerate; low {r.low}, high {r.high}"
        + (f", degenerate {r.degenerate}: another method" if r.degenerate else "")
        + f") of {r.grid}"
        for r in table.itertuples()
    ]
    if fixed.any():
        parts += [
            f"{r.method} {r.param} on the paper's own grid (not judged): {r.low + r.high} of {r.cells} at an edge "
            f"({r.fraction:.0%}) of {r.grid}"
            for r in edge_table(df[fixed]).itertuples()
        ]
    bad = table[table["fraction"] >= EDGE_LIMIT] if not table.empty else table
    return {
        "id": f"selection_edges_{role}",
        "claim": f"Every validation-selected hyperparameter of the {role} study lies inside its grid in more than "
        f"{1 - EDGE_LIMIT:.0%} of the cells",
        "measured": "; ".join(parts) or "-",
        "verdict": S.NODATA if table.empty else S.HOLDS if bad.empty else S.FAILS,
        "basis": "every ok cell with a selection (TTD-IOC's beta, the sliding window's window / process noise / "
        "stride, bilevel's prox weight), one parameter at a time along the chosen candidate's slice of the grid: "
        f"at an edge when the choice is the slice's smallest or largest value and the next value inside has a "
        f"validation error larger by more than {S.TIE_RTOL:g} relative (the error still fell toward the edge); "
        "natural bounds (beta, prox, process noise or kernel regularisation 0, a process noise of "
        f"{INDEPENDENT_Q:g} or more: independent windows, a kernel bandwidth of one step or less, a window of "
        "the whole horizon or the shortest informative one, stride 1 or a whole window) are not "
        "edges, unless the choice makes the method another one (degenerate: a kernel bandwidth of one step or "
        "less with no regularisation is per-step KKT), which counts like an edge; "
        f"holds: every (method, parameter) at an edge or degenerate in fewer than {EDGE_LIMIT:.0%} of its cells; "
        "the paper's own grids (the literal study's paper settings) are reported, not judged: they are the "
        "setting under test",
    }


@claim("selection_edges")
def _selection_edges(ctx):
    """How often each validation-selected hyperparameter of the study sits at its grid's edge."""
    return claim_selection_edges(ctx.frames, ctx.role)
