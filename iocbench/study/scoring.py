"""How a cell is scored beyond its core errors: the metric plugins and a study's ``[scoring]`` table.

Every registered metric (``metrics/``, entry points ``iocbench.metrics``) scores every cell; a study adds
its own with ``[scoring] metrics = ["my_metric.py:MyMetric"]`` (path plugins checked from their source
before anything is imported, as a study's method and system files are) and sets the shipped metrics'
options (:data:`SCORING_KEYS`). A cell carries the resolved table (:class:`ScoredCell`); it is part
of the cell's identity only when the study has one, so cells of studies without it keep their ids.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from functools import cache
from typing import Any

from iocbench import plugins
from iocbench.metric import Metric, ScoringCell, ScoringDemos
from iocbench.plugins.source import contract_refusal
from iocbench.scoring.columns import Column
from iocbench.study.cellspec import Cell

#: keys of a study's [scoring] table
SCORING_KEYS = {
    "metrics": "metric plugins (registered names or path/to/file.py:Class) beyond the registered ones",
    "transfer_horizons": "horizons of the transfer tasks, as factors of the training N (default [0.5, 1.5])",
    "transfer_tasks": "transfer demonstrations per horizon (default 1)",
}


@dataclass(frozen=True)
class ScoredCell(Cell):
    """A :class:`Cell` with its study's resolved ``[scoring]`` table (``metrics``: loadable specs)."""

    scoring: Mapping[str, Any] = field(default_factory=dict)

    def identity(self) -> dict[str, Any]:
        out = super().identity()
        if self.scoring:
            out["scoring"] = {k: list(v) if isinstance(v, (list, tuple)) else v for k, v in self.scoring.items()}
        return out


def with_scoring(cell: Cell, scoring: Mapping[str, Any]) -> Cell:
    """``cell`` as a :class:`ScoredCell` carrying ``scoring`` (the cell itself when it is empty)."""
    if not scoring:
        return cell
    return ScoredCell(**{f.name: getattr(cell, f.name) for f in fields(Cell)}, scoring=dict(scoring))


def parse_scoring(table, resolve, fail) -> dict:
    """The validated ``[scoring]`` table ({} without one): ``resolve(spec)`` makes a path spec loadable,
    ``fail(key, value, why)`` raises the study's one-line error."""
    if table is None:
        return {}
    if not isinstance(table, dict):
        fail("scoring", table, "must be a table")
    out: dict[str, Any] = {}
    for key, value in table.items():
        if key not in SCORING_KEYS:
            fail(f"scoring.{key}", value, f"unknown key; known: {sorted(SCORING_KEYS)}")
        if key == "metrics":
            if not isinstance(value, list) or not all(isinstance(v, str) and v for v in value):
                fail("scoring.metrics", value, "must be a list of metric names or path/to/file.py:Class")
            specs = []
            for v in value:
                spec = resolve(v)
                if spec.rpartition(":")[0].endswith(".py"):  # read its source before anything runs
                    why = contract_refusal(spec, "metric")
                    if why:
                        fail("scoring.metrics", v, why)
                try:
                    plugins.metric_class(spec)
                except Exception as exc:  # noqa: BLE001 - a path plugin may raise anything
                    fail("scoring.metrics", v, f"unknown metric: {exc}")
                specs.append(spec)
            out["metrics"] = specs
        elif key == "transfer_horizons":
            good = (
                isinstance(value, list)
                and value
                and all(isinstance(f, (int, float)) and not isinstance(f, bool) and 0 < f <= 100 for f in value)
            )
            if not good:
                fail("scoring.transfer_horizons", value, "must be a non-empty list of factors in (0, 100]")
            out[key] = [float(f) for f in value]
        elif key == "transfer_tasks":
            if not isinstance(value, int) or isinstance(value, bool) or not 1 <= value <= 100:
                fail("scoring.transfer_tasks", value, "must be an integer from 1 to 100")
            out[key] = value
    return out


def _metric_specs(scoring: Mapping[str, Any]) -> list[str]:
    return list(scoring.get("metrics", ())) if scoring else []


def declared_columns(scoring: Mapping[str, Any]) -> tuple[Column, ...]:
    """The columns of the study's own metrics (``[scoring] metrics``), as they declare them."""
    out: list[Column] = []
    for spec in _metric_specs(scoring):
        out.extend(c for c in plugins.metric_class(spec).declared() if c not in out)
    return tuple(out)


def metric_code(scoring: Mapping[str, Any]) -> dict[str, str]:
    """{"metrics": hash of the source of every metric plugin a cell runs (registered and the study's),
    beyond the runner's own closure}: editing a metric reruns the cells it scores."""
    return {"metrics": _metric_digest(tuple(_metric_specs(scoring)))}


@cache
def _metric_digest(extra: tuple[str, ...]) -> str:
    from iocbench.study import keys, modules

    runner = modules.closure(keys.RUNNER)
    wheres = [plugins.index("metric")[n] for n in sorted(plugins.index("metric"))]
    wheres += [plugins.index("metric").get(s, s) for s in extra]
    files = frozenset().union(*(modules.spec_closure(w) for w in wheres)) if wheres else frozenset()
    return modules.digest(files - runner)


def metric_classes(cell: Cell) -> list[type[Metric]]:
    """The registered metrics and the study's own, in that order, each once."""
    out = list(plugins.metrics().values())
    for spec in (getattr(cell, "scoring", None) or {}).get("metrics", ()):
        cls = plugins.metric_class(spec)
        if cls not in out:
            out.append(cls)
    return out


def metric_columns(cell: Cell) -> tuple[Column, ...]:
    """Every column the cell's metrics fill (the shipped metrics' as declared in the columns module)."""
    out: list[Column] = []
    for cls in metric_classes(cell):
        out.extend(c for c in cls.declared() if c not in out)
    return tuple(out)


def evaluate_metrics(cell: Cell, scoring_cell: ScoringCell, estimate, demos: ScoringDemos) -> dict[str, Any]:
    """The metric columns of a fitted cell, and ``metric_reason`` (why some are missing); a metric that
    raises leaves its columns missing and says why."""
    out: dict[str, Any] = {}
    reasons: list[str] = []
    for cls in metric_classes(cell):
        cols = cls.declared()
        try:
            values = dict(cls().evaluate(scoring_cell, estimate, demos) or {})
        except Exception as exc:  # noqa: BLE001 - a metric plugin may raise anything; the row says it
            values = {"reason": f"{cls.name}: {type(exc).__name__}: {exc}"}
        why = values.pop("reason", "")
        if why:
            reasons.append(str(why))
        known = {c.name: c for c in cols}
        unknown = sorted(set(values) - set(known))
        if unknown:
            reasons.append(f"{cls.name}: returned undeclared column(s) {unknown}")
        for name, c in known.items():
            v = values.get(name, c.missing)
            out[name] = _as(v, c)
    out["metric_reason"] = "; ".join(reasons)
    return out


def _as(v, c: Column):
    if v is None:
        return c.missing
    if c.dtype == "float":
        try:
            return float(v)
        except (TypeError, ValueError):
            return math.nan
    if c.dtype == "int":
        return int(v)
    if c.dtype == "bool":
        return bool(v)
    return str(v)
