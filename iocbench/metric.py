"""The metric contract (a plugin, like benchopt's ``Objective.evaluate_result``).

A metric is a class in ``metrics/`` (a file, or a package whose ``__init__`` exports it), an entry
point of group ``iocbench.metrics``, or a ``file.py:ClassName`` a study names in ``[scoring] metrics``,
subclassing :class:`Metric`:

    name        registry name
    columns     the result columns it fills: names declared in :mod:`iocbench.scoring.columns` (the
                shipped metrics') or :class:`iocbench.scoring.columns.Column` objects (a user's)
    evaluate(cell, estimate, demos) -> {column: value}
        ``cell`` (:class:`ScoringCell`: the study cell, the configured system and profile, the
        study's ``[scoring]`` options), ``estimate`` the fitted method (``theta(t)``), ``demos``
        (:class:`ScoringDemos`). A column left out is missing (NaN / None); the key ``"reason"``,
        when given, says why a value is missing (it goes to the row's ``metric_reason``).

Metrics run after every fit of every cell; they must not change the estimate or the demonstrations.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

from iocbench.scoring.columns import Column, column

if TYPE_CHECKING:
    from iocbench.core.data import Demonstrations
    from iocbench.method import Method
    from iocbench.system import System


@dataclass(frozen=True)
class ScoringCell:
    """What a metric knows of the cell: ``spec`` (the study cell: Ts [s], N, D_*, noise, seed...),
    the configured ``system``, the ``profile`` (None: constant weights; else a callable of t [s]),
    ``options`` (the study's ``[scoring]`` table, defaults filled in) and ``seed`` (a seed derived
    from the cell's data parameters, for the demonstrations a metric draws itself)."""

    spec: Any
    system: System
    profile: Callable[[Any], Any] | None
    options: Mapping[str, Any] = field(default_factory=dict)
    seed: int = 0


@dataclass
class ScoringDemos:
    """The cell's demonstrations: ``train``, ``val``, ``test`` (observed, noise added), ``test_clean``
    (the noise-free test demos: the optimal trajectories under the true weights) and ``test_report``
    (:func:`iocbench.core.metrics.validation_report` of the estimate on ``test_clean``, with its
    forward solutions: metrics that need them reuse them instead of solving again)."""

    train: Demonstrations
    val: Demonstrations
    test: Demonstrations
    test_clean: Demonstrations
    test_report: dict[str, Any] | None = None


class Metric:
    name: ClassVar[str] = ""
    columns: ClassVar[tuple[str | Column, ...]] = ()

    def evaluate(self, cell: ScoringCell, estimate: Method, demos: ScoringDemos) -> dict[str, Any]:
        raise NotImplementedError

    @classmethod
    def declared(cls) -> tuple[Column, ...]:
        """The :class:`Column` of each of ``columns``; ValueError naming an undeclared name."""
        out = []
        for c in cls.columns:
            if isinstance(c, Column):
                out.append(c)
                continue
            found = column(c)
            if found is None:
                raise ValueError(f"metric {cls.name!r}: column {c!r} is not declared in iocbench.scoring.columns")
            out.append(found)
        return tuple(out)
