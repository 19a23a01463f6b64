"""Text read from a file (a record, a cache entry, a results row) made safe to print on a terminal.

A record can hold terminal escape sequences (cursor moves, colour, a cleared line that hides the real
verdict behind a fake one) or control characters; :func:`printable` removes them and clips the length.
Pure function.
"""

from __future__ import annotations

import re

#: ESC-introduced sequences (CSI, OSC up to BEL or ST, two-character escapes) and C0/C1 controls but tab
_ESCAPES = re.compile(
    r"\x1b\[[0-?]*[ -/]*[@-~]|\x1b\][^\x07\x1b]*(?:\x07|\x1b\\)?|\x1b[@-_]|[\x00-\x08\x0b-\x1f\x7f-\x9f]"
)


def printable(text: object, limit: int = 500) -> str:
    """``str(text)`` without terminal escapes and control characters (newlines become spaces), at most
    ``limit`` characters (an ellipsis marks a cut)."""
    out = _ESCAPES.sub("", str(text).replace("\n", " ").replace("\r", " "))
    return out if len(out) <= limit else out[: limit - 1] + "…"


#: what a bare numpy linear-algebra message ("SVD did not converge") means for a fit
_LINALG_HINT = (
    "a linear-algebra routine failed: the demonstrations or the matrices built from them hold "
    "non-finite or extreme values, or the problem is degenerate"
)


def failure(exc: BaseException) -> str:
    """``"TypeName: message"`` of a failed fit or cell, one line; numpy's bare ``LinAlgError`` messages
    ("SVD did not converge", "Singular matrix") get what they mean for the user."""
    text = f"{type(exc).__name__}: {printable(exc)}".rstrip(": ")
    if type(exc).__name__ == "LinAlgError" and type(exc).__module__.startswith("numpy"):
        text += f" ({_LINALG_HINT})"
    return text
