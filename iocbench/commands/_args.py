"""argparse value types with the bounds of :mod:`iocbench.limits`: a bad flag is one line naming it."""

from __future__ import annotations

import argparse
import math

from iocbench import limits


def integer(lo: int, hi: int):
    """An argparse ``type`` accepting integers in [lo, hi]."""

    def parse(text: str) -> int:
        try:
            value = int(text.strip())
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        why = limits.check_int(value, lo, hi)
        if why:
            raise argparse.ArgumentTypeError(why)
        return value

    return parse


def real(lo: float, hi: float = math.inf, lo_open: bool = False):
    """An argparse ``type`` accepting finite numbers with lo (<) <= v <= hi."""

    def parse(text: str) -> float:
        try:
            value = float(text.strip())
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        why = limits.check_real(value, lo, hi, lo_open)
        if why:
            raise argparse.ArgumentTypeError(why)
        return value

    return parse
