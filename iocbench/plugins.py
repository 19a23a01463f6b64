"""Plugin discovery: systems (``systems/``), profiles (``systems/profiles.py``) and methods (``methods/``).

No central list: every module of the plugin package is imported and scanned for subclasses of the
contract class. A user plugin is named by path, ``path/to/file.py:ClassName`` (or a dotted module,
``package.module:ClassName``).
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import inspect
import pkgutil
import sys
from functools import cache
from pathlib import Path


def load_object(spec: str):
    """Load ``file.py:Name`` or ``module:Name``; raise ValueError naming the spec on failure."""
    if ":" not in spec:
        raise ValueError(f"{spec!r} is not a plugin path; write path/to/file.py:ClassName")
    where, _, attr = spec.rpartition(":")
    if where.endswith(".py"):
        path = Path(where).expanduser().resolve()
        if not path.is_file():
            raise ValueError(f"plugin file {where!r} (from {spec!r}) does not exist")
        modname = "iocbench_user_" + hashlib.sha1(str(path).encode()).hexdigest()[:12]
        if modname not in sys.modules:
            spec_ = importlib.util.spec_from_file_location(modname, path)
            module = importlib.util.module_from_spec(spec_)
            sys.modules[modname] = module
            try:
                spec_.loader.exec_module(module)
            except Exception:
                del sys.modules[modname]
                raise
        module = sys.modules[modname]
    else:
        module = importlib.import_module(where)
    if not hasattr(module, attr):
        raise ValueError(f"{where!r} has no attribute {attr!r} (from {spec!r})")
    return getattr(module, attr)


def _scan(package: str, base: type) -> dict[str, type]:
    pkg = importlib.import_module(package)
    found: dict[str, type] = {}
    for info in sorted(pkgutil.iter_modules(pkg.__path__), key=lambda i: i.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{package}.{info.name}")
        for _, obj in inspect.getmembers(module, inspect.isclass):
            if (
                issubclass(obj, base)
                and obj is not base
                and obj.__module__ == module.__name__
                and not inspect.isabstract(obj)
                and getattr(obj, "name", None)
            ):
                if obj.name in found:
                    raise RuntimeError(f"two plugins named {obj.name!r}: {found[obj.name]} and {obj}")
                found[obj.name] = obj
    return found


@cache
def systems() -> dict[str, type]:
    """All registered system classes by name."""
    from iocbench.system import System

    return _scan("iocbench.systems", System)


@cache
def methods() -> dict[str, type]:
    """All registered method classes by name."""
    from iocbench.method import Method

    return _scan("iocbench.methods", Method)


def _resolve(spec: str, registry: dict, kind: str):
    if spec in registry:
        return registry[spec]
    if ":" in spec:
        return load_object(spec)
    raise ValueError(f"unknown {kind} {spec!r}; registered: {sorted(registry)}; or give path/to/file.py:ClassName")


def system_class(spec: str) -> type:
    return _resolve(spec, systems(), "system")


def get_system(spec, **params):
    """A configured system from a name, a ``file.py:Class`` spec, a class or an instance."""
    from iocbench.system import System

    if isinstance(spec, System):
        return spec
    cls = spec if isinstance(spec, type) else system_class(spec)
    return cls(**params)


def method_class(spec: str) -> type:
    return _resolve(spec, methods(), "method")


def profiles() -> dict:
    from iocbench.systems.profiles import PROFILES

    return PROFILES


def get_profile(spec):
    """A profile callable of t (or None for ``constant``) from a name, ``file.py:func`` or a callable."""
    if spec is None or callable(spec):
        return spec
    return _resolve(spec, profiles(), "profile")


def source_hash(obj) -> str:
    """sha256 (first 16 hex) of the source file that defines ``obj`` (class or instance)."""
    cls = obj if isinstance(obj, type) else type(obj)
    try:
        src = inspect.getsourcefile(cls)
        data = Path(src).read_bytes()
    except (TypeError, OSError):
        data = repr(cls).encode()
    return hashlib.sha256(data).hexdigest()[:16]
