"""Figures and claims are found by name: registered with a decorator in the modules of
``iocbench.report.figures`` / ``iocbench.report.claims`` (imported on first use), or given as
``path/to/file.py:function`` in a study file's ``[report]`` table.

A figure function: ``fn(df, ctx) -> Figure | {stem suffix: Figure}`` (``df`` the study's rows).
A claim function: ``fn(ctx) -> Claim | list[Claim]`` (:mod:`iocbench.report.claims.types`; a dict of
its fields, at least id, claim, measured, verdict, basis, is checked and converted).
``ctx`` is a :class:`Context`: the study's rows, every study's rows by role, and the method styles.
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cache
from typing import Any

import pandas as pd

from iocbench import plugins
from iocbench.report.style import Style, method_styles


@dataclass
class Context:
    frames: dict  # role -> DataFrame of that study's rows
    role: str | None = None
    styles: dict = field(default_factory=dict)
    #: {system/profile name as the rows carry it: loadable spec} of the plugins a study names by path (the
    #: study's own ``resolved``): a figure of a user's study finds the user's system through it
    specs: dict = field(default_factory=dict)

    def __post_init__(self):
        if not self.styles:
            self.styles = method_styles(*self.frames.values())

    @property
    def rows(self) -> pd.DataFrame:
        return self.frames.get(self.role, pd.DataFrame()) if self.role else pd.DataFrame()

    def style(self, method: str) -> Style:
        return self.styles.get(method) or Style(method, "black", "o")


@dataclass(frozen=True)
class Entry:
    name: str
    fn: Callable[..., Any]  # a figure fn(df, ctx) or a claim fn(ctx)
    caption: str


FIGURES: dict[str, Entry] = {}
CLAIMS: dict[str, Entry] = {}


def figure(name: str, caption: str):
    """Register a figure function under ``name`` with its caption."""

    def wrap(fn):
        FIGURES[name] = Entry(name, fn, caption)
        return fn

    return wrap


def claim(name: str):
    """Register a claim function under ``name``."""

    def wrap(fn):
        CLAIMS[name] = Entry(name, fn, (fn.__doc__ or "").strip())
        return fn

    return wrap


@cache
def discover() -> None:
    """Import every module of the figure and claim packages (their decorators register them)."""
    for package in ("iocbench.report.figures", "iocbench.report.claims"):
        pkg = importlib.import_module(package)
        for info in sorted(pkgutil.iter_modules(pkg.__path__), key=lambda i: i.name):
            if not info.name.startswith("_"):
                importlib.import_module(f"{package}.{info.name}")


def _get(table: dict, spec: str, kind: str) -> Entry:
    discover()
    if spec in table:
        return table[spec]
    if ":" in spec:
        fn = plugins.load_object(spec)
        return Entry(spec.rpartition(":")[2], fn, (fn.__doc__ or "").strip().split("\n\n")[0])
    raise ValueError(f"unknown {kind} {spec!r}; registered: {sorted(table)}; or give path/to/file.py:function")


def get_figure(spec: str) -> Entry:
    return _get(FIGURES, spec, "figure")


def get_claim(spec: str) -> Entry:
    return _get(CLAIMS, spec, "claim")
