"""CLI subcommand modules; each defines ``register(subparsers)``. Found by discovery in ``iocbench.cli``."""
