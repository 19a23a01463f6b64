"""Reuse a whole study report when nothing it is built from changed.

A rebuild of an unchanged report would still pay for loading the studies (importing their methods,
NumPy, SciPy, CasADi), reading the results and hashing them, even with every figure cached
(:mod:`iocbench.report.cache`). This module decides *before* any of that whether the report file on
disk is the one a build would write, from what the build reads, using the standard library only:

- the report's arguments (studies as given, the resolved results root, output path, cwd);
- the study files' bytes, and for every ``file.py:Name`` plugin they name, the bytes of every
  ``*.py`` file in that plugin's folder (a plugin may import its siblings);
- the source of the iocbench package, the plugin folders and every installed plugin entry point's
  package (names, targets, distribution versions and files), and every installed distribution's
  name and version (matplotlib, pandas, jinja2 draw and render);
- every file of each study's results store (path, size, modification time, inode: the store
  writes by atomic rename, so any stored cell changes them);
- the environment that changes a build: ``IOCBENCH_*``, the matplotlib configuration (``MPLBACKEND``,
  ``MATPLOTLIBRC``, ``MPLCONFIGDIR`` and the matplotlibrc files matplotlib reads), the machine name
  and the Python version (both shown in the report).

The record ``<cache dir>/report-pages/<hash of the output path>.json`` holds that digest and the
SHA-256 of the HTML and of each figure file the build wrote. A report is reused only when the digest
is equal and every recorded file is still there with the same content; anything unexpected
(an unreadable file, a folder with more than ``MAX_FILES`` files, an unknown study) means "build".
The reused report keeps its own "report generated" date: the date of the build whose inputs these
are. ``--no-cache`` or an empty ``IOCBENCH_CACHE_DIR`` always builds.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import sys
import tomllib
from pathlib import Path
from typing import Any

from iocbench.atomic import write_text_atomic
from iocbench.cachedir import cache_dir

NAMESPACE = "report-pages"
#: the most files hashed in one folder or store; beyond it the report is built (hashing would cost more)
MAX_FILES = 20000
#: the largest study file read here [bytes] (the study loader's own limit applies in a build)
MAX_STUDY_BYTES = 4 * 2**20
ENV_NAMES = ("MPLBACKEND", "MATPLOTLIBRC", "MPLCONFIGDIR", "XDG_CONFIG_HOME", "HOME")


class Unknown(Exception):
    """An input this module cannot fingerprint: the report is built."""


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _file_digest(path: Path) -> str:
    try:
        return _sha(path.read_bytes())
    except OSError as exc:
        raise Unknown(f"{path}: {exc}") from None


def _tree(root: Path, suffixes: tuple[str, ...] | None) -> list[tuple[str, str]]:
    """(relative path, SHA-256) of the files below ``root`` (with a suffix in ``suffixes``, or all)."""
    out = []
    for dirpath, dirnames, filenames in os.walk(root, followlinks=True):
        dirnames[:] = sorted(d for d in dirnames if d != "__pycache__" and not d.startswith("."))
        for name in sorted(filenames):
            if suffixes is None or name.endswith(suffixes):
                path = Path(dirpath) / name
                out.append((path.relative_to(root).as_posix(), _file_digest(path)))
                if len(out) > MAX_FILES:
                    raise Unknown(f"{root}: more than {MAX_FILES} files")
    return out


def _code() -> list[Any]:
    """The package's and the plugin folders' files, the plugin entry points' packages, the installed
    distributions."""
    import importlib.metadata as md
    import importlib.util

    import iocbench

    parts: list[Any] = []
    roots = [Path(iocbench.__file__).resolve().parent]
    for sub in ("iocbench.methods", "iocbench.systems"):
        spec = importlib.util.find_spec(sub)
        roots += [Path(p).resolve() for p in (spec.submodule_search_locations or [])] if spec else []
    for root in sorted(set(roots)):
        parts.append([str(root), _tree(root, (".py", ".j2", ".css", ".toml", ".html", ".json"))])
    dists = list(md.distributions())
    eps = [(ep, d) for d in dists for ep in d.entry_points if ep.group.startswith("iocbench")]
    for ep, dist in sorted(eps, key=lambda e: (e[0].group, e[0].name, e[0].value)):
        parts.append([ep.group, ep.name, ep.value, dist.metadata["Name"] or "", dist.version])
        top = ep.value.split(":")[0].split(".")[0]
        spec = importlib.util.find_spec(top)
        if spec is None or spec.origin is None:
            raise Unknown(f"entry point {ep.name}: module {top!r} not found")
        where = spec.submodule_search_locations
        if where:
            parts += [[str(Path(p).resolve()), _tree(Path(p), (".py",))] for p in where]
        else:
            parts.append([spec.origin, _file_digest(Path(spec.origin))])
    parts.append(sorted({(d.metadata["Name"] or "", d.version) for d in dists}))
    return parts


def _study_file(spec: str) -> Path:
    """The TOML file of a study argument: a path, else a shipped name (as the study loader finds it)."""
    path = Path(spec).expanduser()
    if path.is_file():
        return path
    shipped = Path(__file__).resolve().parent.parent / "shipped_studies" / f"{spec}.toml"
    if shipped.is_file() and "/" not in spec:
        return shipped
    raise Unknown(f"study {spec!r}")


def _plugin_files(data: Any) -> list[str]:
    """Every ``file.py`` a study's TOML data names as ``file.py:Name`` (whatever the key)."""
    if isinstance(data, dict):
        return [s for v in data.values() for s in _plugin_files(v)]
    if isinstance(data, list):
        return [s for v in data for s in _plugin_files(v)]
    if isinstance(data, str) and data.rpartition(":")[0].endswith(".py"):
        return [data.rpartition(":")[0]]
    return []


def _study(spec: str) -> tuple[str, list[Any]]:
    """(the study's name, its fingerprint parts): the file's bytes and its path plugins' folders."""
    path = _study_file(spec)
    try:
        if path.stat().st_size > MAX_STUDY_BYTES:
            raise Unknown(f"{path}: too large")
        raw = path.read_bytes()
        data = tomllib.loads(raw.decode("utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise Unknown(f"{path}: {exc}") from None
    name = data.get("name")
    if not isinstance(name, str) or not name:
        raise Unknown(f"{path}: no name")
    parts: list[Any] = [str(path.resolve()), _sha(raw)]
    for where in sorted(set(_plugin_files(data))):
        plugin = Path(where).expanduser()
        if not plugin.is_absolute():  # as the study loader resolves it: next to the study, else the cwd
            plugin = path.parent / plugin if (path.parent / plugin).exists() else Path.cwd() / plugin
        if not plugin.is_file():
            raise Unknown(f"plugin file {where!r}")
        parts.append([str(plugin.resolve()), _tree(plugin.resolve().parent, (".py",))])
    return name, parts


def _store(root: Path, name: str) -> list[Any]:
    """(relative path, size, mtime_ns, inode) of every file of the study's results store, through
    symlinked folders (each real folder once); a dangling link raises OSError (= build)."""
    out: list[Any] = []
    base = root / name
    if not base.is_dir():
        return ["absent"]
    seen: set[tuple[int, int]] = set()
    # through symlinks (a store's cells kept on another disk): a file behind a link is an input too
    for dirpath, dirnames, filenames in os.walk(base, followlinks=True):
        st_dir = Path(dirpath).stat()
        if (st_dir.st_dev, st_dir.st_ino) in seen:  # a link loop: walk each real folder once
            dirnames[:] = []
            continue
        seen.add((st_dir.st_dev, st_dir.st_ino))
        dirnames.sort()
        for f in sorted(filenames):
            st = (Path(dirpath) / f).stat()
            out.append([(Path(dirpath) / f).relative_to(base).as_posix(), st.st_size, st.st_mtime_ns, st.st_ino])
            if len(out) > MAX_FILES:
                raise Unknown(f"{base}: more than {MAX_FILES} files")
    return out


def _environment() -> list[Any]:
    env = sorted((k, v) for k, v in os.environ.items() if k.startswith("IOCBENCH_") or k in ENV_NAMES)
    rc = []
    home = Path(os.environ.get("HOME", "~")).expanduser()
    config = Path(os.environ.get("XDG_CONFIG_HOME") or home / ".config")
    for cand in [
        os.environ.get("MATPLOTLIBRC"),
        "matplotlibrc",
        os.environ.get("MPLCONFIGDIR") and str(Path(os.environ["MPLCONFIGDIR"]) / "matplotlibrc"),
        str(config / "matplotlib" / "matplotlibrc"),
    ]:
        if cand and Path(cand).is_file():
            rc.append([cand, _file_digest(Path(cand))])
    return [env, rc, platform.node(), platform.machine(), sys.version]


def inputs_digest(studies: list[str], results: str | None, out: Path) -> str:
    """SHA-256 of everything a study report of ``studies`` built from ``results`` into ``out`` reads
    (module docstring); :class:`Unknown` when some input cannot be fingerprinted."""
    root = Path(results if results is not None else os.environ.get("IOCBENCH_RESULTS", "results/runs"))
    parts: list[Any] = [list(studies), str(root.resolve()), str(out.resolve()), os.getcwd()]
    for spec in studies:
        name, study = _study(spec)
        parts.append([name, study, _store(root, name)])
    parts += [_code(), _environment()]
    return _sha(json.dumps(parts, sort_keys=True, default=str).encode())


def study_names(studies: list[str]) -> list[str]:
    """The studies' names as their files give them (for the default output path)."""
    return [_study(spec)[0] for spec in studies]


class Page:
    """The record of one output file: :meth:`unchanged` before a build, :meth:`record` after one."""

    def __init__(self, studies: list[str], results: str | None, out: Path):
        self.out = Path(out)
        base = cache_dir()
        self.path = None if base is None else base / NAMESPACE / f"{_sha(str(self.out.resolve()).encode())[:32]}.json"
        try:
            self.digest: str | None = inputs_digest(studies, results, self.out) if self.path else None
        except Exception:  # noqa: BLE001 - whatever cannot be fingerprinted is built (the build reports errors)
            self.digest = None

    def _outputs(self, figures: list[str]) -> dict[str, str]:
        files = {self.out.name: self.out} | {f"figures/{f}": self.out.parent / "figures" / f for f in figures}
        return {rel: _file_digest(p) for rel, p in files.items()}

    def unchanged(self) -> dict | None:
        """The recorded build's summary when ``out`` is what a build would write now, else None."""
        if self.digest is None or self.path is None:
            return None
        try:
            rec = json.loads(self.path.read_text())
            if rec.get("inputs") != self.digest or not isinstance(rec.get("outputs"), dict):
                return None
            outputs = rec["outputs"]
            figures = [k.removeprefix("figures/") for k in outputs if k.startswith("figures/")]
            if self._outputs(figures) != outputs:
                return None
            summary, built = rec.get("summary") or {}, rec.get("built", "")
            if not isinstance(summary, dict) or not isinstance(built, str):
                return None  # a record of the wrong shape is a miss
            return {"summary": summary, "built": built}
        except (OSError, ValueError, AttributeError, TypeError, Unknown):
            return None

    def record(self, figures: list[str], summary: dict, built: str) -> None:
        """Remember this build (best effort: a read-only cache only costs the speed)."""
        if self.digest is None or self.path is None:
            return
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            rec = {"inputs": self.digest, "outputs": self._outputs(figures), "summary": summary, "built": built}
            write_text_atomic(self.path, json.dumps(rec, sort_keys=True, default=str))
        except (OSError, Unknown):
            pass
