"""Robustness axes and severities of result rows: how far a cell's data are from the generator's world.

Pure functions of a row's ``system``, ``profile`` and ``scenario`` (JSON of its stages). A row's
departures from the nominal cell (the full state and the inputs observed on the uniform grid,
noise-free, the optimal demonstrator, the nominal model, a weight profile of one phase), each an
(axis, severity, label):

- ``states hidden``: ``observation.states`` omits some states; severity = the fraction not observed;
- ``states hidden, noisy``: states hidden and observation noise together (the study fixes the noise
  and hides more states); severity = the fraction not observed, the label names the largest std;
- ``inputs hidden``: ``observation.inputs = false``; severity 1;
- ``every k``: ``observation.every = k > 1``; severity k;
- ``missing``: ``observation.missing = f > 0``; severity f (the fraction dropped per demonstration);
- ``noise per channel``: ``observation.noise`` (a number or a table of stds) > 0; severity = the
  largest channel std (channel units);
- ``outliers``: ``observation.outliers`` with fraction f > 0; severity f;
- ``MPC demonstrator``: ``demonstrator.kind = "mpc"``; severity 1 / horizon [1/steps];
- ``noisy demonstrator``: ``kind = "noisy"`` with actuation_noise s > 0; severity s (input units);
- ``model mismatch``: ``[mismatch]`` factors not all 1; severity max |factor - 1|;
- ``multiphase weights``: the profile's ``phases`` attribute > 1 (``systems/profiles/multiphase.py``,
  ``switching.py``); severity = the number of phases.

A row without departures is nominal (severity 0): it belongs to every axis its system departs on. A
row with several departures (other than the pair of ``states hidden, noisy``) is ``combined`` and on
no axis (a grid study crosses them; the robustness study varies one at a time).
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
import pandas as pd

#: the axes in display order, each with the meaning of its severity (the breakdown figure's x label)
AXES = {
    "states hidden": "fraction of the states not observed",
    "states hidden, noisy": "fraction of the states not observed (observation noise fixed)",
    "inputs hidden": "inputs not observed",
    "every k": "k: every k-th sample observed",
    "missing": "fraction of the samples missing",
    "noise per channel": "largest observation noise std of a channel",
    "outliers": "fraction of entries with a heavy-tailed outlier",
    "MPC demonstrator": "1 / MPC horizon [1/steps]",
    "noisy demonstrator": "actuation noise std [input units]",
    "model mismatch": "largest |parameter factor - 1|",
    "multiphase weights": "number of weight phases",
}
NOMINAL = "nominal"
COMBINED = "combined"


def _states(system: str) -> int | None:
    from iocbench import plugins

    try:
        return len(plugins.by_name("system", system).state_names)
    except Exception:  # noqa: BLE001 - a path plugin's system or an unknown name: the count is unknown
        return None


def _phases(profile: str) -> int:
    from iocbench import plugins

    try:
        return int(getattr(plugins.by_name("profile", profile), "phases", 1) or 1)
    except Exception:  # noqa: BLE001 - an unregistered profile: one phase as far as the rows tell
        return 1


def _num(v: Any) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def departures(system: str, profile: str, scenario: str | dict | None) -> list[tuple[str, float, str]]:
    """The (axis, severity, label) departures of one row (module docstring); [] for a nominal row."""
    sc = scenario if isinstance(scenario, dict) else json.loads(scenario) if scenario else {}
    out: list[tuple[str, float, str]] = []
    obs = sc.get("observation") or {}
    if "states" in obs:
        n = _states(system)
        k = len(obs["states"])
        if n is None or k < n:
            frac = (n - k) / n if n else math.nan
            out.append(("states hidden", frac, f"{k} of {n} states" if n else f"{k} states"))
    if obs.get("inputs") is False:
        out.append(("inputs hidden", 1.0, "no inputs"))
    if int(obs.get("every", 1) or 1) > 1:
        out.append(("every k", float(obs["every"]), f"every {int(obs['every'])}"))
    if _num(obs.get("missing", 0)) > 0:
        out.append(("missing", float(obs["missing"]), f"{float(obs['missing']):g} missing"))
    noise = obs.get("noise", 0)
    top = max((_num(v) for v in noise.values()), default=0.0) if isinstance(noise, dict) else _num(noise)
    if top > 0:
        out.append(("noise per channel", top, f"std up to {top:g}"))
    frac = _num((obs.get("outliers") or {}).get("fraction", 0))
    if frac > 0:
        out.append(("outliers", frac, f"{frac:g} outliers"))
    dem = sc.get("demonstrator") or {}
    if dem.get("kind") == "mpc":
        h = int(dem["horizon"])
        out.append(("MPC demonstrator", 1.0 / h, f"horizon {h}"))
    if dem.get("kind") == "noisy" and _num(dem.get("actuation_noise", 0)) > 0:
        s = float(dem["actuation_noise"])
        out.append(("noisy demonstrator", s, f"actuation std {s:g}"))
    factors = [_num(v) for v in (sc.get("mismatch") or {}).values()]
    dev = max((abs(f - 1.0) for f in factors), default=0.0)
    if dev > 0:
        out.append(("model mismatch", dev, "x " + "/".join(f"{f:g}" for f in dict.fromkeys(factors))))
    phases = _phases(profile)
    if phases > 1:
        out.append(("multiphase weights", float(phases), f"{phases} phases"))
    axes = {d[0]: d for d in out}
    if set(axes) == {"states hidden", "noise per channel"}:  # one axis: hiding states from noisy data
        hidden, noisy = axes["states hidden"], axes["noise per channel"]
        return [("states hidden, noisy", hidden[1], f"{hidden[2]}, {noisy[2]}")]
    return out


def annotate(rows: pd.DataFrame) -> pd.DataFrame:
    """``rows`` with columns ``axis`` (an axis of :data:`AXES`, :data:`NOMINAL` or :data:`COMBINED`),
    ``severity`` (0 for nominal rows) and ``severity_label``."""
    if rows is None or rows.empty:
        return pd.DataFrame(columns=[*(rows.columns if rows is not None else []), "axis", "severity", "severity_label"])
    cache: dict[tuple, list] = {}
    axis, sev, label = [], [], []
    scen = rows["scenario"] if "scenario" in rows else pd.Series("", index=rows.index)
    for system, profile, sc in zip(rows["system"].astype(str), rows["profile"].astype(str), scen.fillna("")):
        key = (system, profile, sc)
        if key not in cache:
            cache[key] = departures(system, profile, sc)
        d = cache[key]
        if not d:
            a, v, lab = NOMINAL, 0.0, NOMINAL
        elif len(d) == 1:
            a, v, lab = d[0]
        else:
            a, v, lab = COMBINED, math.nan, "; ".join(x[2] for x in d)
        axis.append(a)
        sev.append(v)
        label.append(lab)
    return rows.assign(axis=axis, severity=np.asarray(sev, float), severity_label=label)


def axis_rows(rows: pd.DataFrame) -> dict[str, pd.DataFrame]:
    """{axis: its rows, the nominal rows of the systems that depart on it included}, in :data:`AXES`
    order (axes without a departing row left out); ``rows`` annotated by :func:`annotate` or raw."""
    if rows is None or rows.empty:
        return {}
    df = rows if "axis" in rows else annotate(rows)
    nominal = df[df["axis"] == NOMINAL]
    out = {}
    for axis in AXES:
        moved = df[df["axis"] == axis]
        if moved.empty:
            continue
        base = nominal[nominal["system"].isin(set(moved["system"]))]
        out[axis] = pd.concat([base, moved], ignore_index=True)
    return out
