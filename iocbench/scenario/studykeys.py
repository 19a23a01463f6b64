"""The scenario keys of a study file: grid axes and their validation before any cell runs.

``[demonstrator]``, ``[observation]`` and ``[mismatch]`` tables and a top-level ``data`` key. Every
value may be a list, a grid axis named ``<stage>.<key>`` (``observation.noise = [0, 0.01]``); the
values that are lists themselves (``observation.states``) are an axis as a list of lists. A table
value (per-channel ``noise``, ``outliers``) is one point; a list of tables is an axis. A stage given
as a list of tables (``demonstrator = [{kind = "optimal"}, {kind = "mpc", horizon = 5}]``) is one axis
named after the stage whose points are whole tables: keys that vary together. A cell's
scenario is the dict :func:`scenario_of` builds from its grid point ({} without scenario keys).
"""

from __future__ import annotations

import hashlib
import itertools
from pathlib import Path
from typing import Any

from iocbench.scenario import STAGES, ScenarioError, demonstrator, mismatch, observation, recorded

Axis = tuple[tuple[str, ...], list[tuple]]
#: keys whose one value is a list (an axis of them is a list of lists)
LIST_VALUED = {"observation.states"}


def _points(name: str, value: Any, where: str) -> list:
    if isinstance(value, list) and not value:
        raise ScenarioError(f"{where}: key {name!r}: value []: empty grid (give at least one value)")
    if name in LIST_VALUED:
        return value if isinstance(value, list) and all(isinstance(v, list) for v in value) else [value]
    return value if isinstance(value, list) else [value]


def parse(data: dict, where: Any) -> list[Axis]:
    """The scenario axes of a study's TOML ``data`` (``data`` paths as written)."""
    out: list[Axis] = []
    for stage in ("demonstrator", "mismatch", "observation"):
        table = data.get(stage)
        if table is None:
            continue
        if isinstance(table, list):  # whole tables as one axis: keys that vary together (kind and horizon)
            if not table or not all(isinstance(v, dict) for v in table):
                raise ScenarioError(f"{where}: key {stage!r}: value {table!r}: a list of tables (one per point)")
            out.append(((stage,), [(v,) for v in table]))
            continue
        if not isinstance(table, dict) or not table:
            raise ScenarioError(f"{where}: key {stage!r}: value {table!r}: must be a non-empty table")
        for key, value in table.items():
            name = f"{stage}.{key}"
            out.append(((name,), [(v,) for v in _points(name, value, where)]))
    if "data" in data:
        files = _points("data", data["data"], where)
        for f in files:
            if not isinstance(f, str) or not f.endswith(".npz"):
                raise ScenarioError(f"{where}: key 'data': value {f!r}: must be the path of an .npz demonstration file")
        out.append((("data",), [(f,) for f in files]))
    return out


def scenario_of(point: dict, base_dir: Path) -> dict:
    """A cell's scenario from its grid point: {stage: {key: value}} plus ``data`` (as written),
    ``data_path`` (absolute) and ``data_sha256`` (of the file's bytes); {} without scenario keys."""
    out: dict[str, Any] = {}
    for name, value in sorted(point.items()):
        stage, _, key = name.partition(".")
        if stage in STAGES and key:
            out.setdefault(stage, {})[key] = value
        elif stage in STAGES and stage != "data" and isinstance(value, dict):  # a whole-table point
            out.setdefault(stage, {}).update(value)
    if "data" in point:
        path = resolve(point["data"], base_dir)
        out.update(data=point["data"], data_path=str(path), data_sha256=_sha256(path))
    return out


def resolve(value: str, base_dir: Path) -> Path:
    """A ``data`` path, relative to the study file's folder."""
    p = Path(value).expanduser()
    return (p if p.is_absolute() else base_dir / p).resolve()


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def validate(
    scenario_axes: list[Axis],
    points: list[dict],
    systems: dict,
    where: Any,
    base_dir: Path,
    evaluate,
    pairs: list[tuple[dict, dict]] | None = None,
) -> None:
    """Check every scenario point against every (system, Ts, N, D, noise) of the study's ``points``
    (systems: name -> instance), or only the (study point, scenario point) ``pairs`` that run (an
    ablation). ScenarioError naming ``where``, the key and the value."""
    if not scenario_axes:
        return
    if evaluate:
        raise ScenarioError(f"{where}: key 'evaluate': value {evaluate!r}: not supported with scenario keys")
    names = [n for names, _ in scenario_axes for n in names]
    combos: list[dict[str, Any]] = [
        {n: v[0] for n, v in zip(names, vals)} for vals in itertools.product(*(pts for _, pts in scenario_axes))
    ]
    if pairs is not None:  # each study point with the one scenario point it runs with
        points = [pt for pt, _ in pairs]
    seen = set()
    for i, pt in enumerate(points):
        Ts, N, noise = float(pt["Ts"]), int(pt["N"]), float(pt.get("noise", 0.0))
        count = int(pt["D_train"]) + int(pt["D_val"]) + int(pt["D_test"])
        if (pt["system"], Ts, N, count, noise, i if pairs else 0) in seen:
            continue
        seen.add((pt["system"], Ts, N, count, noise, i if pairs else 0))
        system = systems[pt["system"]]
        for combo in combos if pairs is None else [pairs[i][1]]:
            sc = scenario_of({k: v for k, v in combo.items() if k != "data"}, base_dir)
            if "demonstrator" in sc:
                demonstrator.check(sc["demonstrator"], system, where)
            if "mismatch" in sc:
                mismatch.check(sc["mismatch"], system, where)
            if "observation" in sc:
                observation.check(sc["observation"], system, where, N)
                if "noise" in sc["observation"] and noise:
                    raise ScenarioError(
                        f"{where}: key 'observation.noise': value {sc['observation']['noise']!r}: the study's noise "
                        f"is {noise!r}; give the noise in one place (set noise = 0)"
                    )
            if "data" in combo:
                others = [s for s in sc if s in ("demonstrator", "mismatch", "observation")]
                if others:
                    raise ScenarioError(
                        f"{where}: key 'data': value {combo['data']!r}: not combined with [{others[0]}]"
                    )
                if noise:
                    raise ScenarioError(f"{where}: key 'data': value {combo['data']!r}: recorded data take noise = 0")
                recorded.check(str(resolve(combo["data"], base_dir)), system, where, Ts, N, count)
