"""Block counting's compiled passes (the addition method, thesis 6.3.1-6.3.3, docs/model.md §6):
votes, candidates, the minimum-distance acceptance and one grouping step.

Twins: :func:`votes_add` is ``BlockVotes.add_reference``, :func:`block_candidates` is
``BlockVotes.candidates_reference``, :func:`select_far` is ``min_distance_select_reference``
and :func:`min_pair_sq` the numpy scan of ``min_pairwise_distance`` (vqe.adapt.blocks);
:func:`block_grouping` is ``BlockVotes.candidates_reference`` + ``min_distance_select_reference``
+ ``BlockVotes.clear``. Exactness: vqe.adapt.compiled.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def votes_add(points, actions, low, high, blocks, n_actions, need, serial, count, sums,
              crossed, tmp):
    """BlockVotes.add in one pass: counts, coordinate sums (the batch summed apart in vote
    order, then added, like the twin's bincount) and the serial of the vote at which a group
    reached ``need``. tmp: (groups, D) zeros, left zeroed."""
    dim = points.shape[1]
    n = points.shape[0]
    groups = np.empty(n, np.int64)
    for i in range(n):
        flat = 0
        for d in range(dim):
            c = int(np.floor((points[i, d] - low[d]) / (high[d] - low[d]) * blocks))
            c = min(max(c, 0), blocks - 1)
            flat = flat * blocks + c
        g = flat * n_actions + actions[i]
        groups[i] = g
        for d in range(dim):
            tmp[g, d] += points[i, d]
        count[g] += 1
        if count[g] == need:
            crossed[g] = serial + i
    flushed = np.zeros(count.shape[0], np.bool_)
    for i in range(n):
        g = groups[i]
        if not flushed[g]:
            flushed[g] = True
            for d in range(dim):
                sums[g, d] += tmp[g, d]
                tmp[g, d] = 0.0


@njit(cache=True)
def block_candidates(count, sums, crossed, threshold, n_actions):
    """BlockVotes.candidates_reference compiled: the groups whose count is over ``threshold``,
    in the order of the vote at which they crossed it (a stable sort, as the twin's), their
    centroids (sum / count) and actions."""
    n, dim = sums.shape
    m = 0
    for g in range(n):
        if count[g] > threshold:
            m += 1
    over = np.empty(m, np.int64)
    key = np.empty(m, np.int64)
    k = 0
    for g in range(n):
        if count[g] > threshold:
            over[k] = g
            key[k] = crossed[g]
            k += 1
    over = over[np.argsort(key, kind="mergesort")]
    cent = np.empty((m, dim))
    for i in range(m):
        g = over[i]
        for d in range(dim):
            cent[i, d] = sums[g, d] / float(count[g])
    return cent, over, over % n_actions


@njit(cache=True)
def block_grouping(count, sums, crossed, threshold, n_actions, existing, radius, limit):
    """One grouping of the block counting's next stages in one pass: the candidates
    (:func:`block_candidates`), the ones accepted (:func:`select_far`: at least ``radius``
    from every ``existing`` VQE and accepted candidate, at most ``limit``; none when limit
    <= 0), then the votes of every evaluated group cleared (count 0, sums 0.0, crossed -1),
    of all groups when a candidate was accepted (a new stage collects its STVs afresh).
    Returns the accepted centroids (k, D), in order: what ``AdditionController._group``
    computes with ``BlockVotes.candidates``, ``min_distance_select`` and ``BlockVotes.clear``
    (the same arrays, one call instead of a dozen numpy ones between two chunks)."""
    cent, over, _ = block_candidates(count, sums, crossed, threshold, n_actions)
    m, dim = cent.shape
    chosen = select_far(cent, existing, radius, limit) if m > 0 and limit > 0 else \
        np.zeros(0, np.int64)
    k = chosen.shape[0]
    out = np.empty((k, dim))
    for i in range(k):
        for d in range(dim):
            out[i, d] = cent[chosen[i], d]
    if k > 0:
        count[:] = 0
        sums[:] = 0.0
        crossed[:] = -1
    else:
        for i in range(m):
            g = over[i]
            count[g] = 0
            for d in range(dim):
                sums[g, d] = 0.0
            crossed[g] = -1
    return out



@njit(cache=True)
def min_pair_sq(sites):
    """Smallest squared distance between two distinct rows (inf for fewer than two); the
    squared distances as the twin's broadcast sum. Each pair once (row i after row j: the
    difference of j and i squares to the bits of that of i and j); the minimum is exact in
    any order."""
    n, dim = sites.shape
    best = np.inf
    for i in range(1, n):
        for j in range(i):
            s = 0.0
            for d in range(dim):
                diff = sites[i, d] - sites[j, d]
                s += diff * diff
            if s < best:
                best = s
    return best


@njit(cache=True)
def select_far(candidates, existing, radius, limit):
    """blocks.min_distance_select_reference compiled: indices of the candidates, in order, at
    least ``radius`` from every existing row and every candidate taken before, at most
    ``limit`` of them (distances as the twin's row sums: in order over <= 7 dimensions)."""
    m, dim = candidates.shape
    e = existing.shape[0]
    out = np.empty(m, np.int64)
    k = 0
    for i in range(m):
        if k >= limit:
            break
        near = False
        for r in range(e + k):
            s = 0.0
            for d in range(dim):
                if r < e:
                    diff = existing[r, d] - candidates[i, d]
                else:
                    diff = candidates[out[r - e], d] - candidates[i, d]
                s += diff * diff
            if math.sqrt(s) < radius:
                near = True
                break
        if not near:
            out[k] = i
            k += 1
    return out[:k].copy()
