"""woodbake: specimen-based wood solid textures baked into UV textures.

The method is Jiang, Zhang, Xue, "Wood Solid Texturing Based on Specimens" (2006):
a photo of a log cut through its centre line is revolved into a 3D solid texture
(eq. 1-5), the object is placed in it (eq. 6) and the specimen enlarged when the
object does not fit (eq. 7). This package bakes that solid texture into a mesh's
UV atlas so any viewer shows it.
"""

__version__ = "0.1.0"

# The Python API (see README "Pipelines"), imported on first use so `import bake` stays light
# and pool workers can size numba's threads before the kernels load.
_API = {
    "BakeOptions": "pipeline", "BakeResult": "pipeline", "bake_mesh": "pipeline", "bake_file": "pipeline",
    "bake_batch": "batch", "expand_inputs": "batch", "plan_outputs": "batch",
    "load_settings": "config", "Settings": "config",
    "WoodbakeError": "errors", "UsageError": "errors",
}
__all__ = ["__version__", *_API]


def __getattr__(name):
    if name in _API:
        import importlib

        value = getattr(importlib.import_module(f".{_API[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_API))
