"""Registered IOC methods, one file each; found by discovery (``iocbench.plugins``), no central list."""
