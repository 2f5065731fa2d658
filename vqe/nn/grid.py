"""The project's own spatial index, the one the VQE kernels use: a dense uniform grid of buckets.

This module only adapts :class:`vqe.stores.index.GridIndex` (written and owned in
``vqe/stores``) to the :class:`~vqe.nn.base.NearestSite` interface, so that chapter 3 measures
exactly the code the learning runs execute. The grid's box is the unit cube of the observation
space grown to hold every site; queries outside it are the grid's business (it clamps them to
its border buckets and widens the search until the best distance is covered).
"""

from __future__ import annotations

import numpy as np

from vqe.nn.base import NearestSite, as_points, as_sites


def available() -> bool:
    """True when ``vqe.stores.index.GridIndex`` and the kernels it calls can be imported."""
    try:
        import vqe.kernels.stores  # noqa: F401
        import vqe.stores.build  # noqa: F401
        from vqe.stores.index import GridIndex  # noqa: F401
    except ImportError:
        return False
    return True


class Grid(NearestSite):
    """Exact search with the project's bucket grid, ties -> lowest index.

    cell: bucket width in observation units (None: the grid's default, the mean site spacing);
    max_buckets: cap on the number of buckets (None: the grid's default).
    """

    name = "grid"
    exact = True

    def __init__(self, cell: float | None = None, max_buckets: int | None = None) -> None:
        self.cell = cell
        self.max_buckets = max_buckets
        self._sites = None
        self._index = None

    def build(self, sites: np.ndarray) -> Grid:
        from vqe.stores.index import GridIndex, bounding_box

        self._sites = as_sites(sites)
        dims = self._sites.shape[1]
        lo, hi = bounding_box(self._sites, np.zeros(dims), np.ones(dims))
        kwargs = {} if self.max_buckets is None else {"max_buckets": int(self.max_buckets)}
        self._index = GridIndex(self._sites, lo, hi, cell=self.cell, **kwargs)
        held = getattr(getattr(self._index, "store", None), "sites", None)
        if isinstance(held, np.ndarray) and held.shape == self._sites.shape:
            self._sites = held  # share the grid's copy instead of holding a second one
        return self

    def query(self, points: np.ndarray) -> np.ndarray:
        self._require_built()
        return self._index.query(as_points(points, self.dims))

    @property
    def nbytes(self) -> int:
        # GridIndex counts its own sites, buckets and links; .sites shares its copy.
        return int(self._index.nbytes) if self._index is not None else 0
