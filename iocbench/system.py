"""The system contract: a model (dynamics, features, constraints, true weights), no solvers.

A system is a class with class attributes describing it and methods returning CasADi expressions.
Subclass :class:`System`, put the file in ``systems/`` (found by discovery) or anywhere and refer to
it as ``path/to/file.py:ClassName``.

Shapes: state x (n,), input u (m,), features phi(x, u) (q,), constraints g(x, u) (P,) with g <= 0.
Units are SI; time in seconds. A system whose states lie on a manifold (a unit quaternion) maps observed
(noisy) states back onto it with :meth:`System.project_observed`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, ClassVar

import casadi as ca
import numpy as np

from iocbench.pluginspec import plugin_spec
from iocbench.profile import is_vector, vector_theta

#: largest magnitude of a physical parameter (SI units); beyond it the dynamics overflow in float64
MAX_PARAMETER = 1e9
#: smallest value of a ``positive`` parameter (a mass, a length, an inertia)
MIN_POSITIVE = 1e-9
#: largest true weight (a weight error relative to 1e300 is not a number)
MAX_WEIGHT = 1e9


class System:
    """Base class of every system. Physical parameters are constructor keyword arguments.

    Class attributes a subclass sets:

    - name: registry name (str)
    - state_names, state_units, input_names, input_units: tuples of str
    - parameters: dict of physical parameter defaults {name: value}; documented in the docstring
    - weights: true constant weights {weight_name: value} (paper Table "Cost parameters");
      the time-varying one holds its nominal value, used by profile ``constant``
    - varying: name of the time-varying weight
    - x0_low, x0_high: default initial-state range (n,) for demonstrations
    - u_low, u_high: input boxes (m,) or None (default: unconstrained); -inf/inf entries are free
    - discretization: "rk4" (default) or "euler"; ignored if ``discrete`` is overridden
    - positive: names of parameters that must be > 0 (masses, lengths, inertias)

    Validated at construction, each failure one line naming the system, the field and the value: every
    parameter finite with magnitude at most :data:`MAX_PARAMETER`, a ``positive`` one at least
    :data:`MIN_POSITIVE` (a zero, subnormal or overflowing mass or length makes the dynamics non-finite
    and a solver loop on NaN); every true weight finite, > 0 and at most :data:`MAX_WEIGHT`; state and
    input names unique; ``varying`` None or one of the weight names.
    """

    name: ClassVar[str] = "system"
    state_names: ClassVar[tuple[str, ...]] = ()
    state_units: ClassVar[tuple[str, ...]] = ()
    input_names: ClassVar[tuple[str, ...]] = ()
    input_units: ClassVar[tuple[str, ...]] = ()
    parameters: ClassVar[dict[str, float]] = {}
    weights: ClassVar[dict[str, float]] = {}
    varying: ClassVar[str | None] = None
    x0_low: ClassVar[tuple[float, ...]] = ()
    x0_high: ClassVar[tuple[float, ...]] = ()
    u_low: ClassVar[tuple[float, ...] | None] = None
    u_high: ClassVar[tuple[float, ...] | None] = None
    discretization: ClassVar[str] = "rk4"
    positive: ClassVar[tuple[str, ...]] = ()  # parameters that must be > 0 (a mass, a length)

    def __init__(self, **params: Any) -> None:
        unknown = sorted(set(params) - set(self.parameters) - {"u_low", "u_high", "discretization"})
        if unknown:
            raise ValueError(
                f"system {self.name!r}: unknown parameter(s) {unknown}; "
                f"known: {sorted(self.parameters)} plus u_low, u_high, discretization"
            )
        self.params = {**self.parameters, **{k: v for k, v in params.items() if k in self.parameters}}
        for key, value in self.params.items():
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
                raise ValueError(f"system {self.name!r}: parameter {key}={value!r} must be a finite number")
            if key in self.positive and not value >= MIN_POSITIVE:
                why = f"must be > 0 (at least {MIN_POSITIVE:g})"
                raise ValueError(f"system {self.name!r}: parameter {key}={value!r} {why}")
            if abs(value) > MAX_PARAMETER:
                raise ValueError(f"system {self.name!r}: parameter {key}={value!r} exceeds the limit {MAX_PARAMETER:g}")
        self._check_contract()
        self.u_low_ = self._box(params.get("u_low", self.u_low), -np.inf, "u_low")
        self.u_high_ = self._box(params.get("u_high", self.u_high), np.inf, "u_high")
        if np.any(self.u_low_ >= self.u_high_):
            raise ValueError(
                f"system {self.name!r}: u_low must be below u_high, got "
                f"{self.u_low_.tolist()} and {self.u_high_.tolist()}"
            )
        self.discretization_ = params.get("discretization", self.discretization)
        if self.discretization_ not in ("rk4", "euler"):
            raise ValueError(f"system {self.name!r}: discretization={self.discretization_!r}; choose 'rk4' or 'euler'")

    def _check_contract(self) -> None:
        """The class attributes: unique names, true weights finite and positive, ``varying`` a weight."""
        for label, names in (("state_names", self.state_names), ("input_names", self.input_names)):
            dup = sorted({v for v in names if list(names).count(v) > 1})
            if dup:
                raise ValueError(f"system {self.name!r}: {label} repeats {dup}; every name must be unique")
        for key, value in self.weights.items():
            ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
            if not ok or not 0 < value <= MAX_WEIGHT:
                raise ValueError(
                    f"system {self.name!r}: true weight {key}={value!r} must be a finite number in (0, {MAX_WEIGHT:g}]"
                )
        if self.varying is not None and self.varying not in self.weight_names:
            raise ValueError(
                f"system {self.name!r}: varying={self.varying!r} is not a weight; "
                f"choose one of {list(self.weight_names)}"
            )

    def _box(self, value: Any, default: float, label: str) -> np.ndarray:
        if value is None:
            return np.full(self.m, default)
        arr = np.asarray(value, dtype=float).reshape(-1)
        if arr.shape != (self.m,):
            raise ValueError(f"system {self.name!r}: {label} needs {self.m} entries, got {arr.shape[0]}")
        return arr

    # ---- sizes and names -------------------------------------------------------------
    @property
    def n(self) -> int:
        return len(self.state_names)

    @property
    def m(self) -> int:
        return len(self.input_names)

    @property
    def weight_names(self) -> tuple[str, ...]:
        """Names of the q cost weights, one per feature (default: the state then input names)."""
        return tuple(self.weights) if self.weights else self.state_names + self.input_names

    @property
    def q(self) -> int:
        return len(self.weight_names)

    # ---- the model ---------------------------------------------------------------------
    def dynamics(self, x: ca.SX, u: ca.SX) -> ca.SX:
        """Continuous dynamics x_dot = f_c(x, u) as a CasADi expression (n,)."""
        raise NotImplementedError(f"system {self.name!r} defines neither dynamics nor discrete")

    def discrete(self, x: ca.SX, u: ca.SX, Ts: float) -> ca.SX:
        """Discrete map x_{k+1} = f(x_k, u_k) at sampling time Ts [s].

        Default: one explicit RK4 (or Euler) step of :meth:`dynamics`. Override to give a
        discrete-time system directly.
        """

        def f(x: ca.SX, u: ca.SX) -> ca.SX:
            out = self.dynamics(x, u)
            if not isinstance(out, (ca.SX, ca.MX, ca.DM, np.ndarray)):
                raise ValueError(
                    f"system {self.name!r}: dynamics(x, u) returned {type(out).__name__}, expected a CasADi "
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

    def features(self, x: ca.SX, u: ca.SX) -> ca.SX:
        """Cost features phi(x, u) (q,); default: squares of every state then every input."""
        return ca.vertcat(x, u) ** 2

    def constraints(self, x: ca.SX, u: ca.SX) -> ca.SX:
        """Known inequality constraints g(x, u) <= 0 (P,); default: the finite input boxes."""
        rows = [u[j] - self.u_high_[j] for j in range(self.m) if np.isfinite(self.u_high_[j])]
        rows += [self.u_low_[j] - u[j] for j in range(self.m) if np.isfinite(self.u_low_[j])]
        return ca.vertcat(*rows) if rows else ca.SX(0, 1)

    def project_observed(self, x: np.ndarray) -> np.ndarray:
        """Observed states x (..., n) mapped onto the system's state manifold: an array of the same shape.

        Default: x unchanged (every state vector is a state). A system whose reachable states satisfy an
        identity (the unit norm of a quaternion) overrides it with a projection onto that set, so that a
        forward problem between observed endpoints is feasible. Applied to demonstrations after the
        observation noise is added (:func:`iocbench.core.generate.generate_demo_pair`), so every method and
        every score see observed states on the manifold. Contract (``iocbench.checks.check_system``): numpy
        in, numpy out, any leading shape kept, x not modified, idempotent (projecting twice = once).
        """
        return x

    # ---- the truth ---------------------------------------------------------------------
    def true_theta(self, profile: Callable[[np.ndarray], np.ndarray] | None, t: Any) -> np.ndarray:
        """True Theta(t) (len(t), q): the constant weights, with ``varying`` replaced by profile(t) (a
        vector profile: the weights it names replaced, :func:`iocbench.profile.vector_theta`)."""
        t = np.asarray(t, dtype=float).reshape(-1)
        missing = [w for w in self.weight_names if w not in self.weights]
        if missing:
            raise ValueError(f"system {self.name!r}: no true weight for {missing} (class attribute weights)")
        base = np.array([self.weights[w] for w in self.weight_names], dtype=float)
        theta = np.tile(base, (t.size, 1))
        if is_vector(profile):  # several weights at once (iocbench.profile.VectorProfile)
            return vector_theta(profile, self.weight_names, theta, t, self.name)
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
