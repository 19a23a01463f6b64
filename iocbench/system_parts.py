"""The three parts of the system contract: the plant, the cost and the data defaults (no solvers).

- :class:`Plant`: states, inputs, physical parameters, the dynamics x_dot = f_c(x, u) (n,) or the
  discrete map x_{k+1} = f(x_k, u_k) (n,), the known constraints g(x, u) <= 0 (P,) (default: the
  finite input boxes) and the observation hook ``project_observed`` (a state manifold).
- :class:`Cost`: the features phi(x, u) (q,) of the plant, the true weights (one per feature) and the
  time-varying one; bound to a plant (``Cost(plant)``), whose names and parameters it may use.
- :class:`DataDefaults`: what the data generator uses unless told otherwise: the initial-state range
  [x0_low, x0_high] (n,) and a sampling time Ts [s] and horizon N [steps].

:class:`iocbench.system.System` composes them (``plant_class``, ``cost_class``, ``defaults``), so a
scenario stage can swap one part and keep the others: the mismatch stage scales the plant's parameters
and keeps the cost, a study pairs a plant with another cost. Units are SI; time in seconds.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import casadi as ca
import numpy as np

from iocbench.profile import is_vector, vector_theta

#: largest magnitude of a physical parameter (SI units); beyond it the dynamics overflow in float64
MAX_PARAMETER = 1e9
#: smallest value of a ``positive`` parameter (a mass, a length, an inertia)
MIN_POSITIVE = 1e-9
#: largest true weight (a weight error relative to 1e300 is not a number)
MAX_WEIGHT = 1e9
#: constructor keywords of a plant besides its physical parameters
BOX_KEYS = ("u_low", "u_high", "discretization")

#: class attributes of each part (a System copies them from its parts and may override them)
PLANT_ATTRS = (
    "state_names",
    "state_units",
    "input_names",
    "input_units",
    "parameters",
    "positive",
    "u_low",
    "u_high",
    "discretization",
)
COST_ATTRS = ("weights", "varying")
DATA_ATTRS = ("x0_low", "x0_high")
#: the hooks of each part (methods and properties a System forwards to a composed part)
PLANT_HOOKS = ("dynamics", "discrete", "constraints", "project_observed")
COST_HOOKS = ("features", "weight_names", "q", "true_theta")


def _owned(part_class: type[Any], owner: str, attrs: dict[str, Any], *args: Any, **kwargs: Any) -> Any:
    """A part built for a system: its errors name ``owner``; ``attrs`` (the system's values of the part's
    class attributes) set on the instance before its checks run."""
    obj = object.__new__(part_class)
    obj.__dict__.update(attrs)
    obj._owner = owner
    obj.__init__(*args, **kwargs)
    return obj


class Plant:
    """The plant: dynamics, constraints and physical parameters (constructor keyword arguments).

    Class attributes a subclass sets:

    - state_names, state_units, input_names, input_units: tuples of str (n states, m inputs)
    - parameters: physical parameter defaults {name: value} (SI units), documented in the docstring
    - positive: names of parameters that must be > 0 (masses, lengths, inertias)
    - u_low, u_high: input boxes (m,) or None (unconstrained); -inf/inf entries are free
    - discretization: "rk4" (default) or "euler"; ignored if ``discrete`` is overridden

    Hooks: :meth:`dynamics` (or :meth:`discrete`), :meth:`constraints`, :meth:`project_observed`.
    Validated at construction, each failure one line naming the plant, the field and the value: every
    parameter finite with magnitude at most :data:`MAX_PARAMETER`, a ``positive`` one at least
    :data:`MIN_POSITIVE`; state and input names unique; the boxes of m entries with u_low < u_high.
    Keywords besides the parameters: ``u_low``, ``u_high`` (m,) and ``discretization``.
    """

    state_names: ClassVar[tuple[str, ...]] = ()
    state_units: ClassVar[tuple[str, ...]] = ()
    input_names: ClassVar[tuple[str, ...]] = ()
    input_units: ClassVar[tuple[str, ...]] = ()
    parameters: ClassVar[dict[str, float]] = {}
    positive: ClassVar[tuple[str, ...]] = ()
    u_low: ClassVar[tuple[float, ...] | None] = None
    u_high: ClassVar[tuple[float, ...] | None] = None
    discretization: ClassVar[str] = "rk4"

    def __init__(self, **params: Any) -> None:
        self._check_parameters(params)
        self._check_names()
        self._set_boxes(params)

    @property
    def _who(self) -> str:
        """How errors name this part: the owning system's label, else the class."""
        return self.__dict__.get("_owner") or f"plant {type(self).__name__}"

    def _check_parameters(self, params: dict[str, Any]) -> None:
        unknown = sorted(set(params) - set(self.parameters) - set(BOX_KEYS))
        if unknown:
            raise ValueError(
                f"{self._who}: unknown parameter(s) {unknown}; "
                f"known: {sorted(self.parameters)} plus u_low, u_high, discretization"
            )
        self.params = {**self.parameters, **{k: v for k, v in params.items() if k in self.parameters}}
        for key, value in self.params.items():
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
                raise ValueError(f"{self._who}: parameter {key}={value!r} must be a finite number")
            if key in self.positive and not value >= MIN_POSITIVE:
                why = f"must be > 0 (at least {MIN_POSITIVE:g})"
                raise ValueError(f"{self._who}: parameter {key}={value!r} {why}")
            if abs(value) > MAX_PARAMETER:
                raise ValueError(f"{self._who}: parameter {key}={value!r} exceeds the limit {MAX_PARAMETER:g}")

    def _check_names(self) -> None:
        for label, names in (("state_names", self.state_names), ("input_names", self.input_names)):
            dup = sorted({v for v in names if list(names).count(v) > 1})
            if dup:
                raise ValueError(f"{self._who}: {label} repeats {dup}; every name must be unique")

    def _set_boxes(self, params: dict[str, Any]) -> None:
        self.u_low_ = self._box(params.get("u_low", self.u_low), -np.inf, "u_low")
        self.u_high_ = self._box(params.get("u_high", self.u_high), np.inf, "u_high")
        if np.any(self.u_low_ >= self.u_high_):
            raise ValueError(
                f"{self._who}: u_low must be below u_high, got {self.u_low_.tolist()} and {self.u_high_.tolist()}"
            )
        self.discretization_ = params.get("discretization", self.discretization)
        if self.discretization_ not in ("rk4", "euler"):
            raise ValueError(f"{self._who}: discretization={self.discretization_!r}; choose 'rk4' or 'euler'")

    def _box(self, value: Any, default: float, label: str) -> np.ndarray:
        if value is None:
            return np.full(self.m, default)
        arr = np.asarray(value, dtype=float).reshape(-1)
        if arr.shape != (self.m,):
            raise ValueError(f"{self._who}: {label} needs {self.m} entries, got {arr.shape[0]}")
        return arr

    @property
    def n(self) -> int:
        return len(self.state_names)

    @property
    def m(self) -> int:
        return len(self.input_names)

    def with_params(self, **changes: float) -> Plant:
        """This plant with the physical parameters in ``changes`` replaced (a new object; the boxes and
        the discretisation back to the class defaults, as a fresh construction from the parameters)."""
        params = {**self.params, **changes}
        owner = self.__dict__.get("_owner")
        if owner is None:
            return type(self)(**params)
        return _owned(type(self), owner, {k: v for k, v in self.__dict__.items() if k in PLANT_ATTRS}, **params)

    # ---- the hooks --------------------------------------------------------------------------
    def dynamics(self, x: ca.SX, u: ca.SX) -> ca.SX:
        """Continuous dynamics x_dot = f_c(x, u) as a CasADi expression (n,)."""
        raise NotImplementedError(f"{self._who} defines neither dynamics nor discrete")

    def discrete(self, x: ca.SX, u: ca.SX, Ts: float) -> ca.SX:
        """Discrete map x_{k+1} = f(x_k, u_k) at sampling time Ts [s].

        Default: one explicit RK4 (or Euler) step of :meth:`dynamics`. Override to give a
        discrete-time system directly.
        """

        def f(x: ca.SX, u: ca.SX) -> ca.SX:
            out = self.dynamics(x, u)
            if not isinstance(out, (ca.SX, ca.MX, ca.DM, np.ndarray)):
                raise ValueError(
                    f"{self._who}: dynamics(x, u) returned {type(out).__name__}, expected a CasADi "
                    f"expression of shape ({self.n}, 1)"
                )
            return out

        if self.discretization_ == "euler":
            return x + Ts * f(x, u)
        k1 = f(x, u)
        k2 = f(x + Ts / 2 * k1, u)
        k3 = f(x + Ts / 2 * k2, u)
        k4 = f(x + Ts * k3, u)
        return x + Ts / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    def constraints(self, x: ca.SX, u: ca.SX) -> ca.SX:
        """Known inequality constraints g(x, u) <= 0 (P,); default: the finite input boxes."""
        rows = [u[j] - self.u_high_[j] for j in range(self.m) if np.isfinite(self.u_high_[j])]
        rows += [self.u_low_[j] - u[j] for j in range(self.m) if np.isfinite(self.u_low_[j])]
        return ca.vertcat(*rows) if rows else ca.SX(0, 1)

    def project_observed(self, x: np.ndarray) -> np.ndarray:
        """Observed states x (..., n) mapped onto the plant's state manifold: an array of the same shape.

        Default: x unchanged (every state vector is a state). A plant whose reachable states satisfy an
        identity (the unit norm of a quaternion) overrides it with a projection onto that set, so that a
        forward problem between observed endpoints is feasible. Applied to demonstrations after the
        observation noise is added (:func:`iocbench.core.generate.generate_demo_pair`), so every method and
        every score see observed states on the manifold. Contract (``iocbench.checks.check_system``): numpy
        in, numpy out, any leading shape kept, x not modified, idempotent (projecting twice = once).
        """
        return x


class Cost:
    """The cost of a plant: features phi(x, u) (q,) and the true weights, one per feature.

    Class attributes a subclass sets:

    - weights: true constant weights {weight_name: value}; the time-varying one holds its nominal
      value, used by profile ``constant``
    - varying: name of the time-varying weight (or None)

    Hooks: :meth:`features` (default: the squares of every state then every input, with the weights
    named after them). Built bound to a plant, ``Cost(plant)``; ``self.plant`` gives its names and
    ``params``. Validated at construction, one line naming the cost, the field and the value: every
    true weight finite, > 0 and at most :data:`MAX_WEIGHT`; ``varying`` None or one of the weight names.
    """

    weights: ClassVar[dict[str, float]] = {}
    varying: ClassVar[str | None] = None

    def __init__(self, plant: Plant) -> None:
        self.plant = plant
        self._check_cost()

    @property
    def _who(self) -> str:
        return self.__dict__.get("_owner") or f"cost {type(self).__name__}"

    def _check_cost(self) -> None:
        for key, value in self.weights.items():
            ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
            if not ok or not 0 < value <= MAX_WEIGHT:
                raise ValueError(
                    f"{self._who}: true weight {key}={value!r} must be a finite number in (0, {MAX_WEIGHT:g}]"
                )
        if self.varying is not None and self.varying not in self.weight_names:
            raise ValueError(
                f"{self._who}: varying={self.varying!r} is not a weight; choose one of {list(self.weight_names)}"
            )

    @property
    def weight_names(self) -> tuple[str, ...]:
        """Names of the q cost weights, one per feature (default: the state then input names)."""
        return tuple(self.weights) if self.weights else self.plant.state_names + self.plant.input_names

    @property
    def q(self) -> int:
        return len(self.weight_names)

    def features(self, x: ca.SX, u: ca.SX) -> ca.SX:
        """Cost features phi(x, u) (q,); default: squares of every state then every input."""
        return ca.vertcat(x, u) ** 2

    def true_theta(self, profile: Callable[[np.ndarray], np.ndarray] | None, t: Any) -> np.ndarray:
        """True Theta(t) (len(t), q): the constant weights, with ``varying`` replaced by profile(t) (a
        vector profile: the weights it names replaced, :func:`iocbench.profile.vector_theta`)."""
        t = np.asarray(t, dtype=float).reshape(-1)
        missing = [w for w in self.weight_names if w not in self.weights]
        if missing:
            raise ValueError(f"{self._who}: no true weight for {missing} (class attribute weights)")
        base = np.array([self.weights[w] for w in self.weight_names], dtype=float)
        theta = np.tile(base, (t.size, 1))
        if is_vector(profile):  # several weights at once (iocbench.profile.VectorProfile)
            return vector_theta(profile, self.weight_names, theta, t, getattr(self, "name", None) or "")
        if profile is not None and not getattr(profile, "constant", False) and self.varying is not None:
            name = getattr(profile, "name", None) or getattr(profile, "__name__", repr(profile))
            try:  # a plugin's profile: any failure, a wrong signature or shape, is one line naming it
                raw = np.asarray(profile(t))
                if np.iscomplexobj(raw) or raw.dtype == object:
                    raise TypeError(f"returned {raw.dtype} values, not real numbers")
                values = np.broadcast_to(raw.astype(float), t.shape)
            except Exception as exc:  # noqa: BLE001
                raise ValueError(
                    f"profile {name!r} failed on t ({t.size} times): {type(exc).__name__}: {exc}; a profile maps "
                    "an array of times [s] to the weight at those times"
                ) from None
            if not np.all(np.isfinite(values)):
                raise ValueError(f"profile {name!r} gave non-finite weights on t")
            theta[:, self.weight_names.index(self.varying)] = values
        return theta


@dataclass(frozen=True)
class DataDefaults:
    """What the data generator uses for a system unless told otherwise.

    x0_low, x0_high: the initial-state range (n,) of demonstrations (x0 ~ Uniform); Ts: sampling time [s]
    and N: horizon [steps] of ``iocbench demos`` when its ``--Ts`` / ``--N`` are not given (also the
    step and the length of ``check_system``'s roll-out). Checked by ``iocbench.checks.check_system``.
    """

    x0_low: tuple[float, ...] = ()
    x0_high: tuple[float, ...] = ()
    Ts: float = 0.1
    N: int = 60
