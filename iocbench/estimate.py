"""The estimate file format (``iocbench-estimate/1``, JSON): write, read and rebuild a fitted method.

Fields: format, method (registry name), method_class (``module:Class`` or ``/path/file.py:Class``),
parameters, system (``System.describe()``, with the defining file and its sha256 for a system
loaded by path), weight_names, normalization, extension, t (training instants [s]), theta
(Theta_hat there, (len(t), q)), model (the method's ``get_state()``), diagnostics, provenance, and
uncertainty (the method's ``uncertainty_``, :mod:`iocbench.core.uncertainty`: standard errors of the weights,
or null when the method gives none).

Loading runs no code from the file: the method and the system are taken from the registry by name.
A plugin loaded by path (a ``.py`` file the estimate names) is imported only when the caller allows it
(``allow_path_plugins=True``, the CLI's ``--allow-path-plugins``), and then only after its syntax tree
shows a subclass of the method / system base class. Any other class path is refused.
"""

from __future__ import annotations

import hashlib
import json
import math
import warnings
from dataclasses import asdict
from pathlib import Path
from typing import TypeGuard

import numpy as np

from iocbench import plugins
from iocbench.atomic import write_text_atomic
from iocbench.core.problem import Normalization
from iocbench.method import Method
from iocbench.plugins.source import contract_refusal

FORMAT = "iocbench-estimate/1"
REQUIRED = ("method", "parameters", "system", "weight_names", "normalization", "t", "theta", "model", "diagnostics")


class EstimateError(ValueError):
    """An estimate file that cannot be read or trusted; the message names the file and the field."""


def jsonable(obj):
    """``obj`` with numpy arrays/scalars and tuples turned into JSON types (dict keys as str)."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def _box_nulls(desc: dict) -> dict:
    """Unbounded input-box entries as null (standard JSON has no Infinity); see :func:`system_from_description`."""
    out = dict(desc)
    for key in ("u_low", "u_high"):
        if key in out and out[key] is not None:
            out[key] = [None if v is None or not np.isfinite(v) else v for v in out[key]]
    return out


def _file_sha256(path) -> str | None:
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return None


def _system_record(method: Method) -> dict:
    desc = _box_nulls(jsonable(method.system_))
    spec = desc.get("class_spec") or ""
    where = spec.rpartition(":")[0]
    if where.endswith(".py") and "file_sha256" not in desc:
        desc["file_sha256"] = _file_sha256(where)
    return desc


def to_dict(method: Method) -> dict:
    """A fitted method as the JSON-able estimate dict."""
    if not hasattr(method, "diagnostics_"):
        raise RuntimeError(f"method {method.name!r} is not fitted")
    return {
        "format": FORMAT,
        "method": method.name,
        "method_class": plugins.plugin_spec(type(method)),
        "parameters": jsonable(method.params),
        "system": _system_record(method),
        "weight_names": list(method.weight_names_),
        "normalization": asdict(method.normalization_),
        "extension": method.extension,
        "t": method.theta_t_.tolist(),
        "theta": method.theta_.tolist(),
        "model": jsonable(method.get_state()),
        "diagnostics": jsonable(method.diagnostics_),
        "provenance": jsonable(getattr(method, "provenance_", None)),
        "uncertainty": _uncertainty_record(method),
    }


def _uncertainty_record(method: Method):
    """The method's ``uncertainty_`` as JSON (non-finite numbers as null), or None."""
    unc = getattr(method, "uncertainty_", None)
    if unc is None:
        return None

    def clean(v):
        if isinstance(v, float) and not math.isfinite(v):
            return None
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items() if k != "cov"}
        if isinstance(v, list):
            return [clean(x) for x in v]
        return v

    return clean(jsonable(unc))


def check_finite(method: Method) -> None:
    """ValueError naming the method unless Theta_hat and the objective are finite (a failed fit)."""
    theta = np.asarray(getattr(method, "theta_", np.nan), dtype=float)
    obj = (getattr(method, "diagnostics_", {}) or {}).get("objective")
    if theta.size == 0 or not np.all(np.isfinite(theta)):
        raise ValueError(f"method {method.name!r} returned a non-finite Theta_hat: the fit failed")
    if isinstance(obj, (int, float)) and not math.isfinite(obj):
        raise ValueError(f"method {method.name!r} returned a non-finite objective ({obj}): the fit failed")


def verified_text(method: Method, source: str = "estimate") -> str:
    """The estimate's JSON text, once it reads back as ``iocbench score`` will read it: strict JSON
    (no NaN, Infinity or non-JSON state), rebuilt by :func:`from_dict` with the method's own class
    (``set_state`` of ``get_state``), and the rebuilt theta(t) at the training instants finite and of
    shape (len(t), q). EstimateError naming what fails otherwise (so nothing unreadable is written)."""
    try:
        text = json.dumps(to_dict(method), indent=1, allow_nan=False)
    except Exception as exc:  # noqa: BLE001 - a plugin's theta_ / get_state may be of any type
        raise EstimateError(
            f"{source}: method {method.name!r} gave an estimate that is not strict JSON: {exc}"
        ) from None
    try:
        back = from_dict(json.loads(text), source, cls=type(method))
    except EstimateError:
        raise
    except Exception as exc:  # noqa: BLE001 - a plugin's set_state may raise anything
        raise EstimateError(f"{source}: the estimate does not read back: {type(exc).__name__}: {exc}") from None
    try:
        theta = np.asarray(back.theta(back.theta_t_), dtype=float)
    except Exception as exc:  # noqa: BLE001 - a plugin's theta(t) may raise anything
        raise EstimateError(f"{source}: the rebuilt estimate's theta(t) fails: {type(exc).__name__}: {exc}") from None
    want = (back.theta_t_.size, len(back.weight_names_))
    if theta.shape != want or not np.all(np.isfinite(theta)):
        raise EstimateError(
            f"{source}: the rebuilt estimate's theta(t) has shape {theta.shape} (expected {want}) or non-finite values"
        )
    return text


def save(method: Method, path) -> Path:
    """Write the estimate atomically, after :func:`verified_text` (it reads back); returns the path."""
    return write_text_atomic(path, verified_text(method, str(path)))


#: the option that lets an estimate's path plugin be imported (named in the refusal)
ALLOW_FLAG = "--allow-path-plugins (allow_path_plugins=True in Python)"


def _check_path_plugin(spec: str, kind: str, field: str, source: str, allow: bool, hint: str = "") -> None:
    """EstimateError unless the caller allows path plugins and ``spec``'s source defines a ``kind``
    subclass (read as a syntax tree: nothing of the file runs before both hold)."""
    if not allow:
        raise EstimateError(
            f"{source}: field {field!r}: {spec!r} is a plugin file, whose code would run on import; "
            f"not importing it without {ALLOW_FLAG}{hint}"
        )
    why = contract_refusal(spec, kind)
    if why:
        raise EstimateError(f"{source}: field {field!r}: {spec!r}: {why}; refusing to import it{hint}")


def _std_problem(std, label: str, size: int | None, nested: bool = False) -> str | None:
    """Why ``std`` is no list of standard errors (numbers >= 0 or null: infinite) of length ``size``;
    ``nested``: entries may be such lists too (a band's (T, q) rows)."""
    if not isinstance(std, list):
        return f"{label} must be a list"
    for v in std:
        if nested and isinstance(v, list):
            why = _std_problem(v, label, None)
            if why:
                return why
        elif v is not None and (not isinstance(v, (int, float)) or isinstance(v, bool) or not v >= 0):
            return f"{label} entry {v!r} must be a number >= 0 or null"
    if size is not None and len(std) != size:
        return f"{label} has {len(std)} entries, expected {size}"
    return None


def _uncertainty_problem(unc) -> str | None:
    """Why the ``uncertainty`` record (:func:`iocbench.core.uncertainty.record`) is malformed, or None."""
    if unc is None:
        return None
    names = unc.get("names")
    if names is not None and not (isinstance(names, list) and all(isinstance(n, str) for n in names)):
        return f"'names' {names!r} must be a list of strings"
    if unc.get("std") is not None:
        why = _std_problem(unc["std"], "'std'", len(names) if names is not None else None)
        if why:
            return why
    for key in ("noise_std", "dof"):
        v = unc.get(key)
        if v is not None and (not isinstance(v, (int, float)) or isinstance(v, bool) or not v >= 0):
            return f"{key!r} {v!r} must be a number >= 0 or null"
    if unc.get("dof") is not None and not isinstance(unc["dof"], int):
        return f"'dof' {unc['dof']!r} must be an integer"
    if unc.get("kind") is not None and not isinstance(unc["kind"], str):
        return f"'kind' {unc['kind']!r} must be a string"
    band = unc.get("band")
    if band is not None:
        if not isinstance(band, dict) or not isinstance(band.get("t"), list):
            return "'band' must be an object with lists 't' and 'std'"
        return _std_problem(band.get("std"), "'band.std'", len(band["t"]), nested=True)
    return None


def _path_spec(spec) -> TypeGuard[str]:
    return isinstance(spec, str) and spec.rpartition(":")[0].endswith(".py")


def _method_class(d: dict, source: str, allow: bool = False) -> type:
    name, spec = d.get("method"), d.get("method_class")
    if isinstance(name, str) and name in plugins.index("method"):
        return plugins.method_class(name)
    if _path_spec(spec):
        _check_path_plugin(spec, "method", "method_class", source, allow)
        try:  # a path plugin the user allowed (its code runs); checked to be a Method
            return plugins.method_class(spec)
        except ValueError as exc:
            raise EstimateError(f"{source}: field 'method_class': {exc}") from None
    raise EstimateError(
        f"{source}: method {name!r} is not registered and {spec!r} is not a path/to/file.py:Class plugin; "
        "refusing to import it"
    )


def from_dict(d: dict, source: str = "estimate", cls: type | None = None, allow_path_plugins: bool = False) -> Method:
    """Rebuild a fitted method from :func:`to_dict` output. EstimateError naming the field when it is
    malformed. ``cls``: the method class to rebuild with (the caller vouches for it), instead of the
    registered or path plugin the estimate names; ``allow_path_plugins``: import a ``file.py:Class``
    the estimate names (its code runs; refused otherwise)."""
    if not isinstance(d, dict) or d.get("format") != FORMAT:
        got = d.get("format") if isinstance(d, dict) else type(d).__name__
        raise EstimateError(f"{source}: not an iocbench estimate (format={got!r}, expected {FORMAT!r})")
    missing = [k for k in REQUIRED if k not in d]
    if missing:
        raise EstimateError(f"{source}: missing field(s) {missing}")
    if not isinstance(d["parameters"], dict) or not isinstance(d["model"], dict):
        raise EstimateError(f"{source}: fields 'parameters' and 'model' must be JSON objects")
    cls = cls or _method_class(d, source, allow_path_plugins)
    try:
        est = cls(**d["parameters"])
        est.set_state(d["model"])
        est.weight_names_ = tuple(str(w) for w in d["weight_names"])
        est.system_ = d["system"]
        est.normalization_ = Normalization(**d["normalization"])
        est.theta_t_ = np.asarray(d["t"], dtype=float).reshape(-1)
        est.theta_ = np.asarray(d["theta"], dtype=float)
    except (TypeError, ValueError, KeyError, IndexError, AttributeError) as exc:
        raise EstimateError(f"{source}: invalid estimate content: {type(exc).__name__}: {exc}") from None
    for key, arr in (("t", est.theta_t_), ("theta", est.theta_)):
        if not np.all(np.isfinite(arr)):
            raise EstimateError(f"{source}: field {key!r} has non-finite values")
    if est.theta_.shape != (est.theta_t_.size, len(est.weight_names_)):
        raise EstimateError(
            f"{source}: field 'theta' has shape {est.theta_.shape}, "
            f"expected ({est.theta_t_.size}, {len(est.weight_names_)})"
        )
    est.diagnostics_ = d["diagnostics"]
    est.provenance_ = d.get("provenance")
    unc = d.get("uncertainty")
    if unc is not None and (not isinstance(unc, dict) or not isinstance(unc.get("std"), (list, type(None)))):
        raise EstimateError(f"{source}: field 'uncertainty' must be an object with a 'std' list or null")
    why = _uncertainty_problem(unc)
    if why:
        raise EstimateError(f"{source}: field 'uncertainty': {why}")
    est.uncertainty_ = unc
    return est


def load(path, allow_path_plugins: bool = False) -> Method:
    """Load an estimate JSON written by ``iocbench fit`` / :func:`save` (a regular file of at most
    ``limits.MAX_ESTIMATE_BYTES``, strict JSON); ``allow_path_plugins`` as in :func:`from_dict`."""
    from iocbench.core import boundedread, limits

    path = Path(path)
    try:
        d = boundedread.read_json(path, limits.MAX_ESTIMATE_BYTES, "an estimate", EstimateError)
    except OSError as exc:
        raise EstimateError(f"{path}: cannot read estimate: {exc.strerror or exc}") from None
    return from_dict(d, str(path), allow_path_plugins=allow_path_plugins)


def system_from_description(desc: dict, source: str = "estimate", allow_path_plugins: bool = False):
    """Rebuild the configured system of an estimate from its ``System.describe()`` record.

    The class is the registered system of that name, or the ``.py`` file named in ``class_spec``
    (only with ``allow_path_plugins``, after its syntax tree shows a System subclass; a warning if its
    sha256 differs from the one stored); parameters, input boxes and discretisation
    are restored. EstimateError when the class cannot be found (pass the system explicitly then).
    """
    if not isinstance(desc, dict):
        raise EstimateError(f"{source}: field 'system' must be a JSON object")
    name, spec = desc.get("name"), str(desc.get("class_spec") or "")
    where = spec.rpartition(":")[0]
    if where.endswith(".py"):  # before anything else: an estimate's path plugin runs nothing unless allowed
        hint = " (or give the system explicitly)"
        _check_path_plugin(spec, "system", "system.class_spec", source, allow_path_plugins, hint)
    try:
        if where.endswith(".py"):
            stored, now = desc.get("file_sha256"), _file_sha256(where)
            if stored and now and stored != now:
                warnings.warn(f"{where} changed since the estimate was made (sha256 differs)", stacklevel=2)
            cls = plugins.system_class(spec)
        elif isinstance(name, str) and name in plugins.index("system"):
            cls = plugins.system_class(name)
        else:
            raise EstimateError(f"system {name!r} is not registered and has no file path")
    except ValueError as exc:
        raise EstimateError(
            f"{source}: the estimate's system cannot be rebuilt ({exc}); give the system explicitly"
        ) from None
    if not isinstance(desc.get("parameters", {}), dict):
        raise EstimateError(f"{source}: field 'system.parameters' must be a JSON object")
    kwargs = dict(desc.get("parameters", {}))
    kwargs.update({k: desc[k] for k in ("u_low", "u_high", "discretization") if k in desc})
    for key, free in (("u_low", -np.inf), ("u_high", np.inf)):  # null = unbounded entry
        if kwargs.get(key) is not None:
            if not isinstance(kwargs[key], list):
                raise EstimateError(f"{source}: field 'system.{key}' must be a list")
            kwargs[key] = [free if v is None else v for v in kwargs[key]]
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as exc:
        raise EstimateError(f"{source}: the estimate's system parameters are invalid: {exc}") from None
