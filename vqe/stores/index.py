"""The project's spatial index: a dense uniform grid of buckets for exact nearest-site search.

Buckets tile a box that holds every site and every query; each bucket keeps a linked list of its
sites (``head``/``nxt``) in increasing index order. A query scans buckets outward from its own
and stops once the best distance is covered (``vqe.kernels.stores.nearest_site``). Exact, with
ties going to the lowest site index, like brute force (``brute_nearest``), its reference.

Bucket width defaults to the mean site spacing (box volume / sites)^(1/D), so a query touches a
few buckets; the number of buckets is capped (``max_buckets``), so in high dimensions the grid
degrades gracefully towards a scan (the curse of dimensionality, thesis 2.7, 3.3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

MAX_BUCKETS = 1 << 22


@dataclass
class GridSpec:
    """Bucket geometry: lower corner, widths, inverse widths, buckets per dim, strides."""

    glo: np.ndarray
    gh: np.ndarray
    ginv: np.ndarray
    gdims: np.ndarray
    gstride: np.ndarray

    @property
    def n_buckets(self) -> int:
        return int(np.prod(self.gdims))


def grid_spec(lo, hi, cell: float, max_buckets: int = MAX_BUCKETS) -> GridSpec:
    """Buckets of width about ``cell`` (>= cell) tiling [lo, hi], at most max_buckets of them."""
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    extent = np.maximum(hi - lo, 1e-12)
    dim = lo.shape[0]
    cell = float(cell)
    while True:
        gdims = np.maximum(1, np.floor(extent / cell)).astype(np.int64)
        if float(np.prod(gdims.astype(np.float64))) <= max_buckets:
            break
        cell *= 2.0 ** (1.0 / dim) * 1.01
    gh = extent / gdims
    gstride = np.ones(dim, dtype=np.int64)
    for d in range(1, dim):
        gstride[d] = gstride[d - 1] * gdims[d - 1]
    return GridSpec(lo.copy(), gh, 1.0 / gh, gdims, gstride)


def spacing_cell(count: int, lo, hi) -> float:
    """Mean site spacing of count sites spread over the box [lo, hi]."""
    extent = np.maximum(np.asarray(hi, float) - np.asarray(lo, float), 1e-12)
    return float(math.exp(np.log(extent).sum() / extent.shape[0]) / max(count, 1) ** (
        1.0 / extent.shape[0]))


def bounding_box(sites: np.ndarray, lo, hi) -> tuple[np.ndarray, np.ndarray]:
    """The box [lo, hi] grown to contain every site."""
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    if len(sites):
        lo = np.minimum(lo, sites.min(axis=0))
        hi = np.maximum(hi, sites.max(axis=0))
    return lo, hi


def brute_nearest(sites: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Reference exact search: index of the nearest site of each point (ties -> lowest)."""
    out = np.empty(len(points), dtype=np.int64)
    for k, x in enumerate(points):
        diff = x[None, :] - sites
        dist = np.zeros(len(sites))
        for d in range(sites.shape[1]):  # same summation order as the kernels
            dist += diff[:, d] * diff[:, d]
        out[k] = int(np.argmin(dist))
    return out


class GridIndex:
    """Exact nearest-site search over a fixed site set, for tests and chapter 3 benchmarks.

    >>> idx = GridIndex(sites, lo, hi); idx.query(points)  # -> (Q,) int64 site indices
    """

    def __init__(self, sites: np.ndarray, lo=None, hi=None, cell: float | None = None,
                 max_buckets: int = MAX_BUCKETS):
        from vqe.stores.build import sites_store

        sites = np.ascontiguousarray(sites, dtype=np.float64)
        lo = sites.min(axis=0) if lo is None else lo
        hi = sites.max(axis=0) if hi is None else hi
        self.store = sites_store(sites, n_actions=1, lo=lo, hi=hi, cell=cell,
                                 max_buckets=max_buckets, with_q=False)

    @property
    def nbytes(self) -> int:
        st = self.store
        return int(st.sites.nbytes + st.head.nbytes + st.nxt.nbytes)

    def query(self, points: np.ndarray) -> np.ndarray:
        from vqe.kernels.stores import nearest_batch

        points = np.ascontiguousarray(points, dtype=np.float64)
        out = np.empty(len(points), dtype=np.int64)
        nearest_batch(self.store, points, out)
        return out
