"""vrbench: a benchmark framework for direct volume rendering algorithms.

Importing this package is cheap: it imports no numba and no renderer plugin.
"""

__version__ = "0.1.0"
