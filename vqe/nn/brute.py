"""Brute force: the exact reference every other method is checked against (thesis 3.3).

Each query computes its squared distance to every site, summed over dimensions in index order,
and keeps the first minimum (ties -> lowest site index). Cost per query: N * D multiply-adds.
:func:`nearest_numpy` is the plain-numpy twin of the compiled kernel, with the same summation
order, so the two agree bit for bit.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from vqe.nn.base import NearestSite, as_points, as_sites


@njit(cache=True, inline="always")
def sqdist(sites, i, points, q):
    """Squared Euclidean distance between site i and point q, summed over d = 0, 1, ... in order."""
    acc = 0.0
    for d in range(sites.shape[1]):
        diff = points[q, d] - sites[i, d]
        acc += diff * diff
    return acc


@njit(cache=True)
def nearest_kernel(sites, points, out):
    """Write into out[q] the lowest index among the sites nearest to points[q]."""
    nearest_dist_kernel(sites, points, out, np.empty(points.shape[0]))


@njit(cache=True)
def nearest_dist_kernel(sites, points, out_i, out_d):
    """Like :func:`nearest_kernel`, also writing the squared distance to out_d[q]."""
    n = sites.shape[0]
    for q in range(points.shape[0]):
        best = np.inf
        best_i = -1
        for i in range(n):
            dist = sqdist(sites, i, points, q)
            if dist < best:
                best = dist
                best_i = i
        out_i[q] = best_i
        out_d[q] = best


@njit(cache=True)
def rerank_kernel(sites, points, rows, cand, offsets, out):
    """Exact nearest among candidate sets: for k, point rows[k], candidates
    cand[offsets[k]:offsets[k+1]] (any order, duplicates allowed); ties -> lowest index."""
    for k in range(rows.shape[0]):
        q = rows[k]
        best = np.inf
        best_i = -1
        for j in range(offsets[k], offsets[k + 1]):
            i = cand[j]
            dist = sqdist(sites, i, points, q)
            if dist < best or (dist == best and i < best_i):
                best = dist
                best_i = i
        out[q] = best_i


@njit(cache=True)
def nearest_other_kernel(sites, sample, out):
    """out[j] = squared distance from sites[sample[j]] to its nearest other site."""
    for j in range(sample.shape[0]):
        s = sample[j]
        best = np.inf
        for i in range(sites.shape[0]):
            if i != s:
                dist = sqdist(sites, i, sites, s)
                if dist < best:
                    best = dist
        out[j] = best


def median_spacing(sites: np.ndarray, rng: np.random.Generator, sample: int = 256) -> float:
    """Median distance (observation units) from up to ``sample`` sites, drawn without
    replacement by ``rng``, to their nearest other site; 1.0 when that is 0 or undefined
    (a single site, or duplicates), so that scales derived from it stay positive."""
    n = sites.shape[0]
    if n < 2:
        return 1.0
    pick = np.sort(rng.choice(n, size=min(n, sample), replace=False)).astype(np.int64)
    d2 = np.empty(pick.shape[0])
    nearest_other_kernel(np.ascontiguousarray(sites, dtype=np.float64), pick, d2)
    r = float(np.sqrt(np.median(d2)))
    return r if r > 0.0 else 1.0


def sqdist_numpy(sites: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(M, N) squared distances, summed over dimensions in index order (the kernels' order)."""
    acc = np.zeros((points.shape[0], sites.shape[0]))
    for d in range(sites.shape[1]):
        diff = points[:, d, None] - sites[None, :, d]
        acc += diff * diff
    return acc


def nearest_numpy(sites: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Plain-numpy twin of :func:`nearest_kernel` (argmin keeps the first minimum)."""
    return np.argmin(sqdist_numpy(sites, points), axis=1).astype(np.int64)


class BruteForce(NearestSite):
    """Exact search by scanning every site (compiled; single thread). Memory: the sites only."""

    name = "brute"
    exact = True

    def __init__(self) -> None:
        self._sites = None

    def build(self, sites: np.ndarray) -> BruteForce:
        self._sites = as_sites(sites)
        return self

    def query(self, points: np.ndarray) -> np.ndarray:
        self._require_built()
        points = as_points(points, self.dims)
        out = np.empty(points.shape[0], dtype=np.int64)
        nearest_kernel(self._sites, points, out)
        return out

    def query_with_distance(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(M,) int64 indices and (M,) float64 squared distances to them."""
        self._require_built()
        points = as_points(points, self.dims)
        out_i = np.empty(points.shape[0], dtype=np.int64)
        out_d = np.empty(points.shape[0], dtype=np.float64)
        nearest_dist_kernel(self._sites, points, out_i, out_d)
        return out_i, out_d

    @property
    def nbytes(self) -> int:
        return int(self._sites.nbytes) if self._sites is not None else 0
