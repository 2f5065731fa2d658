"""Compiled (numba) turn loops and the store operations they call.

Importing this package points numba's on-disk cache at a directory keyed on the package's
sources and serializes its cache writes across processes (``vqe.kernels.cache``).
"""

from __future__ import annotations

from vqe.kernels import cache as _cache

_cache.configure()
