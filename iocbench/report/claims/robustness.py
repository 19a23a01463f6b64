"""Claims of the robustness study (``robustness_*``, role ``robustness``; docs/studies.md), decided on the
rows of one axis (:mod:`iocbench.report.severity`), severities above nominal only, each method paired
with another on the same data (system, profile, scenario, seed) and tested by
:func:`iocbench.report.claims.stats.below` on ``weight_error_max`` (ties, floors, missing pairs and the
sign test as there):

- ``robust_multiphase``: per multiphase method (:data:`MULTIPHASE`: recovery-matrix, phase-ioc), on
  multiphase weights its weight error is below every single-phase method's (:data:`SINGLE_PHASE`);
- ``robust_positions_only``: per trajectory-matching method (:data:`TRAJECTORY`), with states hidden
  (noise-free and noisy: :data:`POSITIONS_AXES`) its weight error is below every residual method's
  (:data:`RESIDUAL`) that runs there; noise-free, both sides often recover the weights to rounding
  (ties, which the sign test drops), so the noisy axis decides;
- ``robust_suboptimal``: maxent-ioc (a likelihood that tolerates suboptimal demonstrations) has a lower
  weight error than spIOC with an MPC or a noisy demonstrator.

A comparison one side of which cannot run (status "not applicable") is not decidable: "no data", the
measured text naming the reason. A group of comparisons holds when every decidable one holds
(:func:`iocbench.report.claims.stats.combine`); its p is the largest of theirs (intersection-union).
"""

from __future__ import annotations

import pandas as pd

from iocbench.report import severity as V
from iocbench.report.claims import largest_p
from iocbench.report.claims import stats as S
from iocbench.report.claims.paper import _rows
from iocbench.report.registry import claim

#: methods with a weight model of several phases
MULTIPHASE = ("recovery-matrix", "phase-ioc")
#: methods whose weights are constant over the horizon (with their default models)
SINGLE_PHASE = ("spioc", "maxent-ioc")
#: methods that fit the trajectories (forward solves), not a KKT residual
TRAJECTORY = ("bilevel", "single-level")
#: methods that minimise a KKT (optimality-condition) residual of the observed data
RESIDUAL = (
    "spioc",
    "per-step-kkt",
    "ttd-ioc",
    "sliding-window-kf",
    "recovery-matrix",
    "windowed-ioc",
    "kernel-kkt",
    "smoothed",  # a residual method on the smoothing front end's reconstruction (methods/smoothed.py)
)
#: the axes of robust_positions_only (states hidden from noise-free and from noisy observations)
POSITIONS_AXES = ("states hidden", "states hidden, noisy")
#: the demonstrator axes of robust_suboptimal
SUBOPTIMAL_AXES = ("MPC demonstrator", "noisy demonstrator")
METRIC = "weight_error_max"
#: columns that identify the data two methods' rows share
KEYS = ("system", "profile", "scenario", "Ts", "N", "D_train", "D_val", "D_test", "noise", "seed")


def departed(frames, role: str, axes) -> pd.DataFrame:
    """The role's training-point rows on ``axes`` with a severity above nominal (annotated)."""
    df = _rows(frames, role)
    if df.empty:
        return df
    df = V.annotate(df)
    return df[df["axis"].isin(list(axes))]


def _na_reason(rows: pd.DataFrame) -> str:
    na = rows[rows["status"] == S_NA] if "status" in rows else rows.iloc[0:0]
    if na.empty:
        return ""
    reasons = "; ".join(dict.fromkeys(na["reason"].astype(str))) if "reason" in na else ""
    return f"not applicable in {len(na)} of {len(rows)} cells ({reasons})"


S_NA = "not applicable"


def compare(rows: pd.DataFrame, a: str, b: str) -> dict:
    """a below b on ``rows`` (:func:`S.below` of the pairs on :data:`KEYS`), or "no data" with the reason
    when either side never ran (not applicable, absent)."""
    ra, rb = rows[rows["method"] == a], rows[rows["method"] == b]
    for name, r in ((a, ra), (b, rb)):
        if r.empty:
            return {"verdict": S.NODATA, "p": float("nan"), "text": f"{b if name == b else a}: no cells"}
        if (r["status"] == S_NA).all():
            return {"verdict": S.NODATA, "p": float("nan"), "text": f"not decidable: {name} {_na_reason(r)}"}
    keys = [k for k in KEYS if k in rows]
    usable_a, usable_b = ra[ra["status"] != S_NA], rb[rb["status"] != S_NA]
    res = S.below(S.pair(usable_a, usable_b, METRIC, keys))
    skipped = [t for t in (_na_reason(ra), _na_reason(rb)) if t]
    return {**res, "text": res["text"] + (f" ({'; '.join(skipped)})" if skipped else "")}


def group_claim(rows: pd.DataFrame, a: str, rivals, cid: str, text: str, basis: str) -> dict:
    """One claim: ``a`` below each of ``rivals`` present in ``rows``; verdict :func:`S.combine` of the
    decidable comparisons, "no data" when none is (the measured text says why)."""
    present = [r for r in rivals if r != a and not rows.empty and r in set(rows["method"])]
    own = rows[rows["method"] == a] if not rows.empty else rows
    if not own.empty and (own["status"] == S_NA).all():  # a itself never ran: one reason, not one per rival
        present = []
        measured = f"not decidable: {a} {_na_reason(own)}"
    results = {r: compare(rows, a, r) for r in present}
    decided = [v["verdict"] for v in results.values() if v["verdict"] != S.NODATA]
    verdict = S.combine(decided) if decided else S.NODATA
    if rows.empty or a not in set(rows["method"]):
        measured = f"not decidable: no {a} cells on this axis"
    elif not own.empty and (own["status"] == S_NA).all():
        pass  # measured says why above
    elif not results:
        measured = f"not decidable: none of {list(rivals)} ran on this axis"
    else:
        measured = "; ".join(f"vs {r}: {v['text']}" for r, v in results.items())
    return {
        "id": cid,
        "claim": text,
        "measured": measured,
        "verdict": verdict,
        "basis": basis,
        "p": largest_p(v["p"] for v in results.values() if v["verdict"] != S.NODATA),
    }


BASIS = (
    "the {role} study's test rows on the axis {axes} (severity above nominal), {a} paired with each rival on the "
    "same data (system, profile, scenario, seed), weight_error_max. Per rival: one-sided sign test of wins over "
    "losses (ties and floors as stats.below); holds: every decidable comparison holds; does not hold: most do "
    "not; partly: otherwise; no data: no comparison decidable (a side not applicable or absent: the reason is in "
    "the measured text)"
)


def claim_multiphase(frames, role: str = "robustness") -> list[dict]:
    rows = departed(frames, role, ["multiphase weights"])
    present = [m for m in MULTIPHASE if not rows.empty and m in set(rows["method"])] or list(MULTIPHASE[:1])
    return [
        group_claim(
            rows,
            m,
            SINGLE_PHASE,
            f"robust_multiphase_{m}",
            f"On multiphase weights, {m} recovers the weights better than the single-phase methods "
            f"({', '.join(SINGLE_PHASE)})",
            BASIS.format(role=role, axes="multiphase weights", a=m),
        )
        for m in present
    ]


def claim_positions_only(frames, role: str = "robustness") -> list[dict]:
    rows = departed(frames, role, POSITIONS_AXES)
    # the trajectory methods that run on hidden states (one that declares it cannot would only give a
    # claim that is never decidable); the first one's claim says why when none runs
    ran = rows[rows["status"] == "ok"] if not rows.empty and "status" in rows else rows
    present = [m for m in TRAJECTORY if not ran.empty and m in set(ran["method"])] or list(TRAJECTORY[:1])
    return [
        group_claim(
            rows,
            m,
            RESIDUAL,
            f"robust_positions_only_{m}",
            f"When only some states (the positions) are observed, trajectory matching ({m}) recovers the weights "
            "better than the residual methods",
            BASIS.format(role=role, axes=" and ".join(repr(a) for a in POSITIONS_AXES), a=m),
        )
        for m in present
    ]


def claim_suboptimal(frames, role: str = "robustness") -> list[dict]:
    rows = departed(frames, role, SUBOPTIMAL_AXES)
    return [
        group_claim(
            rows,
            "maxent-ioc",
            ("spioc",),
            "robust_suboptimal_maxent-ioc",
            "With a suboptimal demonstrator (MPC, actuation noise), maximum-entropy IOC recovers the weights better "
            "than spIOC",
            BASIS.format(role=role, axes=" and ".join(SUBOPTIMAL_AXES), a="maxent-ioc"),
        )
    ]


@claim("robust_multiphase")
def _multiphase(ctx):
    return claim_multiphase(ctx.frames, ctx.role or "robustness")


@claim("robust_positions_only")
def _positions_only(ctx):
    return claim_positions_only(ctx.frames, ctx.role or "robustness")


@claim("robust_suboptimal")
def _suboptimal(ctx):
    return claim_suboptimal(ctx.frames, ctx.role or "robustness")
