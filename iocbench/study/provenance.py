"""Provenance of result rows: :func:`iocbench.provenance.provenance` (shared with estimate files)."""

from iocbench.provenance import provenance

__all__ = ["provenance"]
