"""Maximum-entropy IOC (Levine and Koltun 2012): the plugin class (``method.py``) and the Laplace
likelihood it maximises (``laplace.py``); code only this method uses lives here."""

from iocbench.methods.maxent_ioc.method import MaxEntIOC

__all__ = ["MaxEntIOC"]
