"""Integration of VQEs (thesis chapter 7, docs/model.md §6.8): merge Delaunay neighbours that agree.

Two VQEs i, j are merged into one at their midpoint, with the mean of their Q rows, when all of
these hold (thesis 7.2):

1. both were added by the addition method (origin ``ORIGIN_ADDED``);
2. they are Delaunay neighbours (scipy.spatial.Delaunay; thesis 7.3);
3. they have the same greedy action (argmax of the Q row, ties -> lowest action);
4. neither greedy action has changed over the last ``merge_stable_turns`` turns
   (:class:`GreedyTracker`);
5. neither was merged already in this round (each VQE takes part in one merge per round);
6. at least ``merge_min_added`` VQEs have been added in the trial ("after adding new VQEs to
   300 or more").

A round never takes the count below ``merge_target``. Pairs are taken shortest edge first (ties
by row index), so a round is deterministic. :func:`over_integration` measures the thesis's
open problem (Fig. 7.5): the share of the state space, sampled, whose greedy action changed.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import Delaunay, QhullError

from vqe.result import ORIGIN_ADDED, ORIGIN_MERGED

from .compiled import MAX_DIM
from .compiled.merge_edges import choose_merges, simplex_edges
from .compiled.merge_scans import greedy_changes, nearest_sites
from .compiled.site_rows import merge_rows, tracker_rows
from .siteset import SiteSet


def delaunay_edges(sites: np.ndarray, fast: bool = True) -> np.ndarray:
    """(E, 2) int64 sorted unique pairs i < j of Delaunay neighbours (rows in lexicographic
    order). Fewer than D + 1 sites, or sites in a degenerate (e.g. collinear) position, are
    joined along their order on the first principal axis. fast: the pairs read off qhull's
    simplices by ``vqe.adapt.compiled.merge_edges.simplex_edges`` (integers: exact in any
    dimension), else by its twin :func:`simplex_edges_reference`."""
    sites = np.asarray(sites, np.float64)
    s, d = sites.shape
    if s < 2:
        return np.zeros((0, 2), np.int64)
    try:
        if s <= d:
            raise QhullError("too few points")
        simplices = Delaunay(sites).simplices
    except QhullError:
        axis = np.linalg.svd(sites - sites.mean(0), full_matrices=False)[2][0]
        order = np.argsort(sites @ axis, kind="stable")
        pairs = np.sort(np.c_[order[:-1], order[1:]], axis=1)
        return np.unique(pairs, axis=0).astype(np.int64)
    if fast:
        return simplex_edges(np.ascontiguousarray(simplices), s)
    return simplex_edges_reference(simplices, s)


def simplex_edges_reference(simplices: np.ndarray, n_sites: int) -> np.ndarray:
    """(E, 2) int64 unique pairs i < j of vertices sharing a simplex of ``simplices`` (T, K),
    in lexicographic order (numpy twin of ``vqe.adapt.compiled.merge_edges.simplex_edges``)."""
    k = simplices.shape[1]
    pairs = np.concatenate([simplices[:, [a, b]] for a in range(k) for b in range(a + 1, k)])
    pairs = np.sort(pairs, axis=1).astype(np.int64)
    # unique rows in lexicographic order, as np.unique(pairs, axis=0), by the key i * s + j
    s = int(n_sites)
    key = np.unique(pairs[:, 0] * s + pairs[:, 1])
    return np.stack([key // s, key % s], axis=1)


class GreedyTracker:
    """Per-site greedy action and the turn since which it has been unchanged (condition 4).

    The runner supplies the Q rows at chunk ends (:meth:`update`); a change is dated to the
    chunk end at which it is first seen, so a change and its reversal inside one chunk are not
    seen (a chunk of at most ``merge_stable_turns / 10`` turns keeps that error small).
    """

    def __init__(self, q: np.ndarray, turn: int, fast: bool = True):
        self.greedy = np.argmax(q, axis=1)
        self.since = np.full(q.shape[0], int(turn), np.int64)
        # fast: rebuild by vqe.adapt.compiled.site_rows.tracker_rows (integers and argmax:
        # exact), else by its twin rebuild_reference
        self.fast = bool(fast)

    def update(self, q: np.ndarray, turn: int) -> None:
        g = np.argmax(q, axis=1)
        self.since[g != self.greedy] = int(turn)
        self.greedy = g

    def stable(self, turn: int, window: int) -> np.ndarray:
        """(S,) bool: greedy action unchanged for at least ``window`` turns at ``turn``."""
        return self.since <= int(turn) - int(window)

    def rebuild(self, new: SiteSet, turn: int) -> None:
        """Follow a site-set change: kept rows keep their history, new rows start at ``turn``."""
        if not self.fast:
            self.rebuild_reference(new, turn)
            return
        self.greedy, self.since = tracker_rows(new.q, new.keep,
                                               np.ascontiguousarray(self.greedy, np.int64),
                                               np.ascontiguousarray(self.since, np.int64),
                                               int(turn))

    def rebuild_reference(self, new: SiteSet, turn: int) -> None:
        """numpy twin of :meth:`rebuild` (of ``vqe.adapt.compiled.site_rows.tracker_rows``)."""
        greedy = np.argmax(new.q, axis=1)
        since = new.carry(self.since, fill=int(turn))
        kept = new.keep >= 0
        changed = kept & (greedy != new.carry(self.greedy, fill=-1))
        since[changed] = int(turn)
        self.greedy, self.since = greedy, since


def merge_pairs(sites, q, origin, stable, n_added: int, min_added: int, target: int,
                used: np.ndarray | None = None, edges: np.ndarray | None = None,
                fast: bool | None = None) -> np.ndarray:
    """(M, 2) pairs of rows to merge in one round, all six conditions applied, in merge order.

    stable: (S,) bool condition 4; n_added: VQEs added so far in the trial (condition 6);
    used: (S,) bool rows already merged in this round (condition 5; default none);
    edges: ``delaunay_edges(sites)`` when the caller has it. At most ``len(sites) - target``
    pairs. fast (default): the choice by ``vqe.adapt.compiled.merge_edges.choose_merges`` where
    D <= 7, else (False, or D > 7) by its twin :func:`choose_merges_reference` -- the same
    pairs.
    """
    sites = np.asarray(sites, np.float64)
    s = sites.shape[0]
    budget = s - int(target)
    if n_added < min_added or budget <= 0:
        return np.zeros((0, 2), np.int64)
    greedy = np.argmax(q, axis=1)
    ok = (np.asarray(origin) == ORIGIN_ADDED) & np.asarray(stable, bool)
    used = np.zeros(s, bool) if used is None else np.asarray(used, bool)
    e = (delaunay_edges(sites, fast is not False) if edges is None
         else np.asarray(edges, np.int64).reshape(-1, 2))
    if sites.shape[1] <= MAX_DIM and fast is not False:
        return choose_merges(np.ascontiguousarray(sites), np.ascontiguousarray(e),
                             np.ascontiguousarray(greedy, np.int64), np.ascontiguousarray(ok),
                             np.ascontiguousarray(used), int(budget))
    return choose_merges_reference(sites, e, greedy, ok, used, budget)


def choose_merges_reference(sites, edges, greedy, ok, used, budget: int) -> np.ndarray:
    """(M, 2) int64 pairs of one round, in merge order (numpy twin of
    ``vqe.adapt.compiled.merge_edges.choose_merges``): the ``edges`` (E, 2) whose rows are
    both ``ok`` with one ``greedy`` action, shortest first (ties by row index), each taken when
    neither of its rows is ``used`` (not written) or taken before, at most ``budget``."""
    used = np.asarray(used, bool).copy()
    e = edges
    i, j = e[:, 0], e[:, 1]
    e = e[ok[i] & ok[j] & (greedy[i] == greedy[j])]
    length = np.sqrt(((sites[e[:, 0]] - sites[e[:, 1]]) ** 2).sum(1))
    e = e[np.lexsort((e[:, 1], e[:, 0], length))]
    out = []
    for a, b in e:
        if len(out) >= budget:
            break
        if used[a] or used[b]:
            continue
        used[a] = used[b] = True
        out.append((a, b))
    return np.asarray(out, np.int64).reshape(-1, 2)


def apply_merges(current: SiteSet, pairs: np.ndarray, stage: int, fast: bool = True) -> SiteSet:
    """The site set after merging each pair at its midpoint with the mean Q row.

    Unmerged rows keep their order; merged VQEs (origin ORIGIN_MERGED, ``stage``) follow.
    fast: the arrays by ``vqe.adapt.compiled.site_rows.merge_rows`` (element-wise: exact in any
    dimension), else by its twin :func:`apply_merges_reference`.
    """
    pairs = np.asarray(pairs, np.int64).reshape(-1, 2)
    if not fast:
        return apply_merges_reference(current, pairs, stage)
    return SiteSet(*merge_rows(current.sites, current.q, current.origin, current.stage,
                               np.ascontiguousarray(pairs), int(stage)))


def apply_merges_reference(current: SiteSet, pairs: np.ndarray, stage: int) -> SiteSet:
    """numpy twin of :func:`apply_merges` (of ``vqe.adapt.compiled.site_rows.merge_rows``)."""
    pairs = np.asarray(pairs, np.int64).reshape(-1, 2)
    gone = np.zeros(len(current), bool)
    gone[pairs.ravel()] = True
    rest = np.flatnonzero(~gone)
    a, b = pairs[:, 0], pairs[:, 1]
    return SiteSet(
        sites=np.vstack([current.sites[rest], 0.5 * (current.sites[a] + current.sites[b])]),
        q=np.vstack([current.q[rest], 0.5 * (current.q[a] + current.q[b])]),
        origin=np.concatenate([current.origin[rest],
                               np.full(len(pairs), ORIGIN_MERGED, np.int8)]),
        stage=np.concatenate([current.stage[rest], np.full(len(pairs), stage, np.int16)]),
        keep=np.concatenate([rest, np.full(len(pairs), -1, np.int64)]),
    )


def greedy_at(points: np.ndarray, sites: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(P,) greedy action of the nearest site of each point (exact; ties -> lowest index).
    A compiled scan (vqe.adapt.compiled.merge_scans.nearest_sites) for D <= 7, else the numpy
    twin."""
    points = np.ascontiguousarray(points, np.float64)
    sites = np.ascontiguousarray(sites, np.float64)
    if points.shape[1] > MAX_DIM:
        return greedy_at_reference(points, sites, q)
    return np.argmax(np.asarray(q)[nearest_sites(points, sites)], axis=1)


def greedy_at_reference(points: np.ndarray, sites: np.ndarray, q: np.ndarray) -> np.ndarray:
    """numpy twin of :func:`greedy_at`."""
    out = np.empty(points.shape[0], np.int64)
    for a in range(0, points.shape[0], 4096):  # bounded memory: 4096 x S distances at a time
        p = points[a:a + 4096]
        idx = np.argmin(((p[:, None, :] - sites[None, :, :]) ** 2).sum(-1), axis=1)
        out[a:a + 4096] = np.argmax(q[idx], axis=1)
    return out


def probe_points(low, high, n: int, seed: int = 0) -> np.ndarray:
    """(n, D) points uniform in the box [low, high] from a fixed seed (the over-integration
    probe: the same points for every round and trial)."""
    low, high = np.asarray(low, np.float64), np.asarray(high, np.float64)
    return low + np.random.default_rng(seed).random((n, low.shape[0])) * (high - low)


def over_integration(before: SiteSet, after: SiteSet, probe: np.ndarray) -> float:
    """Share of ``probe`` points whose greedy action differs between two site sets, [0, 1]."""
    g0 = greedy_at(probe, before.sites, before.q)
    g1 = greedy_at(probe, after.sites, after.q)
    return float(np.mean(g0 != g1))


def changed_share(q0: np.ndarray, near0: np.ndarray, q1: np.ndarray, near1: np.ndarray,
                  fast: bool = True) -> float:
    """:func:`over_integration` given each probe point's nearest row before (``near0``, rows of
    ``q0``) and after (``near1``, rows of ``q1``): the share of points whose greedy action
    differs, an exact count over the point count (np.mean of the bools gives the same double).
    fast: the count by ``vqe.adapt.compiled.merge_scans.greedy_changes``, else by its twin
    :func:`greedy_changes_reference`."""
    if fast:
        count = greedy_changes(np.ascontiguousarray(q0, np.float64), near0,
                               np.ascontiguousarray(q1, np.float64), near1)
    else:
        count = greedy_changes_reference(q0, near0, q1, near1)
    return count / near0.shape[0]


def greedy_changes_reference(q0, near0, q1, near1) -> int:
    """numpy twin of ``vqe.adapt.compiled.merge_scans.greedy_changes``: how many points'
    greedy action (argmax of Q row ``near0[i]`` of ``q0``, of row ``near1[i]`` of ``q1``)
    differs."""
    g0 = np.argmax(np.asarray(q0), axis=1)[near0]
    g1 = np.argmax(np.asarray(q1), axis=1)[near1]
    return int(np.count_nonzero(g0 != g1))
