"""The project's own spatial index, the one the VQE kernels use: a dense uniform grid of buckets.

:class:`GridIndex` is the VQE store's candidate grid (``vqe.stores.build.sites_store``, built
by ``vqe.stores.index``, queried by ``vqe.kernels.index``) as a stand-alone exact search, and
:class:`Grid` adapts it to the :class:`~vqe.nn.base.NearestSite` interface, so that chapter 3
measures exactly the code the learning runs execute. The grid's box is the unit cube of the
observation space grown to hold every site; queries outside it are the grid's business (it
clamps them to its border buckets and widens the search until the best distance is covered).
The store and kernel modules are imported when a grid is built (:func:`available` says whether
they can be).
"""

from __future__ import annotations

import numpy as np

from vqe.nn.base import NearestSite, as_points, as_sites


def available() -> bool:
    """True when the grid's store builder and kernels (vqe.stores.build, vqe.kernels.index)
    can be imported."""
    try:
        import vqe.kernels.index  # noqa: F401
        import vqe.stores.build  # noqa: F401
    except ImportError:
        return False
    return True


class GridIndex:
    """Exact nearest-site search over a fixed site set (the VQE store's candidate grid), for
    tests and the chapter 3 benchmark: ``GridIndex(sites).query(points) -> (Q,) int64``, ties
    to the lowest index. lo, hi: the grid's box (default: the sites' bounding box); cell:
    bucket width in observation units (None: about 4 buckets per site, one bucket above
    vqe.stores.index.GRID_MAX_DIM dimensions); max_buckets: cap on the buckets (None:
    vqe.stores.index.MAX_BUCKETS)."""

    def __init__(self, sites: np.ndarray, lo=None, hi=None, cell: float | None = None,
                 max_buckets: int | None = None):
        from vqe.stores.build import sites_store
        from vqe.stores.index import MAX_BUCKETS

        sites = np.ascontiguousarray(sites, dtype=np.float64)
        lo = sites.min(axis=0) if lo is None else lo
        hi = sites.max(axis=0) if hi is None else hi
        self.store = sites_store(sites, n_actions=1, lo=lo, hi=hi, cell=cell,
                                 max_buckets=MAX_BUCKETS if max_buckets is None
                                 else int(max_buckets), with_q=False)

    @property
    def nbytes(self) -> int:
        st = self.store
        return int(st.sites.nbytes + st.cstart.nbytes + st.cand.nbytes)

    def query(self, points: np.ndarray) -> np.ndarray:
        from vqe.kernels.index import candidate_nearest_batch

        st = self.store
        points = np.ascontiguousarray(points, dtype=np.float64)
        out = np.empty(len(points), dtype=np.int64)
        candidate_nearest_batch(st.sites, int(st.count[0]), st.glo, st.ginv, st.gdims,
                                st.gstride, st.cstart, st.cand, points, out)
        return out


class Grid(NearestSite):
    """Exact search with the project's bucket grid, ties -> lowest index.

    cell: bucket width in observation units (None: the grid's default, as :class:`GridIndex`);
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
        from vqe.stores.index import bounding_box

        self._sites = as_sites(sites)
        dims = self._sites.shape[1]
        lo, hi = bounding_box(self._sites, np.zeros(dims), np.ones(dims))
        self._index = GridIndex(self._sites, lo, hi, cell=self.cell,
                                max_buckets=self.max_buckets)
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
