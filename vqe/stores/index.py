"""The project's spatial index: a dense uniform grid of buckets for exact nearest-site search.

Buckets tile a box that holds every site; the kernels (``vqe.kernels.index``) keep per bucket
either the candidate sites that can be nearest to a point of it (fixed site sets) or the sites
within the radius of it (VQE with radius, a growing set). Exact, with ties going to the lowest
site index, like brute force (``brute_nearest``), its reference. The store builders
(``vqe.stores.build``) make the grids; ``vqe.nn.grid.GridIndex`` is the same grid as a
stand-alone nearest-site search (chapter 3).

A fixed set gets about four buckets per site in up to GRID_MAX_DIM dimensions, so a query scans
one to four candidates; above that a single bucket (a scan of every site) is used, since a
grid's bucket count or candidate lists explode with the dimension (the curse of
dimensionality, thesis 2.7, 3.3). The number of buckets is capped at ``max_buckets``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

MAX_BUCKETS = 1 << 22
GRID_MAX_DIM = 4
# candidate_lists builds by a compiled scan of every (bucket, site) pair up to this many pairs
# (small sets: the adaptive stores rebuild their grid at every stage), else with a k-d tree
SCAN_MAX_PAIRS = 1 << 22
_TIE = 1e-12  # relative gap below which two sites count as tied for a bucket centre
# a site is dropped from a bucket's list when the site nearest the bucket's centre is nearer to
# every point of the bucket by this much relative to their squared distances (rounding: ~1e-16)
_DOMINANCE = 1e-9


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
    """Buckets of width about ``cell`` (>= cell) tiling [lo, hi], at most max_buckets of them
    (the width is widened until they fit)."""
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    extent = np.maximum(hi - lo, 1e-12)
    dim = lo.shape[0]
    cell = float(cell)
    while True:
        fits, gh, ginv, gdims, gstride = _grid_geometry(extent, cell, float(max_buckets))
        if fits:
            return GridSpec(lo.copy(), gh, ginv, gdims, gstride)
        cell *= 2.0 ** (1.0 / dim) * 1.01


@njit(cache=True)
def _grid_geometry(extent, cell, max_buckets):
    """Buckets of width ``cell`` or a little more over a box of sides ``extent``: (fits, gh,
    ginv, gdims, gstride), per dimension max(1, floor(extent / cell)) buckets of width extent
    / that; fits is False (and the rest unset) when they would be more than max_buckets."""
    dim = extent.shape[0]
    gdims = np.empty(dim, np.int64)
    gstride = np.ones(dim, np.int64)
    gh, ginv = np.empty(dim), np.empty(dim)
    prod = 1.0
    for d in range(dim):
        prod *= max(1.0, np.floor(extent[d] / cell))
    if not prod <= max_buckets:
        return False, gh, ginv, gdims, gstride
    for d in range(dim):
        gdims[d] = np.int64(max(1.0, np.floor(extent[d] / cell)))
        gh[d] = extent[d] / gdims[d]
        ginv[d] = 1.0 / gh[d]
        if d > 0:
            gstride[d] = gstride[d - 1] * gdims[d - 1]
    return True, gh, ginv, gdims, gstride


def candidate_lists(sites: np.ndarray, g: GridSpec, chunk: int = 1 << 16):
    """CSR candidate lists (cstart, cand) of every bucket of the grid g (see
    :func:`candidate_lists_reference`, the k-d tree build, for what a bucket keeps).

    Small sets (at most SCAN_MAX_PAIRS bucket-site pairs, up to GRID_MAX_DIM dimensions) are
    built by a compiled scan (:func:`_scan_nearest`, :func:`_scan_lists`) that gives the
    reference's arrays exactly: the site nearest a bucket's centre is the tree's whenever it is
    nearer than every other by a relative margin (1e-12, far above rounding); the few buckets
    without such a margin (ties) ask the tree, as the reference does. Every other quantity is
    the reference's, operation for operation (sums over at most 4 dimensions in increasing
    order, as numpy's reductions over < 8 terms); the reference's ball query only narrows the
    exact test, so the lists are the sites passing the test, in increasing order.
    """
    sites = np.ascontiguousarray(sites, dtype=np.float64)
    count, dim = sites.shape
    if count == 0 or dim > GRID_MAX_DIM:
        return candidate_lists_reference(sites, g, chunk)
    if g.n_buckets * count > SCAN_MAX_PAIRS:
        return _lists_by_buckets(sites, g, chunk)
    return _lists_after_ties(sites, g, _scan_nearest(sites, g.glo, g.gh, g.gdims, g.gstride,
                                                     _TIE))


def _lists_after_ties(sites: np.ndarray, g: GridSpec, nearest: np.ndarray):
    """The compiled scan's lists (:func:`_scan_lists`) once the k-d tree has named the nearest
    site of every tied bucket centre (``nearest`` -1), as the reference does."""
    tied = np.flatnonzero(nearest < 0)
    if tied.size:
        from scipy.spatial import cKDTree

        blo = g.glo + ((tied[:, None] // g.gstride) % g.gdims) * g.gh
        _, nearest[tied] = cKDTree(sites).query(blo + 0.5 * g.gh)
    return _scan_lists(sites, g.glo, g.gh, g.gdims, g.gstride, nearest)


def _lists_by_buckets(sites: np.ndarray, g: GridSpec, chunk: int = 1 << 16):
    """:func:`candidate_lists_reference`'s arrays for a large set in few dimensions: the same
    k-d tree names each bucket centre's nearest site (ties broken as the reference's), then a
    compiled kernel (:func:`_bucket_lists`) tests only the sites binned in the buckets near
    each bucket, instead of the reference's ball of candidates filtered in numpy (a 10^5-site
    set in 4-D: 30-80 s there)."""
    from scipy.spatial import cKDTree

    tree = cKDTree(sites)
    nearest = np.empty(g.n_buckets, dtype=np.int64)
    for start in range(0, g.n_buckets, chunk):
        b = np.arange(start, min(start + chunk, g.n_buckets), dtype=np.int64)
        blo = g.glo + ((b[:, None] // g.gstride) % g.gdims) * g.gh
        _, nearest[b] = tree.query(blo + 0.5 * g.gh)
    return _bucket_lists(sites, g.glo, g.gh, g.ginv, g.gdims, g.gstride, nearest)


@njit(cache=True)
def _bucket_lists(sites, glo, gh, ginv, gdims, gstride, nearest):
    """The reference's lists given each bucket's nearest site (:func:`_scan_lists`'s exact
    test, operation for operation), with the sites binned into the grid's own buckets. A site
    can pass bucket b's test only if each coordinate lies within sqrt(bound) of b's box, so
    only the buckets of that box are visited, by rows along dimension 0 (whose sites are
    contiguous in the binned order), a row only when its bucket in the other dimensions can be
    that near; the distances are widened by a relative 1e-9 of a bucket, far above the binning's
    rounding. Each list is sorted into increasing order."""
    n, dim = sites.shape
    nb = nearest.shape[0]
    home = np.empty(n, np.int64)  # bin the sites (counting sort: increasing index in a bucket)
    for i in range(n):
        h = 0
        for d in range(dim):
            k = int(np.floor((sites[i, d] - glo[d]) * ginv[d]))
            h += min(max(k, 0), gdims[d] - 1) * gstride[d]
        home[i] = h
    bstart = np.zeros(nb + 1, np.int64)
    for i in range(n):
        bstart[home[i] + 1] += 1
    for b in range(nb):
        bstart[b + 1] += bstart[b]
    fill = bstart[:-1].copy()
    binned = np.empty(n, np.int64)
    for i in range(n):
        binned[fill[home[i]]] = i
        fill[home[i]] += 1
    near = np.empty((n, dim))  # the sites in binned order: the scans read them in sequence
    for r in range(n):
        for d in range(dim):
            near[r, d] = sites[binned[r], d]
    blo, bhi = np.empty(dim), np.empty(dim)
    kb = np.empty(dim, np.int64)
    klo, khi, k = np.empty(dim, np.int64), np.empty(dim, np.int64), np.empty(dim, np.int64)
    cstart = np.zeros(nb + 1, np.int64)
    cand = np.empty(max(16, 8 * nb), np.int64)
    m = 0
    for b in range(nb):
        _bucket_box(b, glo, gh, gdims, gstride, blo, bhi)
        c = nearest[b]
        cf = _far(sites, c, blo, bhi)
        ub = cf * (1.0 + 1e-9) + 1e-300
        reach = np.sqrt(ub)
        for d in range(dim):
            kb[d] = (b // gstride[d]) % gdims[d]
            slack = reach + 1e-9 * gh[d]
            klo[d] = max(int(np.floor((blo[d] - slack - glo[d]) * ginv[d])), 0)
            khi[d] = min(int(np.floor((bhi[d] + slack - glo[d]) * ginv[d])), gdims[d] - 1)
            k[d] = klo[d]
        m0 = m
        while True:
            # a lower bound of the distance from b's box to a site binned in row k[1:]
            low = 0.0
            for d in range(1, dim):
                off = abs(k[d] - kb[d]) - 1
                if off > 0:
                    t = off * gh[d] * (1.0 - 1e-9)
                    low += t * t
            if low <= ub:
                h = 0
                for d in range(1, dim):
                    h += k[d] * gstride[d]
                # dimension 0 within what the row leaves of the bound (widened likewise)
                rest = np.sqrt(max(ub - low, 0.0) + 1e-9 * ub) + 1e-9 * gh[0]
                r0 = max(int(np.floor((blo[0] - rest - glo[0]) * ginv[0])), klo[0])
                r1 = min(int(np.floor((bhi[0] + rest - glo[0]) * ginv[0])), khi[0])
                for r in range(bstart[h + r0], bstart[h + r1 + 1]):
                    s = 0.0
                    for d in range(dim):
                        t = max(max(blo[d] - near[r, d], near[r, d] - bhi[d]), 0.0)
                        s += t * t
                    if s <= ub and not _dominated_by(near, r, sites, c, blo, bhi, cf):
                        i = binned[r]
                        if m == cand.shape[0]:
                            grown = np.empty(2 * m, np.int64)
                            grown[:m] = cand
                            cand = grown
                        cand[m] = i
                        m += 1
            d = 1  # the next row of the box klo..khi in dimensions 1, 2, ...
            while d < dim:
                k[d] += 1
                if k[d] <= khi[d]:
                    break
                k[d] = klo[d]
                d += 1
            if d >= dim:
                break
        cand[m0:m] = np.sort(cand[m0:m])
        cstart[b + 1] = m
    return cstart, cand[:m].copy()


@njit(cache=True)
def _bucket_box(b, glo, gh, gdims, gstride, blo, bhi):
    """The reference's bucket box: blo = glo + coord * gh, bhi = blo + gh."""
    for d in range(glo.shape[0]):
        blo[d] = glo[d] + float((b // gstride[d]) % gdims[d]) * gh[d]
        bhi[d] = blo[d] + gh[d]


@njit(cache=True)
def _scan_nearest(sites, glo, gh, gdims, gstride, tie):
    """Per bucket, the site nearest its centre (lowest index), or -1 when another site is
    within a relative ``tie`` of it (the caller asks the k-d tree, as the reference does):
    :func:`nearest_or_tied` of :func:`centre_distances`."""
    bi, best, _, second = centre_distances(sites, glo, gh, gdims, gstride)
    return nearest_or_tied(bi, best, second, tie)


@njit(cache=True)
def nearest_or_tied(bi, best, second, tie):
    """Per bucket, its nearest site ``bi`` unless the second distance is within a relative
    ``tie`` of the best (squared distances), else -1."""
    out = np.empty(bi.shape[0], np.int64)
    for b in range(bi.shape[0]):
        out[b] = bi[b] if second[b] > best[b] * (1.0 + tie) else -1
    return out


@njit(cache=True)
def centre_distances(sites, glo, gh, gdims, gstride):
    """Per bucket, the smallest two squared distances from its centre to a site, best and
    second, and sites bi and si at them (-1 where there is none): exact whatever order the
    sites are met in (the same sums), so that they decide the nearest site and its ties
    (:func:`nearest_or_tied`). Returns (bi, best, si, second), see :func:`swept_centre`."""
    n, dim = sites.shape
    nb = 1
    for d in range(dim):
        nb *= gdims[d]
    bi, si = np.empty(nb, np.int64), np.empty(nb, np.int64)
    best, second = np.empty(nb), np.empty(nb)
    order = np.argsort(sites[:, 0], kind="mergesort")
    xs = sites[order, 0]
    c = np.empty(dim)
    for b in range(nb):
        bucket_centre(b, glo, gh, gdims, gstride, c)
        bi[b], best[b], si[b], second[b] = swept_centre(sites, order, xs, c)
    return bi, best, si, second


@njit(cache=True, inline="always")
def bucket_centre(b, glo, gh, gdims, gstride, c):
    """The centre of bucket b into c: its box's lower corner (:func:`_bucket_box`) + gh / 2."""
    for d in range(glo.shape[0]):
        c[d] = (glo[d] + float((b // gstride[d]) % gdims[d]) * gh[d]) + 0.5 * gh[d]


@njit(cache=True, inline="always")
def swept_centre(sites, order, xs, c):
    """(bi, best, si, second) of the point c (:func:`centre_distances`): the sites swept in
    order of their first coordinate (``order``; ``xs`` those coordinates) outward from c's,
    until that coordinate's squared gap alone (a lower bound of the distance sum) exceeds the
    second smallest distance so far: no site beyond can change the nearest two."""
    n, dim = sites.shape
    best = np.inf
    second = np.inf
    bi = -1
    si = -1
    start = np.searchsorted(xs, c[0])
    for side in range(2):
        r = start if side == 0 else start - 1
        while 0 <= r < n:
            j = order[r]
            diff = c[0] - sites[j, 0]
            s = diff * diff
            if s > second:
                break
            for d in range(1, dim):
                diff = c[d] - sites[j, d]
                s += diff * diff
            best, bi, second, si = take_in(s, j, best, bi, second, si)
            r = r + 1 if side == 0 else r - 1
    return bi, best, si, second


@njit(cache=True, inline="always")
def take_in(s, j, best, bi, second, si):
    """The two smallest squared distances (best at site bi, second at si) with site j's s
    taken in: (best, bi, second, si). A tie with best goes to second (the first site met at
    the smallest stays bi)."""
    if s < best:
        return s, j, best, bi
    if s < second:
        return best, bi, s, j
    return best, bi, second, si


@njit(cache=True, inline="always")
def _dominated(sites, i, c, blo, bhi, c_far):
    """Site c is nearer than site i to every point of the box [blo, bhi], by a margin of
    _DOMINANCE times the sum of their largest squared distances to the box (c_far: site c's),
    so that site i is never the nearest there, nor tied. |x - c|^2 - |x - i|^2 is linear in x;
    its largest value over the box, at the corner x_d = bhi_d where i_d >= c_d, else blo_d, is
    sum((i_d - c_d) * (2 x_d - i_d - c_d)), in increasing d."""
    return _dominated_by(sites, i, sites, c, blo, bhi, c_far)


@njit(cache=True, inline="always")
def _far(sites, j, blo, bhi):
    """Squared distance from site j to the farthest point of the box [blo, bhi]: the sum of
    max(|s_j - blo|, |s_j - bhi|) ** 2 in increasing d, as the reference's c_far."""
    u = 0.0
    for d in range(blo.shape[0]):
        t = max(abs(sites[j, d] - blo[d]), abs(sites[j, d] - bhi[d]))
        u += t * t
    return u


@njit(cache=True, inline="always")
def _dominated_by(xs, r, sites, c, blo, bhi, c_far):
    """:func:`_dominated` for the site held in row r of xs (xs is sites, or a copy of its
    rows in another order)."""
    gap = 0.0
    far = 0.0
    for d in range(blo.shape[0]):
        w = xs[r, d] - sites[c, d]
        x = bhi[d] if w >= 0.0 else blo[d]
        gap += w * (2.0 * x - xs[r, d] - sites[c, d])
        t = max(abs(xs[r, d] - blo[d]), abs(xs[r, d] - bhi[d]))
        far += t * t
    return gap + _DOMINANCE * (far + c_far) < 0.0


@njit(cache=True)
def _scan_lists(sites, glo, gh, gdims, gstride, nearest):
    """The reference's lists given each bucket's nearest site s_c: every site s with
    sum(max(blo - s, s - bhi, 0) ** 2) <= bound, bound = sum(max(|s_c - blo|, |s_c - bhi|) ** 2)
    * (1 + 1e-9) + 1e-300, that s_c does not dominate (:func:`_dominated`), in increasing
    order. Sites are swept in order of their first
    coordinate outward from the bucket's range, until that coordinate's squared gap alone (a
    lower bound of the sum) exceeds the bound. One sweep fills the lists into a buffer with
    room for every (bucket, site) pair (at most SCAN_MAX_PAIRS, allocated but touched only as
    far as the lists go); a count-then-fill pair of sweeps took twice as long."""
    n, dim = sites.shape
    nb = nearest.shape[0]
    order = np.argsort(sites[:, 0], kind="mergesort")
    xs = sites[order, 0]
    blo, bhi = np.empty(dim), np.empty(dim)
    cstart = np.zeros(nb + 1, np.int64)
    bound = np.empty(nb)
    c_far = np.empty(nb)
    for b in range(nb):
        _bucket_box(b, glo, gh, gdims, gstride, blo, bhi)
        u = _far(sites, nearest[b], blo, bhi)
        c_far[b] = u
        bound[b] = u * (1.0 + 1e-9) + 1e-300
    cand = np.empty(nb * n, np.int64)  # room for every pair (untouched beyond the lists)
    m = 0
    for b in range(nb):
        _bucket_box(b, glo, gh, gdims, gstride, blo, bhi)
        m = swept_list(sites, order, xs, nearest[b], c_far[b], bound[b], blo, bhi, cand, m)
        cstart[b + 1] = m
    return cstart, cand[:m].copy()


@njit(cache=True, inline="always")
def swept_list(sites, order, xs, c, cf, ub, blo, bhi, cand, m):
    """:func:`_scan_lists`'s list of one bucket (box [blo, bhi], centre site c with its c_far
    cf and bound ub; ``order`` the sites by first coordinate, ``xs`` those coordinates),
    written at cand[m:] in increasing order; returns its end."""
    n, dim = sites.shape
    start = np.searchsorted(xs, blo[0])
    m0 = m
    blo0, bhi0 = blo[0], bhi[0]
    blo1, bhi1 = (blo[1], bhi[1]) if dim > 1 else (0.0, 0.0)
    for side in range(2):
        r = start if side == 0 else start - 1
        while 0 <= r < n:
            i = order[r]
            t = max(max(blo0 - sites[i, 0], sites[i, 0] - bhi0), 0.0)
            s = t * t
            if s > ub:
                break
            if dim == 2:  # the models' case, written out
                t = max(max(blo1 - sites[i, 1], sites[i, 1] - bhi1), 0.0)
                s += t * t
            else:
                for d in range(1, dim):
                    t = max(max(blo[d] - sites[i, d], sites[i, d] - bhi[d]), 0.0)
                    s += t * t
            if s <= ub and not _dominated(sites, i, c, blo, bhi, cf):
                k = m  # insertion: the bucket's list in increasing order
                while k > m0 and cand[k - 1] > i:
                    cand[k] = cand[k - 1]
                    k -= 1
                cand[k] = i
                m += 1
            r = r + 1 if side == 0 else r - 1
    return m


@njit(cache=True)
def _box(sites, lo, hi):
    """:func:`bounding_box` (min / max are exact) and the extent grid_spec and spacing_cell
    take of it, ``max(ghi - glo, 1e-12)``: (glo, ghi, extent)."""
    n, dim = sites.shape
    glo, ghi, extent = lo.copy(), hi.copy(), np.empty(dim)
    for d in range(dim):
        for i in range(n):
            glo[d] = min(glo[d], sites[i, d])
            ghi[d] = max(ghi[d], sites[i, d])
        extent[d] = max(ghi[d] - glo[d], 1e-12)
    return glo, ghi, extent


@njit(cache=True)
def _grid_scan(sites, glo, extent, cell, max_buckets, max_pairs, tie):
    """:func:`grid_spec`'s first width (:func:`_grid_geometry`) and the compiled scan of
    :func:`candidate_lists` in one call, the same arrays. Returns (status, gh,
    ginv, gdims, gstride, nearest, cstart, cand): status 1, all of them; 2, a bucket centre is
    tied (``nearest`` -1 there: the k-d tree decides, then :func:`_scan_lists`); 0, the
    general path is needed (the first width gives more than max_buckets buckets, or the grid
    more than max_pairs (bucket, site) pairs)."""
    n = sites.shape[0]
    z = np.zeros(0, np.int64)
    fits, gh, ginv, gdims, gstride = _grid_geometry(extent, cell, max_buckets)
    if not fits:
        return 0, gh, ginv, gdims, gstride, z, z, z
    nb = 1
    for d in range(gdims.shape[0]):
        nb *= gdims[d]
    if nb * n > max_pairs:
        return 0, gh, ginv, gdims, gstride, z, z, z
    nearest = _scan_nearest(sites, glo, gh, gdims, gstride, tie)
    for b in range(nb):
        if nearest[b] < 0:
            return 2, gh, ginv, gdims, gstride, nearest, z, z
    cstart, cand = _scan_lists(sites, glo, gh, gdims, gstride, nearest)
    return 1, gh, ginv, gdims, gstride, nearest, cstart, cand


def spaced_grid(sites: np.ndarray, lo, hi, max_buckets: int = MAX_BUCKETS):
    """The grid and candidate lists of a fixed set as :func:`vqe.stores.build.sites_store`
    makes them by default -- about 4 buckets per site over ``bounding_box(sites, lo, hi)``
    (:func:`spacing_cell`, :func:`grid_spec`), lists by :func:`candidate_lists` -- in two
    compiled calls: (GridSpec, cstart, cand), the same arrays (ties at bucket centres are
    asked of the k-d tree, as candidate_lists does). For a non-empty set of at most
    GRID_MAX_DIM dimensions (float64, C order); None when the set needs the general path (a
    widened grid, or too many pairs for the scan).

    The adaptive stores rebuild their grid at every stage (small sets, ~0.3 ms in numpy
    calls, as long as the scans): this keeps only the logarithm of spacing_cell in numpy
    (its SIMD log, which a compiled log need not match to the last bit)."""
    count, dim = sites.shape
    glo, _, extent = _box(sites, np.asarray(lo, np.float64), np.asarray(hi, np.float64))
    cell = _spacing(count, extent) / 4.0 ** (1.0 / dim)
    status, gh, ginv, gdims, gstride, nearest, cstart, cand = _grid_scan(
        sites, glo, extent, cell, float(max_buckets), SCAN_MAX_PAIRS, _TIE)
    if status == 0:
        return None
    g = GridSpec(glo, gh, ginv, gdims, gstride)
    if status == 2:
        cstart, cand = _lists_after_ties(sites, g, nearest)
    return g, cstart, cand


def candidate_lists_reference(sites: np.ndarray, g: GridSpec, chunk: int = 1 << 16):
    """CSR candidate lists (cstart, cand) of every bucket of the grid g.

    A bucket B keeps, in increasing index order, every site s with mindist(B, s) <= U, where
    U = maxdist(B, s_c) for the site s_c nearest B's centre, unless s_c is nearer than s to
    every point of B (by a margin far beyond rounding, :func:`_dominated`). The nearest site of
    any point x of B is no farther than s_c (so within U), no closer than its mindist, and at
    least as near as s_c at x, so it is kept, ties included. Candidates are found with a k-d
    tree (a ball of radius sqrt(U) + half the bucket's diagonal around the centre holds them
    all), then filtered exactly. The dominance test halves the lists of irregular sets (a
    merged Model I set: 5.3 to 2.7 sites a bucket; a 20 x 20 lattice rotated 30 degrees: 4.6
    to 2.8) and leaves a lattice's alone (its buckets touch the cells' edges, where sites tie).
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
        c_far = np.sum(np.maximum(np.abs(s - blo), np.abs(s - bhi)) ** 2, axis=1)
        # slack for rounding in the kernels' bucket coordinate (a query may sit an ulp outside)
        bound = c_far * (1.0 + 1e-9) + 1e-300
        balls = tree.query_ball_point(centre, np.sqrt(bound) + half_diag * (1.0 + 1e-9),
                                      return_sorted=True)
        lens = np.fromiter((len(x) for x in balls), dtype=np.int64, count=len(balls))
        flat = np.concatenate([np.asarray(x, dtype=np.int64) for x in balls])
        owner = np.repeat(np.arange(len(b)), lens)
        gap = np.maximum(np.maximum(blo[owner] - sites[flat], sites[flat] - bhi[owner]), 0.0)
        keep = np.sum(gap**2, axis=1) <= bound[owner]
        keep &= ~_dominated_reference(sites[flat], s[owner], blo[owner], bhi[owner],
                                      c_far[owner])
        cands.append(flat[keep])
        counts.append(np.bincount(owner[keep], minlength=len(b)))
    cstart = np.cumsum(np.concatenate(counts)).astype(np.int64)
    return cstart, np.concatenate(cands).astype(np.int64)


def _dominated_reference(si, sc, blo, bhi, c_far):
    """:func:`_dominated` for rows of sites si, sc and boxes [blo, bhi] (the same operations
    in the same order)."""
    w = si - sc
    x = np.where(w >= 0.0, bhi, blo)
    terms = w * (2.0 * x - si - sc)
    far_terms = np.maximum(np.abs(si - blo), np.abs(si - bhi)) ** 2
    gap = np.zeros(len(si))
    far = np.zeros(len(si))
    for d in range(si.shape[1]):
        gap += terms[:, d]
        far += far_terms[:, d]
    return gap + _DOMINANCE * (far + c_far) < 0.0


def spacing_cell(count: int, lo, hi) -> float:
    """Mean site spacing of count sites spread over the box [lo, hi]."""
    return _spacing(count, np.maximum(np.asarray(hi, float) - np.asarray(lo, float), 1e-12))


def _spacing(count: int, extent: np.ndarray) -> float:
    """Mean site spacing of count sites spread over a box of sides ``extent`` (> 0): the
    geometric mean side over count ** (1 / D)."""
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

