"""The method contract (benchopt-style plugin, scikit-learn estimator conventions).

A method is a class in ``methods/`` (or ``file.py:ClassName``) subclassing :class:`Method`:
    name        registry name
    parameters  dict of hyperparameter defaults (the grid a study overrides)
    extension   how theta(t) is defined away from the training instants (a sentence)
    __init__(**hyperparameters)  validation only (``_validate``), no work
    skip(problem) -> (bool, reason)
    fit(problem) -> self; fitted state ends in "_" and ``theta_t_`` (training instants),
        ``theta_`` (Theta_hat there, (len, q)) and ``diagnostics_`` (status, iterations, objective, wall_s)
    theta(t) -> (len(t), q) Theta_hat at any times t [s]
    get_state() / set_state(dict): the model-specific JSON fields (frequencies, A, windows...)

Estimates serialise to JSON (``Method.to_json`` / :func:`load_estimate`).
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np


@dataclass(frozen=True)
class Normalization:
    """Fixes the scale of Theta (not identifiable): weight ``weight`` equals ``value`` at all t.

    This is the paper's ``A(:,1) = v_alpha*`` with v_alpha = [value, 0, ..., 0].
    """

    weight: str
    value: float

    @classmethod
    def default(cls, system) -> Normalization:
        """The first weight that is not time-varying, at its true value."""
        name = next(w for w in system.weight_names if w != system.varying)
        return cls(name, float(system.weights.get(name, 1.0)))

    @classmethod
    def parse(cls, text: str) -> Normalization:
        """Parse ``WEIGHT=VALUE``."""
        name, sep, value = text.partition("=")
        try:
            return cls(name.strip(), float(value)) if sep else cls(name, float("nan"))
        except ValueError:
            raise ValueError(f"--normalize {text!r}: expected WEIGHT=VALUE with a number") from None


@dataclass
class Problem:
    """What ``fit`` gets: the system, training demos with their KKT structure, the normalisation,
    and optional validation demos (model selection, e.g. TTD-IOC's beta line search)."""

    system: Any
    train: Any  # Demonstrations
    kkt: Any  # KKTStructure of ``train``
    normalization: Normalization
    val: Any = None  # Demonstrations or None

    def __post_init__(self):
        if self.normalization.weight not in self.system.weight_names:
            raise ValueError(
                f"normalization weight {self.normalization.weight!r} is not a weight of "
                f"{self.system.name!r}: {list(self.system.weight_names)}"
            )
        if not np.isfinite(self.normalization.value) or self.normalization.value <= 0:
            raise ValueError(f"normalization value {self.normalization.value!r} must be a positive number")

    @classmethod
    def build(cls, system, train, val=None, normalization=None) -> Problem:
        from iocbench.kkt import build_kkt

        return cls(system, train, build_kkt(system, train), normalization or Normalization.default(system), val)

    @property
    def norm_index(self) -> int:
        return self.system.weight_names.index(self.normalization.weight)

    def validation_error(self, theta_fn) -> float:
        """Paper eq. validationerror of ``theta_fn`` (t -> (len(t), q)) on the validation demos."""
        if self.val is None:
            raise ValueError("this method needs validation demonstrations (--val)")
        from iocbench.metrics import validation_error

        return validation_error(self.system, self.val, theta_fn)


class Method:
    name: ClassVar[str] = ""
    parameters: ClassVar[dict[str, Any]] = {}
    extension: ClassVar[str] = "theta(t) is defined for all t"

    def __init__(self, **params: Any):
        unknown = sorted(set(params) - set(self.parameters))
        if unknown:
            raise ValueError(f"method {self.name!r}: unknown parameter(s) {unknown}; known: {sorted(self.parameters)}")
        merged = {**self.parameters, **params}
        self._validate(merged)
        self.params = merged

    # -- to override -------------------------------------------------------------------
    def _validate(self, p: dict) -> None:
        """Raise ValueError naming the parameter and value for invalid hyperparameters."""

    def skip(self, problem: Problem) -> tuple[bool, str]:
        return False, ""

    def fit(self, problem: Problem) -> Method:
        raise NotImplementedError

    def theta(self, t) -> np.ndarray:
        raise NotImplementedError

    def get_state(self) -> dict:
        """Model-specific fitted fields (JSON-able)."""
        return {}

    def set_state(self, state: dict) -> None:
        """Restore the fitted fields written by :meth:`get_state`."""

    # -- shared ------------------------------------------------------------------------
    def _finish(self, problem: Problem, start: float, **diagnostics) -> Method:
        """Record the common fitted state at the end of ``fit``."""
        self.weight_names_ = tuple(problem.system.weight_names)
        self.system_ = problem.system.describe()
        self.normalization_ = problem.normalization
        self.theta_t_ = np.unique(problem.train.t[:, :-1].ravel())
        self.diagnostics_ = {
            "status": "ok",
            "iterations": None,
            "objective": None,
            **diagnostics,
            "wall_s": time.perf_counter() - start,
        }
        self.theta_ = self.theta(self.theta_t_)
        from iocbench.provenance import provenance

        self.provenance_ = {k.removeprefix("prov_"): v for k, v in provenance().items()}
        return self

    def to_dict(self) -> dict:
        if not hasattr(self, "diagnostics_"):
            raise RuntimeError(f"method {self.name!r} is not fitted")
        return {
            "format": "iocbench-estimate/1",
            "method": self.name,
            "method_class": class_spec(type(self)),
            "parameters": _jsonable(self.params),
            "system": _box_nulls(_jsonable(self.system_)),
            "weight_names": list(self.weight_names_),
            "normalization": asdict(self.normalization_),
            "extension": self.extension,
            "t": self.theta_t_.tolist(),
            "theta": self.theta_.tolist(),
            "model": _jsonable(self.get_state()),
            "diagnostics": _jsonable(self.diagnostics_),
            "provenance": _jsonable(getattr(self, "provenance_", None)),  # where and with what it was fitted
        }

    def to_json(self, path) -> None:
        """Write the estimate atomically (temp file + rename)."""
        write_text_atomic(path, json.dumps(self.to_dict(), indent=1))


def class_spec(cls: type) -> str:
    """``module:Class``, or ``/abs/path/file.py:Class`` for a class loaded from a file by path
    (its generated module name would not import in another process)."""
    module = sys.modules.get(cls.__module__)
    if cls.__module__.startswith("iocbench_user_") and getattr(module, "__file__", None):
        return f"{module.__file__}:{cls.__qualname__}"
    return f"{cls.__module__}:{cls.__qualname__}"


def write_text_atomic(path, text: str) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    with os.fdopen(fd, "w") as f:
        f.write(text)
    os.replace(tmp, path)


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def _box_nulls(desc: dict) -> dict:
    """Unbounded input-box entries as null (standard JSON has no Infinity); see system_from_description."""
    out = dict(desc)
    for key in ("u_low", "u_high"):
        if key in out and out[key] is not None:
            out[key] = [None if v is None or not np.isfinite(v) else v for v in out[key]]
    return out


def estimate_from_dict(d: dict) -> Method:
    """Rebuild a fitted method from :meth:`Method.to_dict` output."""
    from iocbench import plugins

    if d.get("format") != "iocbench-estimate/1":
        raise ValueError(f"not an iocbench estimate (format={d.get('format')!r})")
    try:
        cls = plugins.method_class(d["method"])
    except ValueError:
        try:
            cls = plugins.load_object(d["method_class"])
        except ImportError as exc:
            raise ValueError(
                f"estimate's method {d['method']!r} ({d['method_class']!r}) cannot be loaded: {exc}"
            ) from None
    est = cls(**d["parameters"])
    est.set_state(d["model"])
    est.weight_names_ = tuple(d["weight_names"])
    est.system_ = d["system"]
    est.normalization_ = Normalization(**d["normalization"])
    est.theta_t_ = np.asarray(d["t"], dtype=float)
    est.theta_ = np.asarray(d["theta"], dtype=float)
    est.diagnostics_ = d["diagnostics"]
    est.provenance_ = d.get("provenance")
    return est


def load_estimate(path) -> Method:
    """Load an estimate JSON written by ``iocbench fit`` / :meth:`Method.to_json`."""
    path = Path(path)
    try:
        d = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: cannot read estimate: {exc}") from None
    return estimate_from_dict(d)


def system_from_description(desc: dict):
    """Rebuild the configured system of an estimate from its ``System.describe()`` dict.

    The class comes from the registry when the name and class path match, else from the stored
    ``module.Class`` path; parameters, input boxes and discretization are restored. ValueError when
    the class cannot be found (e.g. a system loaded from a file: pass it explicitly instead).
    """
    from iocbench import plugins

    path = str(desc.get("class", ""))
    cls = plugins.systems().get(desc.get("name"))
    if cls is None or f"{cls.__module__}.{cls.__qualname__}" != path:
        module, _, qual = path.rpartition(".")
        try:
            cls = plugins.load_object(f"{module}:{qual}")
        except (ImportError, ValueError) as exc:
            raise ValueError(
                f"estimate's system {desc.get('name')!r} (class {path!r}) cannot be "
                f"rebuilt ({exc}); give the system explicitly"
            ) from None
    kwargs = dict(desc.get("parameters", {}))
    kwargs.update({k: desc[k] for k in ("u_low", "u_high", "discretization") if k in desc})
    for key, free in (("u_low", -np.inf), ("u_high", np.inf)):  # null = unbounded entry
        if kwargs.get(key) is not None:
            kwargs[key] = [free if v is None else v for v in kwargs[key]]
    return cls(**kwargs)
