"""Registered weight profiles, one file per family; found by discovery (``iocbench.plugins``)."""
