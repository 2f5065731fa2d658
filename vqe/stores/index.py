"""The project's spatial index: a dense uniform grid of buckets for exact nearest-site search.

Buckets tile a box that holds every site; the kernels (``vqe.kernels.index``) keep per bucket
either the candidate sites that can be nearest to a point of it (fixed site sets) or a linked
list of its sites (growing sets). Exact, with ties going to the lowest site index, like brute
force (``brute_nearest``), its reference.

A fixed set gets about four buckets per site in up to GRID_MAX_DIM dimensions, so a query scans
one to three candidates; above that a single bucket (a scan of every site) is used, since a
grid's bucket count or candidate lists explode with the dimension (the curse of
dimensionality, thesis 2.7, 3.3). The number of buckets is capped at ``max_buckets``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

MAX_BUCKETS = 1 << 22
GRID_MAX_DIM = 4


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


def candidate_lists(sites: np.ndarray, g: GridSpec, chunk: int = 1 << 16):
    """CSR candidate lists (cstart, cand) of every bucket of the grid g.

    A bucket B keeps, in increasing index order, every site s with mindist(B, s) <= U, where
    U = maxdist(B, s_c) for the site s_c nearest B's centre. The nearest site of any point x of
    B is no farther than s_c (so within U) and no closer than its mindist, so it is kept, ties
    included. Candidates are found with a k-d tree (a ball of radius sqrt(U) + half the
    bucket's diagonal around the centre holds them all), then filtered exactly.
    """
    from scipy.spatial import cKDTree

    sites = np.ascontiguousarray(sites, dtype=np.float64)
    tree = cKDTree(sites)
    half_diag = 0.5 * float(np.sqrt(np.sum(g.gh**2)))
    counts = [np.zeros(1, dtype=np.int64)]
    cands = []
    for start in range(0, g.n_buckets, chunk):
        b = np.arange(start, min(start + chunk, g.n_buckets), dtype=np.int64)
        blo = g.glo + ((b[:, None] // g.gstride) % g.gdims) * g.gh
        bhi = blo + g.gh
        centre = blo + 0.5 * g.gh
        _, nearest = tree.query(centre)
        s = sites[nearest]
        bound = np.sum(np.maximum(np.abs(s - blo), np.abs(s - bhi)) ** 2, axis=1)
        # slack for rounding in the kernels' bucket coordinate (a query may sit an ulp outside)
        bound = bound * (1.0 + 1e-9) + 1e-300
        balls = tree.query_ball_point(centre, np.sqrt(bound) + half_diag * (1.0 + 1e-9),
                                      return_sorted=True)
        lens = np.fromiter((len(x) for x in balls), dtype=np.int64, count=len(balls))
        flat = np.concatenate([np.asarray(x, dtype=np.int64) for x in balls])
        owner = np.repeat(np.arange(len(b)), lens)
        gap = np.maximum(np.maximum(blo[owner] - sites[flat], sites[flat] - bhi[owner]), 0.0)
        keep = np.sum(gap**2, axis=1) <= bound[owner]
        cands.append(flat[keep])
        counts.append(np.bincount(owner[keep], minlength=len(b)))
    cstart = np.cumsum(np.concatenate(counts)).astype(np.int64)
    return cstart, np.concatenate(cands).astype(np.int64)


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
    """Exact nearest-site search over a fixed site set (the VQE store's candidate grid), for
    tests and chapter 3 benchmarks: ``GridIndex(sites).query(points) -> (Q,) int64``."""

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
        return int(st.sites.nbytes + st.cstart.nbytes + st.cand.nbytes)

    def query(self, points: np.ndarray) -> np.ndarray:
        from vqe.kernels.index import candidate_nearest_batch

        st = self.store
        points = np.ascontiguousarray(points, dtype=np.float64)
        out = np.empty(len(points), dtype=np.int64)
        candidate_nearest_batch(st.sites, int(st.count[0]), st.glo, st.ginv, st.gdims,
                                st.gstride, st.cstart, st.cand, points, out)
        return out
