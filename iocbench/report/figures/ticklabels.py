"""Log-axis tick labels as plain text: ``10⁻³``, ``2×10⁻²`` instead of matplotlib's mathtext
``$\\mathdefault{10^{-3}}$``.

The labels read the same; plain text skips the mathtext parser, which took a third of a report's
figure-saving time (32 of 99 s profiled on the full reference: every log tick of every figure parsed
again at every DPI). :func:`plain_log_labels`
swaps the labels of every log axis of a figure; figures call nothing themselves (``save`` does it).
"""

from __future__ import annotations

import re

from matplotlib import ticker

_SUPERSCRIPT = str.maketrans("0123456789-+.", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻⁺·")
#: what matplotlib's log formatters write: [sign][mantissa \times ]base^{exponent}, or a bare number
_MATHTEXT = re.compile(
    r"^\$(?:\\mathdefault\{)?(?P<sign>[-−]?)(?:(?P<mant>[0-9.]+)\\times\s*)?"
    r"(?P<base>[0-9.]+)(?:\^\{(?P<exp>[-−]?[0-9.]+)\})?\}?\$$"
)


def power_of_ten(exponent: int) -> str:
    """``10`` to an integer power as plain text (``10⁻³``)."""
    return "10" + str(int(exponent)).translate(_SUPERSCRIPT)


def plain(label: str) -> str:
    """The plain-text form of one mathtext log-tick label; any other text is returned unchanged."""
    m = _MATHTEXT.match(label)
    if m is None:
        return label
    sign = "−" if m["sign"] else ""
    mant = f"{m['mant']}×" if m["mant"] else ""
    exp = "" if m["exp"] is None else m["exp"].replace("−", "-").translate(_SUPERSCRIPT)
    return f"{sign}{mant}{m['base']}{exp}"


class PlainLogLabels(ticker.Formatter):
    """Wraps a mathtext log formatter (``LogFormatterMathtext`` and its subclasses) and returns its labels
    as plain text; locations, label selection and the axis stay the wrapped formatter's."""

    def __init__(self, inner: ticker.Formatter):
        self.inner = inner

    def set_axis(self, axis) -> None:
        super().set_axis(axis)
        self.inner.set_axis(axis)

    def set_locs(self, locs) -> None:
        self.inner.set_locs(locs)

    def __call__(self, x, pos=None) -> str:
        return plain(self.inner(x, pos))

    def format_data(self, value) -> str:
        return self.inner.format_data(value)

    def format_data_short(self, value) -> str:
        return self.inner.format_data_short(value)


def plain_log_labels(fig) -> None:
    """Swap every mathtext log formatter (major and minor, x and y, colorbars included) of ``fig``'s axes for
    :class:`PlainLogLabels`."""
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            for get, put in (
                (axis.get_major_formatter, axis.set_major_formatter),
                (axis.get_minor_formatter, axis.set_minor_formatter),
            ):
                fmt = get()
                if isinstance(fmt, ticker.LogFormatterMathtext):
                    put(PlainLogLabels(fmt))
