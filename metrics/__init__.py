"""Registered metrics, one file each; found by discovery (``iocbench.plugins``), no central list. Every
cell is scored by every metric here (and by the ``[scoring] metrics`` its study names)."""
