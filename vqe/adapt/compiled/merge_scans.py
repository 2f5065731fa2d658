"""Nearest-site scans of the integration method's merges (thesis chapter 7, docs/model.md
§6.8), compiled, and the over-integration count read off them.

:func:`nearest_sites` is the argmin of ``integrate.greedy_at_reference`` (vqe.adapt.integrate);
:func:`nearest_after_merge` gives the same answers after a round of merges, searching only
what the merges can have changed; :func:`greedy_changes` is
``integrate.greedy_changes_reference``. Exactness: vqe.adapt.compiled.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .site_rows import row_argmax


@njit(cache=True)
def nearest_sites(points, sites):
    """(P,) index of the nearest site of each point (exact; ties -> lowest index).

    Sites are swept in order of their first coordinate outward from the point's, until the
    first coordinate's squared gap alone (the first term of every distance sum) exceeds the
    best distance so far: a site beyond cannot be nearer, nor tie."""
    n = points.shape[0]
    out = np.zeros(n, np.int64)
    if sites.shape[0] == 0:
        return out
    order = np.argsort(sites[:, 0], kind="mergesort")
    xs = sites[order, 0]
    for i in range(n):
        out[i] = _swept(points, i, sites, order, xs)
    return out


@njit(cache=True, inline="always")
def _swept(points, i, sites, order, xs):
    """The nearest site of ``points[i]`` by :func:`nearest_sites`' sweep (``order``: the sites
    by first coordinate, stably; ``xs``: their first coordinates in that order)."""
    dim = points.shape[1]
    m = sites.shape[0]
    x0 = points[i, 0]
    best = np.inf
    bi = m
    start = np.searchsorted(xs, x0)
    for side in range(2):
        r = start if side == 0 else start - 1
        while 0 <= r < m:
            j = order[r]
            diff = x0 - sites[j, 0]
            s = diff * diff
            if s > best:
                break
            for d in range(1, dim):
                diff = points[i, d] - sites[j, d]
                s += diff * diff
            if s < best or (s == best and j < bi):
                best = s
                bi = j
            r = r + 1 if side == 0 else r - 1
    return bi


@njit(cache=True)
def nearest_after_merge(points, near, old_to_new, sites, n_rest):
    """:func:`nearest_sites` of ``points`` in a site set made by merges (``apply_merges``): the
    rows kept from the previous set, in their order, then the merged ones from ``n_rest`` on.
    near: each point's nearest row in the previous set; old_to_new: its row now (-1: merged
    away). A point whose nearest row was kept has it as its nearest kept row (ties: still the
    lowest), so only the merged rows can be nearer (strictly: they come after); any other
    point is searched in full, by :func:`nearest_sites`' sweep. Ties -> lowest index, as
    nearest_sites."""
    n, dim = points.shape
    m = sites.shape[0]
    out = np.empty(n, np.int64)
    order = np.argsort(sites[:, 0], kind="mergesort")  # the sweep's order, as nearest_sites
    xs = sites[order, 0]
    for i in range(n):
        j = old_to_new[near[i]]
        if j < 0:
            out[i] = _swept(points, i, sites, order, xs)
            continue
        best = 0.0
        for d in range(dim):
            diff = points[i, d] - sites[j, d]
            best += diff * diff
        for r in range(n_rest, m):
            s = 0.0
            for d in range(dim):
                diff = points[i, d] - sites[r, d]
                s += diff * diff
            if s < best:
                best = s
                j = r
        out[i] = j
    return out


@njit(cache=True)
def greedy_changes(q0, near0, q1, near1):
    """How many points' greedy action differs between two site sets: the argmax of Q row
    ``near0[i]`` of ``q0`` against that of row ``near1[i]`` of ``q1`` (numpy's argmax: the
    first maximum, or the first NaN). Each set's rows are reduced once, then the points read."""
    g0 = np.empty(q0.shape[0], np.int64)
    for r in range(q0.shape[0]):
        g0[r] = row_argmax(q0, r)
    g1 = np.empty(q1.shape[0], np.int64)
    for r in range(q1.shape[0]):
        g1[r] = row_argmax(q1, r)
    count = 0
    for i in range(near0.shape[0]):
        if g0[near0[i]] != g1[near1[i]]:
            count += 1
    return count
