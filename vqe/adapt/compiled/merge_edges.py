"""The edges of the integration method's merge rounds (thesis chapter 7, docs/model.md §6.8),
compiled: the Delaunay edges read off qhull's simplices, and a round's choice of pairs among
them.

:func:`simplex_edges` is ``vqe.adapt.integrate.simplex_edges_reference`` (the unique sorted
vertex pairs of the simplices: integers only, exact in any dimension); :func:`choose_merges`
is ``vqe.adapt.integrate.choose_merges_reference`` (conditions 3-5 of a round applied to the
edges, shortest first). Exactness: vqe.adapt.compiled (edge lengths summed over dimensions in
increasing order, as the twin's row sums over at most 7 dimensions).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def simplex_edges(simplices, n_sites):
    """(E, 2) int64 unique pairs i < j of vertices sharing a simplex, in lexicographic order.

    simplices: (T, K) vertex rows of ``n_sites`` sites (qhull's ``Delaunay.simplices``). Each
    pair is put in the bucket of its smaller vertex; a bucket is sorted (insertion: a vertex
    has a handful of neighbours) and its repeats dropped (an interior edge has two
    simplices)."""
    t, k = simplices.shape
    start = np.zeros(n_sites + 1, np.int64)
    for r in range(t):
        for a in range(k):
            for b in range(a + 1, k):
                start[min(simplices[r, a], simplices[r, b]) + 1] += 1
    for i in range(n_sites):
        start[i + 1] += start[i]
    fill = start[:n_sites].copy()
    other = np.empty(start[n_sites], np.int64)
    for r in range(t):
        for a in range(k):
            for b in range(a + 1, k):
                i, j = simplices[r, a], simplices[r, b]
                lo, hi = min(i, j), max(i, j)
                other[fill[lo]] = hi
                fill[lo] += 1
    out = np.empty((start[n_sites], 2), np.int64)
    e = 0
    for i in range(n_sites):
        lo, hi = start[i], start[i + 1]
        for p in range(lo + 1, hi):
            v = other[p]
            q = p - 1
            while q >= lo and other[q] > v:
                other[q + 1] = other[q]
                q -= 1
            other[q + 1] = v
        for p in range(lo, hi):
            if p == lo or other[p] != other[p - 1]:
                out[e, 0] = i
                out[e, 1] = other[p]
                e += 1
    return out[:e].copy()


@njit(cache=True)
def choose_merges(sites, edges, greedy, ok, used, budget):
    """(M, 2) int64 pairs of one merge round, in merge order (``choose_merges_reference``).

    sites: (S, D) float64; edges: (E, 2) int64 candidate pairs; greedy: (S,) greedy action;
    ok: (S,) bool (added and stable, conditions 1 and 4); used: (S,) bool rows merged
    already (not written); budget >= 0: at most that many pairs. The edges whose rows are both
    ok with one greedy action are taken shortest first (Euclidean length, observation units),
    ties by (i, j) as ``np.lexsort``: two stable sorts (by j, then by i) put them in
    lexicographic order, a third (by length) in merge order; then each pair whose rows are
    both unused is taken."""
    n_e = edges.shape[0]
    dim = sites.shape[1]
    take = np.empty(n_e, np.int64)
    m = 0
    for r in range(n_e):
        i, j = edges[r, 0], edges[r, 1]
        if ok[i] and ok[j] and greedy[i] == greedy[j]:
            take[m] = r
            m += 1
    take = take[:m]
    ordered = True  # delaunay_edges' are: skip the two sorts
    for p in range(1, m):
        a, b = take[p - 1], take[p]
        if edges[a, 0] > edges[b, 0] or (edges[a, 0] == edges[b, 0]
                                         and edges[a, 1] > edges[b, 1]):
            ordered = False
            break
    if not ordered:
        take = take[np.argsort(edges[take, 1], kind="mergesort")]
        take = take[np.argsort(edges[take, 0], kind="mergesort")]
    length = np.empty(m)
    for p in range(m):
        i, j = edges[take[p], 0], edges[take[p], 1]
        s = 0.0
        for d in range(dim):
            diff = sites[i, d] - sites[j, d]
            s += diff * diff
        length[p] = np.sqrt(s)
    take = take[np.argsort(length, kind="mergesort")]
    mark = used.copy()
    out = np.empty((min(m, max(budget, 0)), 2), np.int64)
    k = 0
    for p in range(m):
        if k >= budget:
            break
        i, j = edges[take[p], 0], edges[take[p], 1]
        if mark[i] or mark[j]:
            continue
        mark[i] = True
        mark[j] = True
        out[k, 0] = i
        out[k, 1] = j
        k += 1
    return out[:k].copy()
