"""iocbench: a reproducible benchmark suite for inverse optimal control.

Layers (imports point down): systems/profiles -> core math (discretisation, OCP, demonstrations,
KKT structure, metrics) -> methods -> studies -> faces (report, CLI).
"""

__version__ = "0.1.0"

__all__ = ["load_estimate", "save_estimate", "__version__"]


def __getattr__(name):  # lazy: keep ``import iocbench`` cheap
    if name in ("load_estimate", "save_estimate"):
        from iocbench import estimate

        return {"load_estimate": estimate.load, "save_estimate": estimate.save}[name]
    raise AttributeError(name)
