"""The scoring contract: every result column declared once (:mod:`iocbench.scoring.columns`)."""
