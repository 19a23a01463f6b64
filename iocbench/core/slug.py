"""Names that become file or folder names: safe slugs, and paths kept inside their folder.

A study name, a report role, a figure name or a figure's panel suffix ends up in a path the report or
the store writes; a ``/``, a ``..`` or a ``<b>`` in one would write outside the output folder or create
folders of that name. Pure functions.
"""

from __future__ import annotations

import re
from pathlib import Path

#: a slug: starts with a letter or digit, then letters, digits, '_', '-' and '.' (no '..')
SLUG = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,199}")


def is_slug(text: object) -> bool:
    """True when ``text`` is a string usable as one path component as it is."""
    return isinstance(text, str) and SLUG.fullmatch(text) is not None and ".." not in text


def slug(text: str) -> str:
    """``text`` as a slug: every other character becomes '_' (used for names a plugin chose)."""
    out = re.sub(r"[^A-Za-z0-9_.-]", "_", str(text)).replace("..", "_")
    out = out.lstrip("._-")[:200]
    return out or "x"


def inside(folder: Path, name: str) -> Path:
    """``folder / name``; ValueError when that path leaves ``folder`` (an absolute name, '..', a link)."""
    folder = Path(folder)
    path = folder / name
    base = folder.resolve()
    target = path.resolve()
    if target != base and base not in target.parents:
        raise ValueError(f"name {name!r} would write outside {folder}")
    return path
