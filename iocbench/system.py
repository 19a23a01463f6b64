"""The system contract: a plant, a cost and data defaults, composed (no solvers).

A system is a class with class attributes describing it and methods returning CasADi expressions.
Subclass :class:`System`, put the file in ``systems/`` (found by discovery) or anywhere and refer to
it as ``path/to/file.py:ClassName``. Two ways to write one (docs/systems.md, "The contract"):

- in one class: the class attributes and hooks of :class:`~iocbench.system_parts.Plant` (states,
  inputs, parameters, ``dynamics``, ...), of :class:`~iocbench.system_parts.Cost` (``weights``,
  ``varying``, ``features``) and ``x0_low`` / ``x0_high`` set on the System itself, which then is its
  own plant and cost (``system.plant is system``);
- composed: ``plant_class`` (a Plant subclass), ``cost_class`` (a Cost subclass) and ``defaults`` (a
  :class:`~iocbench.system_parts.DataDefaults`); each part may be declared alone, the others kept in
  the class. The parts' class attributes are copied onto the System (a subclass may override them) and
  its hooks forward to the part instances ``system.plant`` and ``system.cost``.

Either way ``system.plant``, ``system.cost`` and ``system.data_defaults`` are the three parts, and every
attribute of the one-class form (``system.dynamics``, ``system.features``, ``system.weights``,
``system.params``, ``system.x0_low``, ...) works. Shapes: state x (n,), input u (m,), features
phi(x, u) (q,), constraints g(x, u) (P,) with g <= 0. Units are SI; time in seconds. A system whose
states lie on a manifold (a unit quaternion) maps observed (noisy) states back onto it with
:meth:`System.project_observed`.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Callable
from typing import Any, ClassVar

import casadi as ca
import numpy as np

from iocbench.pluginspec import plugin_spec
from iocbench.system_parts import (
    COST_ATTRS,
    COST_HOOKS,
    DATA_ATTRS,
    MAX_PARAMETER,
    MAX_WEIGHT,
    MIN_POSITIVE,
    PLANT_ATTRS,
    PLANT_HOOKS,
    Cost,
    DataDefaults,
    Plant,
    _owned,
)

__all__ = ["MAX_PARAMETER", "MAX_WEIGHT", "MIN_POSITIVE", "Cost", "DataDefaults", "Plant", "System"]


def _forwarder(hook: str) -> Callable[..., Any]:
    """The class-level ``hook`` of a composed System whose part overrides it: calls the part's."""

    def forward(self: System, *args: Any) -> Any:
        part = self.plant if hook in PLANT_HOOKS else self.cost
        return getattr(System, hook)(self, *args) if part is self else getattr(part, hook)(*args)

    forward.__name__ = forward.__qualname__ = hook
    forward.__doc__ = f"The composed part's ``{hook}`` (see :class:`~iocbench.system_parts.Plant` / ``Cost``)."
    forward._iocbench_forward = True  # type: ignore[attr-defined]
    return forward


def _forwards(obj: Any) -> bool:
    return getattr(obj, "_iocbench_forward", False) is True


class System(Plant, Cost):
    """Base class of every system: a plant, a cost and data defaults. Physical parameters are
    constructor keyword arguments (plus ``u_low``, ``u_high``, ``discretization``).

    Class attributes a subclass sets (one-class form; the composed form takes them from its parts):

    - name: registry name (str)
    - the plant's: state_names, state_units, input_names, input_units, parameters, positive, u_low,
      u_high, discretization (:class:`~iocbench.system_parts.Plant`)
    - the cost's: weights (paper Table "Cost parameters"), varying (:class:`~iocbench.system_parts.Cost`)
    - the data defaults': x0_low, x0_high, the default initial-state range (n,) for demonstrations
    - composed form: plant_class, cost_class, defaults (module docstring)

    Validated at construction, each failure one line naming the system, the field and the value: every
    parameter finite with magnitude at most :data:`MAX_PARAMETER`, a ``positive`` one at least
    :data:`MIN_POSITIVE` (a zero, subnormal or overflowing mass or length makes the dynamics non-finite
    and a solver loop on NaN); every true weight finite, > 0 and at most :data:`MAX_WEIGHT`; state and
    input names unique; ``varying`` None or one of the weight names. A composed System that also
    defines a hook of a composed part (``dynamics`` beside ``plant_class``) is a TypeError at class
    creation: the hook belongs on the part.
    """

    name: ClassVar[str] = "system"
    x0_low: ClassVar[tuple[float, ...]] = ()
    x0_high: ClassVar[tuple[float, ...]] = ()
    plant_class: ClassVar[type[Plant] | None] = None
    cost_class: ClassVar[type[Cost] | None] = None
    defaults: ClassVar[DataDefaults | None] = None

    def __init_subclass__(cls, **kwargs: Any) -> None:
        """Copy a declared part's class attributes onto the class (unless the class sets them) and
        refuse a hook defined both here and on a composed part."""
        super().__init_subclass__(**kwargs)
        own = cls.__dict__
        for part, attrs in (("plant_class", PLANT_ATTRS), ("cost_class", COST_ATTRS)):
            if part in own and own[part] is not None:
                for key in attrs:
                    if key not in own:
                        setattr(cls, key, getattr(own[part], key))
        if own.get("defaults") is not None:
            for key in DATA_ATTRS:
                if key not in own:
                    setattr(cls, key, tuple(getattr(own["defaults"], key)))
        for part, hooks, base in (("plant_class", PLANT_HOOKS, Plant), ("cost_class", COST_HOOKS, Cost)):
            composed = getattr(cls, part)
            if composed is None:
                continue
            twice = [h for h in hooks if not _forwards(getattr(cls, h)) and getattr(cls, h) is not getattr(System, h)]
            if twice:
                raise TypeError(
                    f"system {cls.__name__}: defines {twice} and composes {part}={composed.__name__}; "
                    f"define the hook on the {part.removesuffix('_class')} class instead"
                )
            if part in own:  # a hook the part overrides is overridden on the class too (``declares_manifold``)
                for hook in PLANT_HOOKS if base is Plant else ("features",):
                    overridden = getattr(composed, hook) is not getattr(base, hook)
                    setattr(cls, hook, _forwarder(hook) if overridden else getattr(System, hook))

    def __init__(self, **params: Any) -> None:
        cls = type(self)
        if cls.plant_class is None:  # one-class form: the system is its own plant
            self.plant: Plant = self
            self._check_parameters(params)
            self._check_names()
        else:
            attrs = {k: getattr(cls, k) for k in PLANT_ATTRS}
            self.plant = _owned(cls.plant_class, self._who, attrs, **params)
        self._assemble(self.plant)
        if self.plant is self:
            self._set_boxes(params)
        self._sync_plant()

    def _assemble(self, plant: Plant) -> None:
        """Bind the cost to ``plant`` (the system itself or a composed cost, checked either way)."""
        self.plant = plant
        cls = type(self)
        if cls.cost_class is None:
            self.cost: Cost = self
            self._check_cost()
        else:
            attrs = {k: getattr(cls, k) for k in COST_ATTRS} | {"name": self.name}  # its errors name the system
            self.cost = _owned(cls.cost_class, self._who, attrs, plant)

    def _sync_plant(self) -> None:
        if self.plant is not self:
            self.params = self.plant.params
            self.u_low_, self.u_high_ = self.plant.u_low_, self.plant.u_high_
            self.discretization_ = self.plant.discretization_

    @property
    def _who(self) -> str:
        return f"system {self.name!r}"

    # ---- the parts ---------------------------------------------------------------------------
    @property
    def data_defaults(self) -> DataDefaults:
        """The data defaults: the class's ``defaults`` (or the generic ones) with its x0_low / x0_high."""
        return dataclasses.replace(
            type(self).defaults or DataDefaults(), x0_low=tuple(self.x0_low), x0_high=tuple(self.x0_high)
        )

    def with_plant(self, plant: Plant) -> System:
        """This system with ``plant`` in place of its plant, the same cost re-bound to it (the mismatch
        stage: demonstrations from scaled parameters). One-class form: ``plant`` is a system of the same
        class (its own plant and cost) and is returned."""
        if self.plant is self:
            if type(plant) is not type(self):
                raise ValueError(
                    f"{self._who}: with_plant needs a {type(self).__name__} (the system is its own plant), "
                    f"got {type(plant).__name__}"
                )
            return plant  # type: ignore[return-value]
        if (plant.state_names, plant.input_names) != (self.state_names, self.input_names):
            raise ValueError(
                f"{self._who}: with_plant: states {list(plant.state_names)} and inputs {list(plant.input_names)} "
                f"differ from {list(self.state_names)} and {list(self.input_names)}"
            )
        new = copy.copy(self)
        new._assemble(plant)
        new._sync_plant()
        return new

    # ---- the hooks: forwarded to a composed part ------------------------------------------------
    def dynamics(self, x: ca.SX, u: ca.SX) -> ca.SX:
        return super().dynamics(x, u) if self.plant is self else self.plant.dynamics(x, u)

    def discrete(self, x: ca.SX, u: ca.SX, Ts: float) -> ca.SX:
        return super().discrete(x, u, Ts) if self.plant is self else self.plant.discrete(x, u, Ts)

    def constraints(self, x: ca.SX, u: ca.SX) -> ca.SX:
        return super().constraints(x, u) if self.plant is self else self.plant.constraints(x, u)

    def project_observed(self, x: np.ndarray) -> np.ndarray:
        return super().project_observed(x) if self.plant is self else self.plant.project_observed(x)

    def features(self, x: ca.SX, u: ca.SX) -> ca.SX:
        return super().features(x, u) if self.cost is self else self.cost.features(x, u)

    @property
    def weight_names(self) -> tuple[str, ...]:
        return super().weight_names if self.cost is self else self.cost.weight_names

    @property
    def q(self) -> int:
        return len(self.weight_names)

    def true_theta(self, profile: Callable[[np.ndarray], np.ndarray] | None, t: Any) -> np.ndarray:
        return super().true_theta(profile, t) if self.cost is self else self.cost.true_theta(profile, t)

    # ---- records -----------------------------------------------------------------------------
    def describe(self) -> dict[str, Any]:
        """JSON-able description: names, units, parameters, weights, boxes (for listings, provenance)."""
        return {
            "name": self.name,
            "class": f"{type(self).__module__}.{type(self).__qualname__}",
            "class_spec": plugin_spec(type(self)),
            "states": dict(zip(self.state_names, self.state_units)),
            "inputs": dict(zip(self.input_names, self.input_units)),
            "parameters": dict(self.params),
            "weights": dict(self.weights),
            "varying": self.varying,
            "x0_low": list(self.x0_low),
            "x0_high": list(self.x0_high),
            "u_low": self.u_low_.tolist(),
            "u_high": self.u_high_.tolist(),
            "discretization": self.discretization_,
        }

    def key(self) -> tuple[Any, ...]:
        """Hashable identity of this configured system (class, parameters, boxes, discretization)."""
        return (
            type(self).__module__,
            type(self).__qualname__,
            tuple(sorted(self.params.items())),
            tuple(self.u_low_),
            tuple(self.u_high_),
            self.discretization_,
        )
