"""Spatial index kernels: exact nearest-site search on uniform bucket grids.

Two grids share one geometry (lower corner ``glo``, bucket widths ``gh``, ``ginv = 1/gh``,
buckets per dimension ``gdims``, strides ``gstride``; dimension 0 fastest):

- Candidate grid, for a fixed site set (VQE arrangements, adaptive stores between changes):
  each bucket lists, in increasing index order, the sites that can be nearest to a point of it
  (built by ``vqe.stores.index.candidate_lists``), so a query scans a handful of candidates.
  CSR layout: ``cstart`` (n_buckets + 1,), ``cand``.
- Radius grid, for a growing site set (VQE with radius, thesis 4.3): each bucket lists, in
  increasing index order, every site within the radius (times ``LIST_SLACK``) of the bucket's
  box, so the query's own bucket decides whether a site lies within the radius and which is
  nearest. A site joins the lists of every bucket it is that close to when it is created
  (:func:`radius_insert`). Bucket b's list is ``cand[cstart[b] : cstart[b] + fill[b]]``, in a
  segment of ``segment_slots(fill[b])`` slots; ``cstart[n_buckets]`` counts the slots in use and
  ``fill[n_buckets]`` holds the longest list (the room a turn may need, :func:`list_room`).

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


LIST_SLACK = 1.0 + 1e-6  # radius lists: the radius widened far beyond rounding (~1e-16)
MIN_SEGMENT = 4  # slots of a radius list's first segment


@njit(cache=True)
def segment_slots(f):
    """Slots of the segment holding a radius list of f rows: none for an empty list, else
    the smallest power of two >= f, at least MIN_SEGMENT. A list is full when f equals it."""
    if f == 0:
        return 0
    slots = MIN_SEGMENT
    while slots < f:
        slots *= 2
    return slots


@njit(cache=True)
def list_append(b, j, fill, cstart, cand):
    """Append row j to radius list b. A full list first moves to the end of the slots in use,
    into a segment twice its size (MIN_SEGMENT for an empty list); its old slots stay unused
    until :func:`compact_lists`. The caller makes sure ``cand`` has room (:func:`list_room`)."""
    n_buckets = fill.shape[0] - 1
    f = fill[b]
    if f == segment_slots(f):
        new = cstart[n_buckets]
        end = new + (MIN_SEGMENT if f == 0 else 2 * f)
        if end > cand.shape[0]:  # list_room's bound failed: never write past the array
            raise RuntimeError("radius lists: no room left in cand")
        old = cstart[b]
        for k in range(f):
            cand[new + k] = cand[old + k]
        cstart[b] = new
        cstart[n_buckets] = end
    cand[cstart[b] + f] = j
    fill[b] = f + 1
    if f + 1 > fill[n_buckets]:
        fill[n_buckets] = f + 1


@njit(cache=True, inline="always")
def list_room(longest, touch):
    """Slots of ``cand`` a turn may take when the longest radius list holds ``longest`` rows:
    two new sites, each appended to at most ``touch`` lists, each of which may move to a
    segment of 2 (longest + 1) slots, or MIN_SEGMENT."""
    return 2 * touch * (2 * longest + 2 + MIN_SEGMENT)


@njit(cache=True)
def radius_insert(x, row, r_list, glo, gh, ginv, gdims, gstride, fill, cstart, cand):
    """Add site ``row`` at x to the list of every bucket whose box lies within r_list of x
    (boxes of the first and last bucket of a dimension extend to -inf and +inf: points
    beyond the grid belong to them). Buckets are visited dimension 0 fastest."""
    dim = x.shape[0]
    c_lo = np.empty(dim, dtype=np.int64)
    c_hi = np.empty(dim, dtype=np.int64)
    c = np.empty(dim, dtype=np.int64)
    for d in range(dim):
        c_lo[d] = bucket_coord(x[d] - r_list, glo[d], ginv[d], gdims[d])
        c_hi[d] = bucket_coord(x[d] + r_list, glo[d], ginv[d], gdims[d])
        c[d] = c_lo[d]
    r2 = r_list * r_list
    while True:
        gap2 = 0.0
        cell = 0
        for d in range(dim):
            cell += c[d] * gstride[d]
            low = glo[d] + c[d] * gh[d]
            high = glo[d] + (c[d] + 1) * gh[d]
            if c[d] > 0 and x[d] < low:
                gap2 += (low - x[d]) * (low - x[d])
            elif c[d] < gdims[d] - 1 and x[d] > high:
                gap2 += (x[d] - high) * (x[d] - high)
        if gap2 <= r2:
            list_append(cell, row, fill, cstart, cand)
        d = 0
        while d < dim:
            if c[d] < c_hi[d]:
                c[d] += 1
                break
            c[d] = c_lo[d]
            d += 1
        if d == dim:
            return


@njit(cache=True)
def compact_lists(fill, cstart, cand, out_cstart, out_cand):
    """Copy the radius lists into fresh arrays with no unused slots between segments (each
    list in a segment of ``segment_slots`` slots, in bucket order)."""
    n_buckets = fill.shape[0] - 1
    at = 0
    for b in range(n_buckets):
        out_cstart[b] = at
        for k in range(fill[b]):
            out_cand[at + k] = cand[cstart[b] + k]
        at += segment_slots(fill[b])
    out_cstart[n_buckets] = at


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
