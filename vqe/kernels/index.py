"""Spatial index kernels: exact nearest-site search on uniform bucket grids.

Two grids share one geometry (lower corner ``glo``, bucket widths ``gh``, ``ginv = 1/gh``,
buckets per dimension ``gdims``, strides ``gstride``; dimension 0 fastest):

- Candidate grid, for a fixed site set (VQE arrangements, adaptive stores between changes):
  each bucket lists, in increasing index order, the sites that can be nearest to a point of it
  (built by ``vqe.stores.index.candidate_lists``), so a query scans a handful of candidates.
  CSR layout: ``cstart`` (n_buckets + 1,), ``cand``.
- Linked-bucket grid, for a growing site set (VQE with radius): ``head`` per bucket, ``nxt`` per
  site; searched outward from the query's bucket (in ``vqe.kernels.turns``).

Distances are summed over dimensions in increasing order everywhere, like the twin.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def bucket_coord(x, glo, ginv, gdims):
    """Bucket coordinate of x along one dimension, clamped to [0, gdims - 1]."""
    c = int(np.floor((x - glo) * ginv))
    if c < 0:
        return 0
    if c >= gdims:
        return gdims - 1
    return c


@njit(cache=True)
def candidate_nearest_batch(sites, count, glo, ginv, gdims, gstride, cstart, cand, points,
                            out):
    """Nearest site of each point via the candidate grid (points inside the grid box), or by
    a scan of every site for points outside it. Ties -> lowest index."""
    dim = glo.shape[0]
    for k in range(points.shape[0]):
        cell = 0
        inside = True
        for d in range(dim):
            c = int(np.floor((points[k, d] - glo[d]) * ginv[d]))
            if c < 0 or c >= gdims[d]:
                inside = False
            cell += bucket_coord(points[k, d], glo[d], ginv[d], gdims[d]) * gstride[d]
        best = np.inf
        besti = -1
        lo, hi = (cstart[cell], cstart[cell + 1]) if inside else (0, count)
        for m in range(lo, hi):
            j = cand[m] if inside else m
            dist = 0.0
            for d in range(dim):
                diff = points[k, d] - sites[j, d]
                dist += diff * diff
            if dist < best:
                best = dist
                besti = j
        out[k] = besti
