"""Silence the qpOASES licence banner.

qpOASES, as shipped in CasADi's wheels, prints its licence banner whenever a solver is built, even with
``printLevel="none"`` (casadi/casadi#1983: only a build flag removes it). CasADi routes C++ output
through Python's ``sys.stdout``, so swapping that object for the duration of the call drops it
(a study would otherwise log ~10 lines per solver built). Not thread-safe: use around single calls only.
"""

from __future__ import annotations

import io
from contextlib import redirect_stdout


class _Sink(io.TextIOBase):
    """A text stream that discards everything."""

    def write(self, s: str) -> int:
        return len(s)


def silenced_stdout():
    """Context manager: ``sys.stdout`` writes are discarded inside the block."""
    return redirect_stdout(_Sink())
