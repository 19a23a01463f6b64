"""The profile contract: the true time-varying weights Theta(t) for synthetic demonstrations.

A profile is a :class:`Profile` instance (usually made with the :func:`profile` decorator) at module
level of a file in ``systems/profiles/`` (one file per family), an entry point of group
``iocbench.profiles``, or ``file.py:name`` (a Profile or any plain callable of t). Two kinds:

- scalar (:class:`Profile`): ``theta(t)``, t in seconds (numpy array, any shape), returns the values
  of the system's one ``varying`` weight, of the same shape; the system's other weights stay at
  their constant true values. The profile ``constant`` keeps the system's nominal weight (its
  ``constant`` attribute is True and it is never called).
- vector (:class:`VectorProfile`, attribute ``vector = True``): a function of t returning every
  weight it drives: on t (T,) [s] an array (T, k), on a scalar t an array (k,). ``weights`` names the
  k weights (its columns, in order); ``weights = None`` means every weight of the system, in the
  system's ``weight_names`` order (k = q). Weights it does not name keep their constant true values.
  Units: each column in its weight's unit (the system's, 1 / feature unit).

:func:`vector_theta` is the one place a vector profile meets a system: it checks the names, the shape
(T, k), real and finite values >= 0, each failure one line naming the profile, the key and the value.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

#: theta(t): times (any shape) [s] -> weight values of the same shape
WeightFn = Callable[[np.ndarray], np.ndarray]
#: a vector profile's function: times (T,) [s] -> weights (T, k)
VectorFn = Callable[[np.ndarray], np.ndarray]


class Profile:
    """A named, documented weight profile theta(t); callable on numpy arrays of times [s]."""

    vector = False

    def __init__(self, name: str, fn: WeightFn | None, formula: str, doc: str = "", **attrs: Any) -> None:
        self.name, self.fn, self.formula = name, fn, formula
        self.__doc__ = doc or formula
        self.constant = fn is None
        for key, value in attrs.items():
            setattr(self, key, value)

    def __call__(self, t: Any) -> np.ndarray:
        if self.fn is None:
            raise ValueError(f"profile {self.name!r} is the system's constant nominal weight; it has no formula of t")
        return self.fn(np.asarray(t, dtype=float))

    def __repr__(self) -> str:
        return f"Profile({self.name!r}: {self.formula})"


class VectorProfile(Profile):
    """A profile of several weights at once: ``fn(t)`` maps t (T,) [s] to the weights (T, k) of
    ``weights`` (None: every weight of the system, (T, q)); calling the profile on a scalar t gives (k,).

    Construction checks ``fn`` is callable and ``weights`` None or a non-empty tuple of unique names
    (ValueError naming the profile, the key and the value)."""

    vector = True

    def __init__(
        self,
        name: str,
        fn: VectorFn,
        formula: str,
        weights: Sequence[str] | None = None,
        doc: str = "",
        **attrs: Any,
    ) -> None:
        if not callable(fn):
            raise ValueError(f"profile {name!r}: key 'fn': value {fn!r}: must be a callable of t")
        if weights is not None:
            if isinstance(weights, str) or not isinstance(weights, Sequence) or not weights:
                why = "must be a non-empty list of names"
                raise ValueError(f"profile {name!r}: key 'weights': value {weights!r}: {why}")
            for w in weights:
                if not isinstance(w, str) or not w:
                    why = "a weight name is a non-empty string"
                    raise ValueError(f"profile {name!r}: key 'weights': value {w!r}: {why}")
            if len(set(weights)) != len(weights):
                raise ValueError(f"profile {name!r}: key 'weights': value {list(weights)!r}: a weight is named twice")
            weights = tuple(weights)
        super().__init__(name, fn, formula, doc, **attrs)
        self.weights = weights

    def __call__(self, t: Any) -> np.ndarray:
        fn = self.fn
        assert fn is not None  # checked callable at construction
        t = np.asarray(t, dtype=float)
        if t.ndim == 0:
            return np.asarray(fn(t.reshape(1)))[0]
        return fn(t)

    def __repr__(self) -> str:
        return f"VectorProfile({self.name!r}: {self.formula})"


def profile(formula: str, name: str | None = None, **attrs: Any) -> Callable[[WeightFn], Profile]:
    """Decorator: turn ``def theta_m1(t): ...`` into a registered :class:`Profile` named after it."""

    def wrap(fn: WeightFn) -> Profile:
        return Profile(name or fn.__name__, fn, formula, (fn.__doc__ or "").strip(), **attrs)

    return wrap


def vector_profile(
    formula: str, weights: Sequence[str] | None = None, name: str | None = None, **attrs: Any
) -> Callable[[VectorFn], VectorProfile]:
    """Decorator: turn ``def phases(t): ... return (T, k) array`` into a :class:`VectorProfile`."""

    def wrap(fn: VectorFn) -> VectorProfile:
        return VectorProfile(name or fn.__name__, fn, formula, weights, (fn.__doc__ or "").strip(), **attrs)

    return wrap


def is_vector(p: Any) -> bool:
    """True for a vector profile (a :class:`VectorProfile`, or any callable with ``vector = True``)."""
    return bool(getattr(p, "vector", False)) and not getattr(p, "constant", False)


def as_callable(p: Profile | WeightFn | None) -> WeightFn | None:
    """What the math layer takes: None for the constant profile, else a callable of t."""
    if p is None or (isinstance(p, Profile) and p.constant):
        return None
    return p


def profile_name(p: Any) -> str:
    """The name a message shows for profile ``p``."""
    return str(getattr(p, "name", None) or getattr(p, "__name__", None) or repr(p))


def vector_theta(p: Any, weight_names: Sequence[str], base: np.ndarray, t: np.ndarray, system: str = "") -> np.ndarray:
    """Theta(t) (T, q): ``base`` (T, q), the system's constant true weights on t (T,) [s], with the
    columns of vector profile ``p`` replaced by its values; ValueError (one line naming the profile, the
    key and the value) on unknown weight names, a failing call, a shape other than (T, k), complex,
    non-finite or negative weights."""
    name, where = profile_name(p), f" of system {system!r}" if system else ""
    names = list(weight_names)
    chosen = getattr(p, "weights", None)
    chosen = names if chosen is None else list(chosen)
    for w in chosen:
        if w not in names:
            raise ValueError(f"profile {name!r}: key 'weights': value {w!r}: not a weight{where}; its weights: {names}")
    k, T = len(chosen), t.size
    try:
        raw = np.asarray(p(t))
    except Exception as exc:  # noqa: BLE001 - a plugin's profile may raise anything: one line naming it
        raise ValueError(
            f"profile {name!r} failed on t ({T} times): {type(exc).__name__}: {exc}; a vector profile maps "
            f"times (T,) [s] to the weights (T, {k})"
        ) from None
    if np.iscomplexobj(raw) or raw.dtype == object or not np.issubdtype(raw.dtype, np.number):
        raise ValueError(f"profile {name!r}: returned {raw.dtype} values, not real numbers")
    if raw.shape != (T, k):
        raise ValueError(
            f"profile {name!r}: returned shape {raw.shape} on t of {T} times; a vector profile over the weights "
            f"{chosen} returns ({T}, {k})"
        )
    values = raw.astype(float)
    bad = ~np.isfinite(values) | (values < 0)
    if bad.any():
        i, j = (int(a[0]) for a in np.nonzero(bad))
        why = "non-finite" if not np.isfinite(values[i, j]) else "negative"
        raise ValueError(
            f"profile {name!r}: weight {chosen[j]!r} = {float(values[i, j])!r} at t = {float(t[i]):g} s is {why}; "
            "weights are finite and >= 0"
        )
    theta = np.array(base, dtype=float, copy=True)
    theta[:, [names.index(w) for w in chosen]] = values
    return theta
