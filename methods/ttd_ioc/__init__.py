"""TTD-IOC, the paper's method: the plugin class (``method.py``) and its two solvers (``varpro.py``,
``ipopt.py``); code only this method uses lives here."""

from iocbench.methods.ttd_ioc.method import TTDIOC

__all__ = ["TTDIOC"]
