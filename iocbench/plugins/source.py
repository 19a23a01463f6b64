"""Read a plugin file's source without running it: does ``file.py`` define ``Name`` at top level?

Checked before a ``file.py:Name`` named by a data file (an estimate, a study) is imported, so a spec
pointing at some other Python file (a script, a module with side effects on import) is refused
before any of its code runs. Pure apart from reading the file.
"""

from __future__ import annotations

import ast
from pathlib import Path


def top_level_names(path) -> dict[str, str] | None:
    """{name: "class" | "function" | "value"} defined at the top level of ``path`` (None if unreadable)."""
    try:
        tree = ast.parse(Path(path).expanduser().read_bytes(), filename=str(path))
    except (OSError, SyntaxError, ValueError, RecursionError, MemoryError):
        return None
    out: dict[str, str] = {}
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            out[node.name] = "class" if node.bases else "value"
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            out[node.name] = "function"
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            for t in targets:
                if isinstance(t, ast.Name):
                    out[t.id] = "value"
    return out


def defines(spec: str, classes_only: bool = False) -> bool:
    """Whether the file of a ``path/to/file.py:Name`` spec defines ``Name`` (a class with a base class,
    when ``classes_only``), read from the source."""
    where, _, attr = spec.rpartition(":")
    names = top_level_names(where)
    if names is None or attr not in names:
        return False
    return names[attr] == "class" if classes_only else True


#: the contract a path plugin of each kind must subclass: the base class's name, and the installed
#: plugin packages whose classes already fulfil it (a subclass of a shipped method or system)
CONTRACTS = {
    "method": ("Method", ("iocbench.methods",)),
    "system": ("System", ("iocbench.systems",)),
    "metric": ("Metric", ("iocbench.metrics",)),
}


def _dotted(node) -> str | None:
    """``a.b.C`` for a Name/Attribute chain, else None (a call, a subscript, ...)."""
    parts = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if not isinstance(node, ast.Name):
        return None
    return ".".join([node.id, *reversed(parts)])


def _aliases(tree: ast.Module) -> dict[str, str]:
    """Top-level import bindings: {local name: fully qualified name} (relative imports are left out)."""
    out = {}
    for node in tree.body:
        if isinstance(node, ast.ImportFrom) and node.module and not node.level:
            for a in node.names:
                out[a.asname or a.name] = f"{node.module}.{a.name}"
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.asname:
                    out[a.asname] = a.name
                else:
                    head = a.name.partition(".")[0]
                    out[head] = head
    return out


def contract_refusal(spec: str, kind: str) -> str | None:
    """Why the ``path/to/file.py:Name`` spec does not name a ``kind`` plugin, read from the syntax tree
    alone (None when it does): the file must parse and define ``Name`` at top level as a class whose base
    (directly, or through other classes of that file) is the contract class imported from ``iocbench``
    (``from iocbench.method import Method``) or a class of the installed plugin packages. Nothing is
    imported; the real subclass check follows the import."""
    base_name, packages = CONTRACTS[kind]
    where, _, attr = spec.rpartition(":")
    try:
        tree = ast.parse(Path(where).expanduser().read_bytes(), filename=where)
    except OSError as exc:
        return f"cannot read {where!r}: {exc.strerror or exc}"
    except (SyntaxError, ValueError, RecursionError, MemoryError) as exc:
        return f"{where!r} is not valid Python source ({type(exc).__name__})"
    classes = {n.name: n for n in tree.body if isinstance(n, ast.ClassDef)}
    if attr not in classes:
        return f"{where!r} defines no top-level class {attr!r}"
    aliases = _aliases(tree)

    def fulfils(name: str, seen: frozenset) -> bool:
        if name in seen:
            return False
        for base in classes[name].bases:
            dotted = _dotted(base)
            if dotted is None:
                continue
            head, _, rest = dotted.partition(".")
            if head in classes and not rest:
                if fulfils(head, seen | {name}):
                    return True
                continue
            full = aliases.get(head, head) + (f".{rest}" if rest else "")
            module, _, last = full.rpartition(".")
            if module.split(".")[0] == "iocbench" and last == base_name:
                return True
            if any(module == p or module.startswith(p + ".") for p in packages):
                return True
        return False

    if not fulfils(attr, frozenset()):
        return f"class {attr!r} in {where!r} is not a subclass of iocbench's {base_name} (by its source)"
    return None
