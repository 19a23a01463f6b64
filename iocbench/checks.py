"""``check_method(cls)``: the method contract as executable checks (like scikit-learn's
``check_estimator``). The contract tests run it over every discovered method; plugin authors call it
on their own class. Each failed check raises AssertionError naming the method and the broken rule.
``check_system(system)`` does the same for every hook of a system's plant, cost and data defaults.

Tiny default problem: spring1, Ts = 0.1 s, N = 20, 3 training and 2 validation demonstrations of the
profile nonlin1 (seed 7), noise-free.
"""

from __future__ import annotations

import json
import math
import re
from functools import cache

import casadi as ca
import numpy as np

from iocbench import estimate, plugins
from iocbench.core.generate import generate_demos
from iocbench.core.problem import Problem
from iocbench.method import Method
from iocbench.system import System

#: times at which theta(t) must be defined: unsorted, outside the training span too [s]
T_ANY = np.array([3.7, -1.0, 0.0, 0.05, 1.234, 1.9, 2.5, 100.0])


@cache
def tiny_problem() -> Problem:
    system = plugins.get_system("spring1")
    demos = generate_demos(system, plugins.get_profile("nonlin1"), 0.1, 20, 5, seed=7)
    return Problem.build(system, demos.subset(slice(0, 3)), demos.subset(slice(3, 5)))


def _fail(cls, what: str):
    raise AssertionError(f"check_method({getattr(cls, 'name', cls)!r}): {what}")


def check_class(cls) -> None:
    """Class attributes: a subclass of Method with name, parameters (and a spec each), extension, style,
    optional invalid_parameters."""
    if not (isinstance(cls, type) and issubclass(cls, Method)):
        _fail(cls, f"{cls!r} is not a subclass of iocbench.method.Method")
    if not (isinstance(cls.name, str) and cls.name):
        _fail(cls, "name must be a non-empty string")
    if not isinstance(cls.parameters, dict):
        _fail(cls, "parameters must be a dict of defaults")
    try:
        json.dumps(cls.parameters)
    except TypeError as exc:
        _fail(cls, f"parameters must be JSON-able (study grids and estimates store them): {exc}")
    if not (isinstance(cls.extension, str) and cls.extension):
        _fail(cls, "extension must say how theta(t) is defined away from the training instants")
    for key in ("label", "color", "marker"):
        value = getattr(cls, key, None)
        if value is not None and not (isinstance(value, str) and value):
            _fail(cls, f"{key} must be None or a non-empty string, got {value!r}")
    bad = cls.invalid_parameters
    if not (isinstance(bad, list) and all(isinstance(b, dict) and b for b in bad)):
        _fail(cls, "invalid_parameters must be a list of non-empty dicts (settings the constructor rejects)")
    extra = set().union(*bad) - set(cls.parameters)
    if extra:
        _fail(cls, f"invalid_parameters name unknown parameters {sorted(extra)}")
    if set(cls.parameter_specs) != set(cls.parameters):
        _fail(cls, "parameter_specs must have one spec per parameter (declare parameters as Param or defaults)")
    for key, spec in cls.parameter_specs.items():
        if spec.problem(cls.parameters[key]) is not None:
            _fail(cls, f"the default {key}={cls.parameters[key]!r} breaks its own spec: {spec.allowed()}")


def rejected_settings(cls) -> list[dict]:
    """The settings the constructor must reject: ``invalid_parameters`` and, per spec, its rejected values."""
    derived = [{k: v} for k, spec in cls.parameter_specs.items() for v in spec.rejected_examples()]
    return list(cls.invalid_parameters) + derived


def check_validation(cls) -> None:
    """Defaults are valid; every invalid setting (listed, or derived from the specs) and an unknown
    parameter raise ValueError naming them."""
    try:
        cls()
    except Exception as exc:  # noqa: BLE001 - reported as a contract failure
        _fail(cls, f"the default parameters are rejected: {exc}")
    for bad in rejected_settings(cls):
        try:
            cls(**bad)
        except ValueError as exc:
            msg = str(exc)
            for key, value in bad.items():
                if key not in msg or (repr(value) not in msg and str(value) not in msg):
                    _fail(cls, f"rejecting {bad} must name {key} and its value; the message was {msg!r}")
        else:
            _fail(cls, f"{bad} must be rejected with a ValueError")
    try:
        cls(no_such_parameter=1)
    except ValueError as exc:
        if "no_such_parameter" not in str(exc):
            _fail(cls, f"an unknown parameter must be named in the error, got {exc!r}")
    else:
        _fail(cls, "an unknown parameter must be rejected with a ValueError")


def check_fit(cls, problem: Problem | None = None) -> Method:
    """fit returns self, leaves the data alone and sets the fitted state; theta(t) has the contract's
    shape and values; the normalised weight is kept. Returns the fitted method."""
    problem = problem or tiny_problem()
    est = cls()
    skip = est.skip(problem)
    if not (isinstance(skip, tuple) and len(skip) == 2 and isinstance(skip[1], str)):
        _fail(cls, f"skip(problem) must return (bool, reason), got {skip!r}")
    if skip[0]:
        _fail(cls, f"skips the contract's tiny problem: {skip[1]}")
    x = problem.train.x.copy()
    if est.fit(problem) is not est:
        _fail(cls, "fit must return self")
    if not np.array_equal(problem.train.x, x):
        _fail(cls, "fit modified the training data")
    q = problem.system.q
    for attr in ("theta_t_", "theta_", "diagnostics_"):
        if not hasattr(est, attr):
            _fail(cls, f"fit must set {attr} (the base class sets it when fit returns self)")
    for key in ("status", "iterations", "objective", "wall_s"):
        if key not in est.diagnostics_:
            _fail(cls, f"diagnostics_ lacks {key!r}")
    if est.theta_.shape != (est.theta_t_.size, q):
        _fail(cls, f"theta_ has shape {est.theta_.shape}, expected ({est.theta_t_.size}, {q})")
    th = np.asarray(est.theta(T_ANY))
    if th.shape != (T_ANY.size, q) or not np.all(np.isfinite(th)):
        _fail(cls, f"theta(t) must be finite with shape (len(t), q) = ({T_ANY.size}, {q}) at any t")
    if np.asarray(est.theta([])).shape != (0, q):
        _fail(cls, "theta([]) must have shape (0, q)")
    if not np.array_equal(est.theta(est.theta_t_), est.theta_):
        _fail(cls, "theta(theta_t_) must equal theta_")
    j, v = problem.norm_index, problem.normalization.value
    if not np.allclose(th[:, j], v, rtol=1e-9):
        _fail(cls, f"the normalised weight {problem.normalization.weight!r} must stay at {v}")
    return est


def check_round_trip(cls, est: Method) -> None:
    """The estimate survives JSON: same class, parameters and theta(t) everywhere."""
    try:
        text = json.dumps(estimate.to_dict(est), allow_nan=False)
    except (TypeError, ValueError) as exc:
        _fail(cls, f"the estimate is not strict JSON (get_state / diagnostics): {exc}")
    back = estimate.from_dict(json.loads(text), cls=cls)
    if type(back).__name__ != type(est).__name__ or back.params != est.params:
        _fail(cls, "the estimate does not rebuild the same class and parameters")
    if not np.array_equal(back.theta(T_ANY), est.theta(T_ANY)):
        _fail(cls, "theta(t) of the rebuilt estimate differs (get_state / set_state)")


def check_method(cls, problem: Problem | None = None) -> None:
    """Run every contract check on the method class ``cls`` (a class or a plugin spec string)."""
    cls = plugins.method_class(cls) if isinstance(cls, str) else cls
    check_class(cls)
    check_validation(cls)
    check_round_trip(cls, check_fit(cls, problem))


def _resolve_system(system) -> System:
    if isinstance(system, str):
        system = plugins.get_system(system)
    elif isinstance(system, type):
        system = system()
    if not isinstance(system, System):
        raise AssertionError(f"check_system({system!r}): not an iocbench.system.System")
    return system


def check_system(system) -> None:
    """Every hook of the system contract's three parts (``system``: an instance, a class or a plugin spec).

    AssertionError, one line naming the system, the part's hook and the offending value:

    - data defaults (:func:`check_data_defaults`): the initial-state box, Ts and N;
    - plant (:func:`check_plant`): names and units, boxes, ``dynamics`` / ``discrete`` / ``constraints``
      (CasADi columns of the contract's shapes, functions of x and u only, finite on the box) and
      ``project_observed`` (:func:`check_projection`);
    - cost (:func:`check_cost`): ``features`` (q, 1) finite on the box, a true weight for every weight
      name, ``true_theta`` (len(t), q) finite.

    The hooks are called on the system (which forwards them to a composed part), on states drawn from
    the data defaults' initial-state box and inputs 0 and drawn from N(0, 1) (clipped to the input box).
    """
    system = _resolve_system(system)
    check_data_defaults(system)
    check_plant(system)
    check_cost(system)
    check_projection(system)


def _sys_fail(system: System, hook: str, what: str):
    sep = "" if what.startswith("=") else " "  # "hook=value ..." or "hook returned ..."
    raise AssertionError(f"check_system({system.name!r}): {hook}{sep}{what}")


def _samples(system: System, count: int = 4) -> list[tuple[np.ndarray, np.ndarray]]:
    """(x, u) pairs: x from the initial-state box, u = 0 and N(0, 1), each clipped to the input box."""
    rng = np.random.default_rng(0)
    low, high = np.asarray(system.x0_low, float), np.asarray(system.x0_high, float)
    out = []
    for k in range(count):
        u = np.zeros(system.m) if k == 0 else rng.standard_normal(system.m)
        out.append((rng.uniform(low, high), np.clip(u, system.u_low_, system.u_high_)))
    return out


def _column(system: System, hook: str, expr, rows: int | None, x, u) -> ca.Function:
    """A CasADi Function of (x, u) for a hook's output, after its type and shape are checked."""
    if not isinstance(expr, (ca.SX, ca.MX, ca.DM)):
        _sys_fail(system, hook, f"returned {type(expr).__name__}; expected a CasADi expression (column)")
    want = f"({rows}, 1)" if rows is not None else "(P, 1)"
    if (rows is not None and expr.shape != (rows, 1)) or (rows is None and expr.shape[1] != 1 and expr.numel()):
        _sys_fail(system, hook, f"returned shape {expr.shape}; expected {want}")
    try:
        return ca.Function(hook.replace(".", "_"), [x, u], [ca.SX(expr) if isinstance(expr, ca.DM) else expr])
    except RuntimeError as exc:
        found = re.search(r"variables \[.*?\] are free", str(exc))
        first = found.group(0) if found else (str(exc).strip().splitlines() or [type(exc).__name__])[-1]
        _sys_fail(system, hook, f"is not a function of x and u alone (free symbols?): {first}")
        raise


def _finite_on_samples(system: System, hook: str, fn: ca.Function) -> None:
    for xv, uv in _samples(system):
        val = np.asarray(fn(xv, uv), dtype=float)
        if not np.all(np.isfinite(val)):
            _sys_fail(
                system, hook, f"is not finite at x = {xv.round(6).tolist()}, u = {uv.round(6).tolist()}: {val.ravel()}"
            )


def check_data_defaults(system) -> None:
    """x0_low, x0_high: n finite numbers each with low <= high; Ts finite and > 0 [s]; N an integer >= 2."""
    system = _resolve_system(system)
    d = system.data_defaults
    for key in ("x0_low", "x0_high"):
        value = getattr(d, key)
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            _sys_fail(system, f"data_defaults.{key}", f"={value!r} is not a sequence of numbers")
        if arr.shape != (system.n,) or not np.all(np.isfinite(arr)):
            _sys_fail(system, f"data_defaults.{key}", f"={list(value)!r}: needs n = {system.n} finite numbers")
    if np.any(np.asarray(d.x0_low, float) > np.asarray(d.x0_high, float)):
        _sys_fail(system, "data_defaults.x0_low", f"={list(d.x0_low)!r} exceeds x0_high={list(d.x0_high)!r}")
    ts_ok = isinstance(d.Ts, (int, float)) and not isinstance(d.Ts, bool) and math.isfinite(d.Ts) and d.Ts > 0
    if not ts_ok:
        _sys_fail(system, "data_defaults.Ts", f"={d.Ts!r} must be a finite number > 0 [s]")
    if not (isinstance(d.N, int) and not isinstance(d.N, bool) and d.N >= 2):
        _sys_fail(system, "data_defaults.N", f"={d.N!r} must be an integer >= 2 [steps]")


def check_plant(system) -> None:
    """Names and units (n >= 1 states, m >= 1 inputs), the input boxes (m,), ``dynamics`` (n, 1) unless
    only ``discrete`` is given, ``discrete`` at the data defaults' Ts (n, 1), ``constraints`` (P, 1): CasADi
    columns of x and u alone, finite on the samples; the discrete map rolled out N steps from the box
    with u = 0 (clipped to the box) stays finite."""
    system = _resolve_system(system)
    for names, units, what in (
        (system.state_names, system.state_units, "state"),
        (system.input_names, system.input_units, "input"),
    ):
        if not names or not all(isinstance(v, str) and v for v in names):
            _sys_fail(system, f"plant.{what}_names", f"={names!r} must be a non-empty tuple of non-empty strings")
        if len(units) != len(names):
            _sys_fail(system, f"plant.{what}_units", f"={units!r} needs one unit per name ({len(names)})")
    for key in ("u_low_", "u_high_"):
        if np.shape(getattr(system, key)) != (system.m,):
            _sys_fail(
                system, f"plant.{key[:-1]}", f"has shape {np.shape(getattr(system, key))}; expected ({system.m},)"
            )
    n, m = system.n, system.m
    x, u = ca.SX.sym("x", n), ca.SX.sym("u", m)
    try:
        dyn = system.dynamics(x, u)
    except NotImplementedError:
        dyn = None  # a discrete-time plant: only ``discrete`` is given
    if dyn is not None:
        _finite_on_samples(system, "plant.dynamics", _column(system, "plant.dynamics", dyn, n, x, u))
    Ts, N = system.data_defaults.Ts, system.data_defaults.N
    step = _column(system, "plant.discrete", system.discrete(x, u, Ts), n, x, u)
    _finite_on_samples(system, "plant.discrete", step)
    _finite_on_samples(
        system, "plant.constraints", _column(system, "plant.constraints", system.constraints(x, u), None, x, u)
    )
    xk, u0 = _samples(system, 1)[0]
    for k in range(N):
        xk = np.asarray(step(xk, u0), dtype=float).ravel()
        if not np.all(np.isfinite(xk)):
            _sys_fail(
                system,
                "plant.discrete",
                f"rolled out from the box with u = {u0.tolist()} is not finite after {k + 1} steps of Ts = {Ts} s",
            )


def check_cost(system) -> None:
    """Weight names unique (q >= 1), ``features`` (q, 1) of x and u alone, finite on the samples; a true
    weight for every weight name; ``true_theta(None, t)`` (len(t), q) finite."""
    system = _resolve_system(system)
    names, q = tuple(system.weight_names), system.q
    if q < 1 or len(set(names)) != len(names) or q != len(names):
        _sys_fail(system, "cost.weight_names", f"={list(names)!r} must be q >= 1 unique names (q = {q})")
    x, u = ca.SX.sym("x", system.n), ca.SX.sym("u", system.m)
    _finite_on_samples(system, "cost.features", _column(system, "cost.features", system.features(x, u), q, x, u))
    missing = [w for w in names if w not in system.weights]
    if missing:
        _sys_fail(system, "cost.weights", f"={dict(system.weights)!r} has no true weight for {missing}")
    theta = np.asarray(system.true_theta(None, T_ANY))
    if theta.shape != (T_ANY.size, q) or not np.all(np.isfinite(theta)):
        _sys_fail(system, "cost.true_theta", f"(None, t) gave shape {theta.shape}; expected finite ({T_ANY.size}, {q})")


def check_projection(system) -> None:
    """The plant's ``project_observed``.

    On states drawn from the initial-state box with Gaussian noise of std 0.1 added, shaped (n,),
    (5, n) and (2, 3, n): the hook returns a finite numpy array of the same shape, leaves its input
    unchanged and is idempotent (projecting the projection moves it by at most 1e-12 relative); on
    states of the box itself (on the manifold: the shipped boxes hold unit quaternions) it moves
    nothing by more than 1e-12 relative. AssertionError naming the system and the broken rule.
    """
    system = _resolve_system(system)

    def fail(what: str):
        raise AssertionError(f"check_system({system.name!r}): project_observed {what}")

    def close(a, b) -> bool:
        return bool(np.all(np.abs(a - b) <= 1e-12 * np.maximum(1.0, np.abs(b))))

    rng = np.random.default_rng(0)
    low, high = np.asarray(system.x0_low, float), np.asarray(system.x0_high, float)
    for shape in ((), (5,), (2, 3)):
        clean = rng.uniform(low, high, size=(*shape, system.n))
        for x in (clean, clean + 0.1 * rng.standard_normal(clean.shape)):
            before = x.copy()
            y = system.project_observed(x)
            if not isinstance(y, np.ndarray) or y.shape != x.shape:
                fail(f"must return a numpy array of the input's shape {x.shape}, got {getattr(y, 'shape', type(y))}")
            if not np.all(np.isfinite(y)):
                fail(f"returned non-finite states for input shape {x.shape}")
            if not np.array_equal(x, before):
                fail("modified its input (return a new array)")
            if not close(system.project_observed(y.copy()), y):
                fail("is not idempotent: projecting a projected state moved it by more than 1e-12 relative")
        if not close(system.project_observed(clean.copy()), clean):
            fail("moved a state of the initial-state box (on the manifold) by more than 1e-12 relative")
