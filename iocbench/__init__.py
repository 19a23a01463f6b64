"""iocbench: a reproducible benchmark suite for inverse optimal control.

Layers (imports point down): systems/profiles -> core math (discretisation, OCP, demonstrations,
KKT structure, metrics) -> methods -> studies -> faces (report, CLI).
"""

__version__ = "0.1.0"

__all__ = ["load_estimate", "__version__"]


def __getattr__(name):  # lazy: keep ``import iocbench`` cheap
    if name == "load_estimate":
        from iocbench.method import load_estimate

        return load_estimate
    raise AttributeError(name)
