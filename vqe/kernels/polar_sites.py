"""Irregular VQE sets without atan2 in Model I: a table over (distance, pseudo-angle).

The polar shortcut (``vqe.kernels.polar``) finds lattice cells from the distance and the
pseudo-angle of d = bait - agent turned by minus the heading; it needs cells that are
products of intervals. An irregular 2-D set (jittered, random, an adaptive set between
changes) has Voronoi cells, so here a table does it: bucket (i, k) of ``ptab`` (int16, R x C)
covers the distances x0 in [i / ROWS_PER_UNIT, (i + 1) / ROWS_PER_UNIT) and the pseudo-angles
(``vqe.kernels.polar.pseudo_angle``) in [-2 + 4 k / C, -2 + 4 (k + 1) / C), and holds a site
only where that site is what the exact path (atan2, the observation x, the candidate grid,
docs/model.md §5.5) answers on the bucket's whole observation box, else -1 (the exact path
runs). The box's ends in x1 come from atan2 at build time (``x1_edges``); it is widened by
``WIDEN`` (observation units) on every side, 10^6 times the rounding of either computation
(~1e-15: the distance by multiplication instead of division, the pseudo-angle from the
heading's cos and sin instead of atan2 and the heading).

Certificate (:func:`polar_sites_table`): the exact path answers the nearest site among the
candidates listed by x's grid bucket (ties -> lowest index). Site s answers on a box B when
every grid bucket that B touches lists s and s is nearer than every other site those buckets
list by ``GAP`` (squared observation units, ~10^3 times the rounding of the loop's squared
distances) everywhere on B. |x - s|^2 - |x - t|^2 is affine in x, so on a strip of distances
[a, b] the condition for one t is one bound on x1 (its worst end in x0); the bounds of every t
sharing a bucket with s give the interval of x1 on which s is certified in that strip, cut to
the runs of grid columns whose buckets list s. The buckets inside it get s. The first and last
pseudo-angle columns (the wrap behind the agent, where x1 jumps from ~1 to 0) never hold a
site, nor does anything beyond the table's distances.

Where the loop uses it: untraced turns after a move (the heading's cos and sin are in the
world's memo; ``vqe.kernels.turns``), on 2-D VQE sets that are not lattices, in Model I
(one bait; ``vqe.worlds.baitview``). ``vqe.trial.TrialRunner`` builds it (:func:`build`) for
the store it runs untraced, and it is not counted in ``store_bytes``: the records do not
change. Tested against brute force (tests/test_core_polar_sites.py).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from vqe.kernels.index import bucket_coord
from vqe.kernels.polar import direction_of

ROWS_PER_UNIT = 1024  # distance rows per unit of x0 (a power of two: the row is exact)
COLUMNS = 512  # pseudo-angle columns over (-2, 2] (a power of two)
WIDEN = 1e-9  # observation units added to each side of a bucket's box
GAP = 1e-12  # squared observation units by which the certified site must be nearer
MAX_SITES = int(np.iinfo(np.int16).max)  # the table holds int16 rows
MAX_PAIRS = 1 << 24  # (site, bucket) membership pairs the build may allocate


@njit(cache=True)
def x1_edges(columns):
    """(C + 1,) x1 of each pseudo-angle column edge -2 + 4 k / C: (atan2 + pi) / (2 pi) of
    the direction at that pseudo-angle (``vqe.kernels.polar.direction_of``)."""
    out = np.empty(columns + 1)
    for k in range(columns + 1):
        rx, ry = direction_of(-2.0 + 4.0 * k / columns)
        out[k] = (math.atan2(ry, rx) + math.pi) / (2.0 * math.pi)
    out[0], out[columns] = 0.0, 1.0
    return out


@njit(cache=True, inline="always")
def _edge(glo, gh, gdims, c):
    """Lower x of grid column (row) c: -inf for the first (queries clamp), +inf past the
    last."""
    if c <= 0:
        return -np.inf
    if c >= gdims:
        return np.inf
    return glo + c * gh


@njit(cache=True)
def polar_sites_table(sites, glo, gh, ginv, gdims, cstart, cand, rows, columns, edges, out):
    """Fill ``out`` (rows x columns int16) with the certified site of each bucket, -1 where
    none is (module docstring); sites (S, 2) with their candidate grid (glo, gh, ginv, gdims
    (2,), cstart, cand: vqe.kernels.index), ``edges`` = :func:`x1_edges` (columns)."""
    n = sites.shape[0]
    g0, g1 = gdims[0], gdims[1]
    nb = g0 * g1
    flat = out.reshape(-1)
    flat[:] = -1
    listed = np.zeros((n, nb), np.bool_)
    for b in range(nb):
        for m in range(cstart[b], cstart[b + 1]):
            listed[cand[m], b] = True
    mark = np.full(n, -1, np.int64)
    near = np.empty(n, np.int64)
    # per neighbour t of the site: t - s, the constant of the bound, 1 / (2 (t1 - s1))
    nd0, nd1, nc, ninv = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    ok_col = np.empty(g1, np.bool_)
    k_last = columns - 2  # columns 0 and C - 1 (the wrap behind the agent) stay -1
    sq = np.empty(n)
    for s in range(n):
        sq[s] = sites[s, 0] * sites[s, 0] + sites[s, 1] * sites[s, 1]
    rpu = float(ROWS_PER_UNIT)
    for s in range(n):
        # the grid rows and columns whose buckets list s, and every site they list
        r_lo, r_hi, c_lo, c_hi = g0, -1, g1, -1
        k = 0
        for b in range(nb):
            if listed[s, b]:
                r, c = b % g0, b // g0
                r_lo, r_hi = min(r_lo, r), max(r_hi, r)
                c_lo, c_hi = min(c_lo, c), max(c_hi, c)
                for m in range(cstart[b], cstart[b + 1]):
                    t = cand[m]
                    if t != s and mark[t] != s:
                        mark[t] = s
                        near[k] = t
                        k += 1
        if r_hi < 0:
            continue
        s0, s1 = sites[s, 0], sites[s, 1]
        for q in range(k):
            t = near[q]
            nd0[q] = sites[t, 0] - s0
            nd1[q] = sites[t, 1] - s1
            nc[q] = -GAP - (sq[s] - sq[t])
            ninv[q] = 1.0 / (2.0 * nd1[q]) if nd1[q] != 0.0 else 0.0
        # strips outward from the one holding s, up then down, each way until the first
        # whose interval is empty: the strips where it is not are contiguous (s's certified
        # region is convex: the cell less the GAP)
        home = min(max(int(s0 * rpu), 0), rows - 1) if s0 >= 0.0 else 0
        col_ra, col_rb, k0, k1 = -1, -1, 0, -1
        s16 = np.int16(s)
        for way in range(2):
            i = home if way == 0 else home - 1
            while 0 <= i < rows:
                a = i / rpu - WIDEN
                bb = (i + 1) / rpu + WIDEN
                # x1 interval on which s beats every listed neighbour by GAP on the strip
                lo, hi = -np.inf, np.inf
                for q in range(k):
                    d0 = nd0[q]
                    g = nc[q] - 2.0 * (bb if d0 > 0.0 else a) * d0
                    if nd1[q] > 0.0:
                        hi = min(hi, g * ninv[q])
                    elif nd1[q] < 0.0:
                        lo = max(lo, g * ninv[q])
                    elif g < 0.0:
                        hi = -np.inf
                    if not lo < hi:
                        break
                if not lo < hi:
                    break
                # the row: s in the buckets whose box lies within [lo, hi] in x1 and within
                # runs of grid columns whose buckets, in every grid row the strip touches,
                # list s (written out: a call handed these arrays costs their reference
                # counts, more than the row's work)
                i_next = i + 1 if way == 0 else i - 1
                ra = bucket_coord(a - WIDEN, glo[0], ginv[0], g0)
                rb = bucket_coord(bb + WIDEN, glo[0], ginv[0], g0)
                if ra < r_lo or rb > r_hi:
                    i = i_next
                    continue
                if ra != col_ra or rb != col_rb:  # ok_col for these grid rows
                    for c in range(c_lo, c_hi + 1):
                        ok = True
                        for r in range(ra, rb + 1):
                            if not listed[s, r + g0 * c]:
                                ok = False
                                break
                        ok_col[c] = ok
                    col_ra, col_rb = ra, rb
                c = c_lo
                while c <= c_hi:
                    if not ok_col[c]:
                        c += 1
                        continue
                    e = c
                    while e + 1 <= c_hi and ok_col[e + 1]:
                        e += 1
                    run_lo = max(lo, _edge(glo[1], gh[1], g1, c) + WIDEN)
                    run_hi = min(hi, _edge(glo[1], gh[1], g1, e + 1) - WIDEN)
                    c = e + 1
                    if not run_lo < run_hi:
                        continue
                    # the first column whose box starts at or above run_lo and the last whose
                    # box ends at or below run_hi, walked from the last row's (a few apart)
                    if k1 < 0:  # the site's first row: bisect for a start
                        k0, k1 = np.searchsorted(edges, run_lo), np.searchsorted(edges, run_hi)
                    k0 = min(max(k0, 1), k_last + 1)
                    while k0 > 1 and edges[k0 - 1] - WIDEN >= run_lo:
                        k0 -= 1
                    while k0 <= k_last and edges[k0] - WIDEN < run_lo:
                        k0 += 1
                    k1 = min(max(k1, 0), k_last)
                    while k1 < k_last and edges[k1 + 2] + WIDEN <= run_hi:
                        k1 += 1
                    while k1 >= 1 and edges[k1 + 1] + WIDEN > run_hi:
                        k1 -= 1
                    base = i * columns
                    for kk in range(base + k0, base + k1 + 1):
                        flat[kk] = s16
                i = i_next


@njit(cache=True)
def polar_sites_lookup(ptab, scale, dx, dy, cos_h, sin_h):
    """The table's site for d = (dx, dy) (bait - agent) and the heading's (cos, sin), or -1
    (the exact path then). ``scale`` = ROWS_PER_UNIT / norm. The turn loop writes this out
    (``vqe.kernels.turns``)."""
    u0 = math.sqrt(dx * dx + dy * dy) * scale
    rx = dx * cos_h + dy * sin_h
    ry = dy * cos_h - dx * sin_h
    total = abs(rx) + abs(ry)
    if not (u0 < ptab.shape[0] and total > 0.0):
        return -1
    pa = ry / total
    if rx < 0.0:
        pa = math.copysign(2.0, ry) - pa
    col = min(np.uint64((pa + 2.0) * (ptab.shape[1] * 0.25)), np.uint64(ptab.shape[1] - 1))
    return np.int64(ptab[np.uint64(u0), col])


def rows_for(x0_max: float) -> int:
    """Distance rows covering x0 in [0, x0_max] (at least 1)."""
    return max(1, int(math.ceil(x0_max * ROWS_PER_UNIT)) + 1)


def build(store, x0_max: float, columns: int = COLUMNS) -> np.ndarray:
    """The table (int16, rows x columns) of a 2-D VQE set (``StoreArrays``) for distances
    up to ``x0_max``; an empty (0, 0) table when the set is too large for it."""
    sites = store.sites[: int(store.count[0])]
    nb = int(np.prod(store.gdims))
    if not (0 < sites.shape[0] <= MAX_SITES and sites.shape[1] == 2
            and sites.shape[0] * nb <= MAX_PAIRS):
        return np.zeros((0, 0), np.int16)
    rows = rows_for(x0_max)
    out = np.empty((rows, columns), np.int16)
    polar_sites_table(np.ascontiguousarray(sites), store.glo, store.gh, store.ginv,
                      store.gdims, store.cstart, store.cand, rows, columns, x1_edges(columns),
                      out)
    return out
