"""Candidate lists of a VQE set edited from stage to stage, kept on one grid.

The adaptive stores change their VQE set between chunks (docs/model.md §6): an addition stage
keeps every VQE, in order, and appends new ones; a merge round keeps the unmerged ones, in
order, and appends the merged. The runner builds a store for each set (``vqe.adapt.runner``).
On a grid that stays the same from set to set, a bucket's answer changes only where a site
came or went near it:

- the smallest two squared distances from the bucket's centre and their sites, which decide
  its nearest site and whether it is tied (``vqe.stores.index.nearest_or_tied``), take the
  new sites in, and are found afresh only where one of their two sites went;
- a bucket whose nearest site stayed keeps its list, less the sites that went and renumbered,
  and adds the new sites that pass its test (an old site's test depends only on that nearest
  site and the bucket); a bucket whose nearest site changed is listed afresh.

So the arrays are those ``vqe.stores.index.candidate_lists`` builds for the whole set on that
grid (tests/test_edited_grid.py). The grid is sized for the addition's target count over the
observation box (about 4 buckets a site there; a set that leaves the box is not served:
:meth:`EditedGrid.lists` returns None, and the store builds its own grid). In Model I's
integration trial (31 sets) the lists cost 5-6 ms instead of 8-11 for each set's own grid;
the grid is part of a store's ``store_bytes``, which the adaptive records therefore count for
this grid (docs/interpretations.md, adaptive methods).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from vqe.stores.index import (
    _TIE,
    GRID_MAX_DIM,
    MAX_BUCKETS,
    SCAN_MAX_PAIRS,
    GridSpec,
    _dominated,
    _far,
    _scan_lists,
    centre_distances,
    grid_spec,
    nearest_or_tied,
    spacing_cell,
    swept_centre,
    swept_list,
    take_in,
)


class EditedGrid:
    """One candidate grid for every site set of an adaptive trial: buckets over the
    observation box [lo, hi] (D <= GRID_MAX_DIM) sized like ``vqe.stores.index.spaced_grid``'s
    for ``target`` sites (about 4 buckets a site at the addition's target; more while the set
    is smaller). :meth:`lists` gives each set's lists."""

    def __init__(self, lo, hi, target: int, max_buckets: int = MAX_BUCKETS):
        self.lo, self.hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
        dim = self.lo.shape[0]
        self.grid = None
        if dim <= GRID_MAX_DIM:
            self.grid = grid_spec(self.lo, self.hi, spacing_cell(max(int(target), 1), self.lo,
                                                                 self.hi) / 4.0 ** (1.0 / dim),
                                  max_buckets)
        # the last set listed: (sites, bi, best, si, second, nearest, cstart, cand)
        self._last = None

    def lists(self, sites: np.ndarray, keep: np.ndarray):
        """(GridSpec, cstart, cand) of ``sites`` (S, D) on this grid, the arrays
        ``candidate_lists`` gives there, or None where the grid does not serve the set (a
        site outside the box, more than SCAN_MAX_PAIRS (bucket, site) pairs: the store then
        builds its own). ``keep``: the row of the last set listed that each row continues
        (-1: a new row; ``SiteSet.keep``); a set whose kept rows come first, in their old
        order, is listed from the last one's lists, any other afresh."""
        g = self.grid
        sites = np.ascontiguousarray(sites, np.float64)
        keep = np.ascontiguousarray(keep, np.int64)
        n = sites.shape[0]
        last, self._last = self._last, None
        if g is None or n == 0 or n * g.n_buckets > SCAN_MAX_PAIRS or not _inside(
                sites, self.lo, self.hi):
            return None
        n_rest = -1 if last is None else _kept_first(sites, keep, last[0])
        args = (g.glo, g.gh, g.gdims, g.gstride)
        if n_rest > 0:
            old_to_new = np.full(len(last[0]), -1, np.int64)
            old_to_new[keep[:n_rest]] = np.arange(n_rest)
            bi, best, si, second = (x.copy() for x in last[1:5])
            _follow(sites, n_rest, old_to_new, *args, bi, best, si, second)
        else:
            bi, best, si, second = centre_distances(sites, *args)
        nearest = nearest_or_tied(bi, best, second, _TIE)
        tied = np.flatnonzero(nearest < 0)
        if tied.size:  # the k-d tree names a tied centre's site, as candidate_lists does
            from scipy.spatial import cKDTree

            blo = g.glo + ((tied[:, None] // g.gstride) % g.gdims) * g.gh
            _, nearest[tied] = cKDTree(sites).query(blo + 0.5 * g.gh)
        if n_rest > 0:
            cstart, cand = _edited_lists(sites, n_rest, old_to_new, *args, last[5], nearest,
                                         last[6], last[7])
        else:
            cstart, cand = _scan_lists(sites, *args, nearest)
        self._last = (sites.copy(), bi, best, si, second, nearest, cstart, cand)
        return GridSpec(g.glo.copy(), g.gh.copy(), g.ginv.copy(), g.gdims.copy(),
                        g.gstride.copy()), cstart, cand


@njit(cache=True)
def _inside(sites, lo, hi):
    """Every site in the box [lo, hi] (NaN is not): the grid then holds every site and every
    query (queries outside the box are clamped to it, as the store's own grid would be the
    box grown to hold its sites)."""
    for i in range(sites.shape[0]):
        for d in range(sites.shape[1]):
            if not (lo[d] <= sites[i, d] <= hi[d]):
                return False
    return True


@njit(cache=True, inline="always")
def _next(k, gdims):
    """The next bucket's coordinates k (dimension 0 fastest), in place."""
    for d in range(k.shape[0]):
        k[d] += 1
        if k[d] < gdims[d]:
            return
        k[d] = 0


@njit(cache=True)
def _kept_first(sites, keep, last):
    """The number of kept rows when the rows of ``sites`` continuing rows ``keep`` of
    ``last`` (-1: new) come first, in their old order, at their old places; else -1."""
    n, dim = sites.shape
    n_rest = 0
    while n_rest < n and keep[n_rest] >= 0:
        n_rest += 1
    if n_rest == 0:
        return -1
    for i in range(n_rest, n):
        if keep[i] >= 0:
            return -1
    for i in range(n_rest):
        j = keep[i]
        if j >= last.shape[0] or (i > 0 and j <= keep[i - 1]):
            return -1
        for d in range(dim):
            if sites[i, d] != last[j, d]:
                return -1
    return n_rest


@njit(cache=True)
def _follow(sites, n_rest, old_to_new, glo, gh, gdims, gstride, bi, best, si, second):
    """Each bucket's (bi, best, si, second) (``vqe.stores.index.centre_distances``) carried
    from the last set to ``sites``, whose rows below ``n_rest`` are old rows renumbered by
    ``old_to_new`` (-1: gone) and the rest new: swept afresh where bi or si went, else
    renumbered and the new sites taken in (the same squared distances, so the same two
    smallest whatever order they are met in)."""
    n, dim = sites.shape
    gone = False  # a sweep is needed somewhere: the sites sorted once (not in the loop)
    for b in range(bi.shape[0]):
        gone |= (bi[b] >= 0 and old_to_new[bi[b]] < 0) or (si[b] >= 0 and old_to_new[si[b]] < 0)
    order = np.argsort(sites[:, 0], kind="mergesort") if gone else np.zeros(0, np.int64)
    xs = sites[order, 0]
    c = np.empty(dim)
    kb = np.zeros(dim, np.int64)  # bucket b's coordinates, dimension 0 fastest
    for b in range(bi.shape[0]):
        if b > 0:
            _next(kb, gdims)
        for d in range(dim):  # bucket_centre's operations, without its divisions
            c[d] = (glo[d] + float(kb[d]) * gh[d]) + 0.5 * gh[d]
        one, two = bi[b], si[b]
        one = old_to_new[one] if one >= 0 else -1
        two = old_to_new[two] if two >= 0 else -1
        if (bi[b] >= 0 and one < 0) or (si[b] >= 0 and two < 0):
            bi[b], best[b], si[b], second[b] = swept_centre(sites, order, xs, c)
            continue
        s1, s2 = best[b], second[b]
        for j in range(n_rest, n):
            s = 0.0
            for d in range(dim):
                diff = c[d] - sites[j, d]
                s += diff * diff
            s1, one, s2, two = take_in(s, j, s1, one, s2, two)
        bi[b], best[b], si[b], second[b] = one, s1, two, s2


@njit(cache=True)
def _edited_lists(sites, n_rest, old_to_new, glo, gh, gdims, gstride, nearest_old, nearest,
                  cstart_old, cand_old):
    """``vqe.stores.index._scan_lists(sites, ..., nearest)`` from the last set's lists
    (cstart_old, cand_old, made with nearest_old; rows renumbered by ``old_to_new``, -1:
    gone; rows from ``n_rest`` on new): a bucket whose nearest site stayed keeps the sites of
    its list that stayed (renumbered in order, so still increasing) and appends the new
    sites passing its test (larger than any it lists); any other bucket is swept afresh."""
    n, dim = sites.shape
    nb = nearest.shape[0]
    blo, bhi = np.empty(dim), np.empty(dim)
    cstart = np.zeros(nb + 1, np.int64)
    swept = 0
    for b in range(nb):
        swept += nearest[b] != old_to_new[nearest_old[b]]
    order = np.argsort(sites[:, 0], kind="mergesort") if swept else np.zeros(0, np.int64)
    xs = sites[order, 0]
    # room for every list: the kept ones, the new sites in each, every site in a swept one
    cand = np.empty(cand_old.shape[0] + nb * (n - n_rest) + swept * n, np.int64)
    m = 0
    kb = np.zeros(dim, np.int64)  # bucket b's coordinates, dimension 0 fastest
    for b in range(nb):
        if b > 0:
            _next(kb, gdims)
        for d in range(dim):  # _bucket_box's operations, without its divisions
            blo[d] = glo[d] + float(kb[d]) * gh[d]
            bhi[d] = blo[d] + gh[d]
        c = nearest[b]
        cf = _far(sites, c, blo, bhi)
        ub = cf * (1.0 + 1e-9) + 1e-300
        if c != old_to_new[nearest_old[b]]:
            m = swept_list(sites, order, xs, c, cf, ub, blo, bhi, cand, m)
        else:
            for k in range(cstart_old[b], cstart_old[b + 1]):
                j = old_to_new[cand_old[k]]
                if j >= 0:
                    cand[m] = j
                    m += 1
            for i in range(n_rest, n):  # _scan_lists's test, operation for operation
                t = max(max(blo[0] - sites[i, 0], sites[i, 0] - bhi[0]), 0.0)
                s = t * t
                if s > ub:  # (the rest of the sum only adds)
                    continue
                for d in range(1, dim):
                    t = max(max(blo[d] - sites[i, d], sites[i, d] - bhi[d]), 0.0)
                    s += t * t
                if s <= ub and not _dominated(sites, i, c, blo, bhi, cf):
                    cand[m] = i
                    m += 1
        cstart[b + 1] = m
    return cstart, cand[:m].copy()
