"""vrbench's built-in renderer plugins, registered through the same entry points as any other.

Each renderer's class lives in a light module; its numba kernels live in a ``_*_kernels``
module imported only when the renderer prepares or renders.
"""
