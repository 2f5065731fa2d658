"""The rows of the adaptive methods' site-set changes (docs/model.md §6, §6.8), compiled: the
set grown by added rows, the set after a merge round, and the greedy tracker's rows after any
change.

:func:`added_rows` is ``vqe.adapt.siteset.appended_reference`` (the arrays of a set with VQEs
appended), :func:`merge_rows` is ``vqe.adapt.integrate.apply_merges_reference`` (the arrays of
the site set after a round's merges) and :func:`tracker_rows` is
``vqe.adapt.integrate.GreedyTracker.rebuild_reference`` (each new row's greedy action and the
turn since which it has held). One pass each in place of a dozen small numpy calls between two
chunks. Exactness: vqe.adapt.compiled (rows are copied; a midpoint is ``0.5 * (a + b)``, the
twin's operations; the greedy action is numpy's argmax: the first maximum, or the first NaN).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from vqe.result import ORIGIN_ADDED, ORIGIN_MERGED


@njit(cache=True)
def added_rows(sites, q, origin, stage, keep, new_sites, new_q, new_stage):
    """(sites, q, origin, stage, keep) of a set of S rows with K rows appended: the S rows as
    given, then ``new_sites`` (K, D) with ``new_q`` (K, A), origin ORIGIN_ADDED, stage
    ``new_stage``, keep -1. sites: (S, D) float64; q: (S, A) float64; origin: (S,) int8; stage:
    (S,) int16; keep: (S,) int64."""
    n = sites.shape[0]
    out_sites, out_q, out_origin, out_stage, out_keep = _empty_rows(n + new_sites.shape[0],
                                                                    sites, q)
    out_sites[:n] = sites
    out_sites[n:] = new_sites
    out_q[:n] = q
    out_q[n:] = new_q
    out_origin[:n] = origin
    out_origin[n:] = ORIGIN_ADDED
    out_stage[:n] = stage
    out_stage[n:] = new_stage
    out_keep[:n] = keep
    out_keep[n:] = -1
    return out_sites, out_q, out_origin, out_stage, out_keep


@njit(cache=True, inline="always")
def _empty_rows(m, sites, q):
    """Uninitialised (sites, q, origin, stage, keep) arrays of m rows, shaped and typed as a
    SiteSet's (sites' D columns, q's A)."""
    return (np.empty((m, sites.shape[1])), np.empty((m, q.shape[1])), np.empty(m, np.int8),
            np.empty(m, np.int16), np.empty(m, np.int64))


@njit(cache=True)
def merge_rows(sites, q, origin, stage, pairs, new_stage):
    """(sites, q, origin, stage, keep) of the set after merging each pair of rows of ``pairs``
    (M, 2) int64: the rows of no pair, in order, then one row per pair at the midpoint of its
    two sites with the mean of their Q rows (origin ORIGIN_MERGED, stage ``new_stage``, keep
    -1). sites: (S, D) float64 observation units; q: (S, A) float64; origin: (S,) int8; stage:
    (S,) int16. A pair index outside [0, S) raises IndexError (the twin's numpy indexing would
    read a negative one from the end)."""
    n, dim = sites.shape
    n_act = q.shape[1]
    k = pairs.shape[0]
    gone = np.zeros(n, np.bool_)
    for p in range(k):
        if not (0 <= pairs[p, 0] < n and 0 <= pairs[p, 1] < n):
            raise IndexError("merge_rows: a pair names no row")
        gone[pairs[p, 0]] = True
        gone[pairs[p, 1]] = True
    rest = 0
    for i in range(n):
        if not gone[i]:
            rest += 1
    out_sites, out_q, out_origin, out_stage, keep = _empty_rows(rest + k, sites, q)
    r = 0
    for i in range(n):
        if gone[i]:
            continue
        for d in range(dim):
            out_sites[r, d] = sites[i, d]
        for a in range(n_act):
            out_q[r, a] = q[i, a]
        out_origin[r] = origin[i]
        out_stage[r] = stage[i]
        keep[r] = i
        r += 1
    for p in range(k):
        i, j = pairs[p, 0], pairs[p, 1]
        for d in range(dim):
            out_sites[r, d] = 0.5 * (sites[i, d] + sites[j, d])
        for a in range(n_act):
            out_q[r, a] = 0.5 * (q[i, a] + q[j, a])
        out_origin[r] = ORIGIN_MERGED
        out_stage[r] = new_stage
        keep[r] = -1
        r += 1
    return out_sites, out_q, out_origin, out_stage, keep


@njit(cache=True)
def tracker_rows(q, keep, greedy, since, turn):
    """(greedy (S,) int64, since (S,) int64) of a new site set: each row's greedy action
    (argmax of its Q row in ``q`` (S, A): the first maximum, a NaN counting as one); a row that
    continues row ``keep[i]`` >= 0 of the old set with that row's greedy action keeps its
    ``since``, every other row (new, or its action changed) starts at ``turn``."""
    n = q.shape[0]
    out_greedy = np.empty(n, np.int64)
    out_since = np.empty(n, np.int64)
    for i in range(n):
        g = row_argmax(q, i)
        out_greedy[i] = g
        k = keep[i]
        if k >= greedy.shape[0] or k >= since.shape[0]:
            raise IndexError("tracker_rows: keep names no old row")
        out_since[i] = since[k] if k >= 0 and greedy[k] == g else turn
    return out_greedy, out_since


@njit(cache=True, inline="always")
def row_argmax(q, i):
    """numpy's ``np.argmax(q[i])`` for a float row: the first maximum, or the first NaN."""
    g = 0
    best = q[i, 0]
    if best != best:
        return 0
    for a in range(1, q.shape[1]):
        v = q[i, a]
        if v != v:
            return a
        if v > best:
            best = v
            g = a
    return g
