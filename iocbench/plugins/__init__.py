"""Plugin discovery for methods, systems, profiles and metrics; no central list anywhere.

Where plugins come from, for each kind (``method``, ``system``, ``profile``, ``metric``):

- the plugin folder (``methods/``, ``systems/``, ``systems/profiles/``, ``metrics/``, installed as
  ``iocbench.methods`` / ``iocbench.systems`` / ``iocbench.systems.profiles`` / ``iocbench.metrics``):
  a file per plugin (or per profile family), or a package whose modules define it;
- entry points of the groups ``iocbench.methods``, ``iocbench.systems``, ``iocbench.profiles``,
  ``iocbench.metrics``
  (``name = "package.module:Attr"``), for plugins distributed as their own packages;
- by path, ``path/to/file.py:Name``, or a dotted ``package.module:Name`` given by the user.

Discovery is lazy: the names of methods and systems in the plugin folders are read from the source
(a class with a literal ``name = "..."``), so listing them or fitting one method imports only that
method's module. Every loaded object is checked to be a subclass of the kind's base class (or a
Profile or callable, for profiles).
"""

from __future__ import annotations

import ast
import hashlib
import importlib
import importlib.machinery
import importlib.metadata
import importlib.util
import re
import sys
from dataclasses import dataclass
from functools import cache
from pathlib import Path

from iocbench.method import Method
from iocbench.metric import Metric
from iocbench.plugins.scancache import ScanCache
from iocbench.pluginspec import USER_PREFIX, plugin_spec  # noqa: F401 - re-exported
from iocbench.profile import Profile, as_callable
from iocbench.system import System


class PluginError(ValueError):
    """A plugin that cannot be found, imported or is of the wrong kind; the message names it."""


@dataclass(frozen=True)
class Kind:
    name: str  # "method", "system", "profile", "metric"
    package: str  # the plugin folder's package
    group: str  # entry-point group
    base: type


KINDS = {
    "method": Kind("method", "iocbench.methods", "iocbench.methods", Method),
    "system": Kind("system", "iocbench.systems", "iocbench.systems", System),
    "profile": Kind("profile", "iocbench.systems.profiles", "iocbench.profiles", Profile),
    "metric": Kind("metric", "iocbench.metrics", "iocbench.metrics", Metric),
}
#: packages inside a plugin folder that hold another kind's plugins
_NESTED = {"iocbench.systems": {"profiles"}}


# ---- loading one object ------------------------------------------------------------------------
class _NoBytecodeLoader(importlib.machinery.SourceFileLoader):
    """Imports a user's plugin file without writing ``__pycache__/*.pyc`` beside it: iocbench writes
    nothing into the user's folders (which may be read-only or shared), and a plugin it rejects leaves
    no file behind. A plugin file is compiled on each import instead (milliseconds)."""

    def set_data(self, path, data, *, _mode=0o666) -> None:  # SourceLoader's bytecode write
        return None


def _import_file(path: Path):
    modname = USER_PREFIX + hashlib.sha1(str(path).encode()).hexdigest()[:12]
    if modname not in sys.modules:
        spec = importlib.util.spec_from_file_location(modname, path, loader=_NoBytecodeLoader(modname, str(path)))
        if spec is None or spec.loader is None:  # not for a *.py path (load_object only passes those)
            raise ImportError(f"no import loader for {path}")
        module = importlib.util.module_from_spec(spec)
        sys.modules[modname] = module
        try:
            spec.loader.exec_module(module)
        except BaseException:
            del sys.modules[modname]
            raise
    return sys.modules[modname]


def load_object(spec: str):
    """Load ``file.py:Name`` or ``module:Name``; PluginError naming the spec on any failure.

    Importing the file or module runs its code: only call this for specs the user gave.
    """
    if ":" not in spec:
        raise PluginError(f"{spec!r} is not a plugin path; write path/to/file.py:ClassName")
    where, _, attr = spec.rpartition(":")
    try:
        if where.endswith(".py"):
            path = Path(where).expanduser().resolve()
            if not path.is_file():
                raise PluginError(f"plugin file {where!r} (from {spec!r}) does not exist")
            module = _import_file(path)
        else:
            module = importlib.import_module(where)
    except PluginError:
        raise
    except Exception as exc:  # noqa: BLE001 - a plugin may raise anything on import
        raise PluginError(f"plugin {spec!r} failed to import: {type(exc).__name__}: {exc}") from None
    if not hasattr(module, attr):
        raise PluginError(f"{where!r} has no attribute {attr!r} (from {spec!r})")
    return getattr(module, attr)


def check_kind(obj, kind: str, spec: str):
    """``obj`` if it is a plugin of ``kind`` (a subclass of the base class; a Profile or callable),
    else PluginError naming the spec."""
    k = KINDS[kind]
    if kind == "profile":
        if isinstance(obj, Profile) or (callable(obj) and not isinstance(obj, type)):
            return obj
    elif isinstance(obj, type) and issubclass(obj, k.base) and obj is not k.base:
        return obj
    raise PluginError(f"{spec!r} is not a {kind} plugin (expected a subclass of {k.base.__module__}.{k.base.__name__})")


# ---- the index: name -> where it lives -----------------------------------------------------------
def _literal_name(node: ast.ClassDef) -> str | None:
    for stmt in node.body:
        targets = (
            stmt.targets if isinstance(stmt, ast.Assign) else [stmt.target] if isinstance(stmt, ast.AnnAssign) else []
        )
        if any(isinstance(t, ast.Name) and t.id == "name" for t in targets):
            value = getattr(stmt, "value", None)
            if isinstance(value, ast.Constant) and isinstance(value.value, str) and value.value:
                return value.value
    return None


#: the scan cache's namespace for :func:`_scan_source` (change it when the scan changes)
SCAN_NAMESPACE = "plugin-names-1"

#: a statement ``name = ...`` / ``name: T = ...`` somewhere in the source (superset of what
#: _literal_name accepts): files without one cannot declare a plugin and are not parsed
_NAME_ASSIGNMENT = re.compile(rb"\bname[\s\\]*(?::[^=\n]*)?=(?!=)")


def _scan_source(source: bytes) -> list[list[str]]:
    """[registry name, class name] of every top-level class with a literal ``name`` in a source."""
    if not _NAME_ASSIGNMENT.search(source):  # parsing costs ~0.2 ms per KB; most files declare nothing
        return []
    try:
        tree = ast.parse(source)
    except (SyntaxError, ValueError, RecursionError, MemoryError):
        return []
    out = []
    for node in tree.body:
        if isinstance(node, ast.ClassDef) and node.bases:
            name = _literal_name(node)
            if name:
                out.append([name, node.name])
    return out


def _source_classes(path: Path, cache: ScanCache | None = None) -> list[tuple[str, str]]:
    """(registry name, class name) of every top-level class with a literal ``name`` in a source file;
    ``cache``: remember the scan by the file's content (:mod:`iocbench.plugins.scancache`)."""
    try:
        source = path.read_bytes()
    except OSError:
        return []
    if cache is None:
        found = _scan_source(source)
    else:
        found = cache.get(source, _scan_source, lambda got: _scan_result_ok(got, source))
    return [(name, cls) for name, cls in found]


def _scan_result_ok(found, source: bytes | None = None) -> bool:
    """A remembered :func:`_scan_source` result has its shape, [[registry name, class name], ...], and
    (given the ``source``) says what that source holds: each class is defined there and its name literal
    appears in it (an entry of the right shape and the wrong content is a miss, not an error)."""
    if not (
        isinstance(found, list)
        and all(isinstance(x, list) and len(x) == 2 and all(isinstance(s, str) and s for s in x) for x in found)
    ):
        return False
    if source is None:
        return True
    if not found and _NAME_ASSIGNMENT.search(source) and re.search(rb"^class\s", source, re.M):
        return False  # "no plugins" for a file that may declare one: scan it again (0.2 ms per KB)
    for name, cls in found:
        if not cls.isidentifier() or re.search(rb"^class\s+" + cls.encode() + rb"\b", source, re.M) is None:
            return False
        if f'"{name}"'.encode() not in source and f"'{name}'".encode() not in source:
            return False
    return True


def _folder_modules(package: str):
    """(module name, path, is_package) of the plugin folder's modules, sorted, skipping ``_*``."""
    pkg = importlib.import_module(package)
    skip = _NESTED.get(package, set())
    for root in pkg.__path__:
        for path in sorted(Path(root).iterdir()):
            stem = path.stem if path.suffix == ".py" else path.name
            if stem.startswith(("_", ".")) or stem in skip:
                continue
            if path.suffix == ".py":
                yield f"{package}.{stem}", path, False
            elif (path / "__init__.py").is_file():
                yield f"{package}.{stem}", path, True


def _add(index: dict, name: str, where: str, kind: str) -> None:
    if name in index and index[name] != where:
        raise PluginError(f"two {kind} plugins named {name!r}: {index[name]} and {where}")
    index[name] = where


@cache
def _installed_entry_points():
    """Every installed distribution's entry points, read once per process (a scan of all of them)."""
    return importlib.metadata.entry_points()


def _entry_points(kind: str) -> list:
    return list(_installed_entry_points().select(group=KINDS[kind].group))


@cache
def index(kind: str) -> dict[str, str]:
    """{registry name: "module:Attr"} of every discoverable plugin of ``kind``, mostly without imports
    (profiles: their family modules are imported, they are tiny)."""
    k = KINDS[kind]
    out: dict[str, str] = {}
    scans = ScanCache(SCAN_NAMESPACE)
    for modname, path, is_pkg in _folder_modules(k.package):
        if kind == "profile":
            module = importlib.import_module(modname)
            for attr, obj in vars(module).items():
                if isinstance(obj, Profile) and not attr.startswith("_"):
                    _add(out, obj.name, f"{modname}:{attr}", kind)
            continue
        files = sorted(path.rglob("*.py")) if is_pkg else [path]
        for file in files:
            sub = modname
            if is_pkg:
                rel = file.relative_to(path).with_suffix("").parts
                sub = ".".join([modname, *[p for p in rel if p != "__init__"]])
            for name, cls in _source_classes(file, scans):
                _add(out, name, f"{sub}:{cls}", kind)
    scans.save()
    for ep in _entry_points(kind):
        _add(out, ep.name, ep.value, kind)
    return out


def refresh() -> None:
    """Forget what this process has discovered (plugin index, entry points, loaded plugins): the next
    look-up sees plugins installed or added since."""
    for fn in (index, _load_registered, _installed_entry_points):
        fn.cache_clear()


@cache
def _load_registered(kind: str, name: str):
    where = index(kind)[name]
    obj = check_kind(load_object(where), kind, where)
    if kind != "profile" and obj.name != name:
        raise PluginError(f"{kind} plugin {where!r} is registered as {name!r} but its name is {obj.name!r}")
    return obj


def registered(kind: str) -> dict:
    """Every registered plugin of ``kind``, imported: {name: class (or Profile)}."""
    return {name: _load_registered(kind, name) for name in sorted(index(kind))}


def resolve(kind: str, spec):
    """A plugin of ``kind`` from a registered name, a ``file.py:Name`` / ``module:Name`` spec, or the
    object itself. PluginError (a ValueError) naming the spec and the registered names otherwise."""
    if not isinstance(spec, str):
        return check_kind(spec, kind, repr(spec))
    if spec in index(kind):
        return _load_registered(kind, spec)
    if ":" in spec:
        return check_kind(load_object(spec), kind, spec)
    what = "Name" if kind == "profile" else "ClassName"
    raise PluginError(f"unknown {kind} {spec!r}; registered: {sorted(index(kind))}; or give path/to/file.py:{what}")


def by_name(kind: str, name):
    """The registered plugin of ``kind`` called ``name``, for names read from data (a results store, a
    report's rows): never a ``file.py:Name`` or ``module:Name`` to import. PluginError otherwise."""
    if isinstance(name, str) and name in index(kind):
        return _load_registered(kind, name)
    shown = name if not isinstance(name, str) or len(name) <= 200 else name[:200] + "..."
    raise PluginError(f"{kind} {shown!r} is not a registered {kind} (names read from data are never imported)")


# ---- the kinds, as the rest of the code uses them ----------------------------------------------
def methods() -> dict[str, type[Method]]:
    """All registered method classes by name (imports them)."""
    return registered("method")


def systems() -> dict[str, type[System]]:
    """All registered system classes by name (imports them)."""
    return registered("system")


def profiles() -> dict[str, Profile]:
    """All registered profiles by name."""
    return registered("profile")


def metrics() -> dict[str, type[Metric]]:
    """All registered metric classes by name (imports them): every cell is scored by each."""
    return registered("metric")


def metric_class(spec) -> type[Metric]:
    """A metric class from a registered name or a ``file.py:Class`` / ``module:Class`` spec."""
    return resolve("metric", spec)


def method_class(spec) -> type[Method]:
    return resolve("method", spec)


def system_class(spec) -> type[System]:
    return resolve("system", spec)


def get_system(spec, **params):
    """A configured system from a name, a ``file.py:Class`` spec, a class or an instance."""
    if isinstance(spec, System):
        return spec
    return system_class(spec)(**params)


def profile_object(spec):
    """The Profile (or user callable) named by ``spec``."""
    return resolve("profile", spec)


def get_profile(spec):
    """What the math takes: None for the constant profile (or None), else a callable of t [s]."""
    if spec is None:
        return None
    return as_callable(profile_object(spec))
