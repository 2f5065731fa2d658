"""Block counting of STVs (thesis 6.3.1-6.3.3, docs/model.md §6): Model II's addition groups.

The state space is cut into ``blocks`` x ``blocks`` equal blocks (30 x 30 in the thesis). Each
STV votes once, for the (block, action) holding its *representative point* (``stv_point``:
the midpoint by default, see docs/interpretations.md (adaptive methods)), and adds that point to the
group's coordinate sum so that a group's centroid is the mean of its points.

On an episodic task the blocks are those of the unit box [0, 1]^D and the votes are held
sparsely (:class:`SparseBlockVotes`: only the groups voted for exist), so that blocks^D x A
groups cost nothing in D = 4 or 6 dimensions (docs/model.md §6.11).

- First stage (:func:`first_stage`): one VQE per action at the centroid of that action's points.
- Next stages (:class:`BlockVotes`): votes accumulate over groupings; a (block, action) group
  whose count exceeds ``stv_batch / N`` is a candidate at its centroid. Candidates are taken in
  the order they crossed the threshold ("the first entry VQE is added") and accepted by
  :func:`min_distance_select`: not closer than ``ratio`` x (minimum distance between the current
  VQEs) to a VQE or to a candidate accepted before it.
"""

from __future__ import annotations

import numpy as np

from vqe.config import STV_POINTS

from .compiled import MAX_DIM
from .compiled.block_votes import block_candidates, min_pair_sq, select_far, votes_add
from .stv import Stvs


def stv_points(stvs: Stvs, point: str = "mid") -> np.ndarray:
    """(K, D) representative point of each STV: its midpoint, start or end (observation units)."""
    if point == "mid":
        return 0.5 * (stvs.start + stvs.end)
    if point == "start":
        return stvs.start.copy()
    if point == "end":
        return stvs.end.copy()
    raise ValueError(f"stv point {point!r}: allowed {' | '.join(STV_POINTS)}")


def block_index(points: np.ndarray, low: np.ndarray, high: np.ndarray, blocks: int) -> np.ndarray:
    """(K,) flat block of each point: ``blocks`` equal divisions per dimension, row-major.

    Points on or beyond the upper edge fall in the last block; below ``low`` in the first.
    """
    points = np.asarray(points, np.float64)
    low, high = np.asarray(low, np.float64), np.asarray(high, np.float64)
    cell = np.floor((points - low) / (high - low) * blocks).astype(np.int64)
    cell = np.clip(cell, 0, blocks - 1)
    flat = np.zeros(points.shape[0], np.int64)
    for d in range(points.shape[1]):
        flat = flat * blocks + cell[:, d]
    return flat


def first_stage(points: np.ndarray, actions: np.ndarray, n_actions: int):
    """First-stage VQEs: the centroid of each action's points, in action order.

    Returns (sites (M, D), action (M,) int64) with M <= n_actions: an action without STVs
    gives no VQE.
    """
    points, actions = np.asarray(points, np.float64), np.asarray(actions, np.int64)
    counts = np.bincount(actions, minlength=n_actions)[:n_actions]
    sums = np.zeros((n_actions, points.shape[1]))
    np.add.at(sums, actions, points)
    have = np.flatnonzero(counts)
    return sums[have] / counts[have, None], have.astype(np.int64)


class BlockVotes:
    """Votes per (block, action), accumulated between groupings of the next stages.

    ``threshold`` is a count (thesis: 1000 STVs / N actions); a group is a candidate when its
    count is strictly greater. ``serial`` numbers every vote, so candidates can be ordered by
    the vote at which they crossed the threshold.
    """

    def __init__(self, low, high, blocks: int, n_actions: int, threshold: float,
                 fast: bool | None = None):
        self.low, self.high = np.asarray(low, np.float64), np.asarray(high, np.float64)
        self.blocks, self.n_actions, self.threshold = int(blocks), int(n_actions), threshold
        dim = self.low.shape[0]
        groups = self.blocks ** dim * self.n_actions
        self.count = np.zeros(groups, np.int64)
        self.sums = np.zeros((groups, dim))
        self.crossed = np.full(groups, -1, np.int64)  # serial of the vote that crossed
        self.serial = 0
        # fast: one compiled pass (vqe.adapt.compiled.block_votes.votes_add), else
        # add_reference (same bytes)
        self.fast = dim <= MAX_DIM if fast is None else bool(fast)
        self._tmp = np.zeros((groups, dim)) if self.fast else None

    def group_of(self, points: np.ndarray, actions: np.ndarray) -> np.ndarray:
        return block_index(points, self.low, self.high, self.blocks) * self.n_actions + actions

    def add(self, points: np.ndarray, actions: np.ndarray) -> None:
        """Add one vote per point for its (block, action) group, in the given order."""
        if not self.fast:
            return self.add_reference(points, actions)
        points = np.ascontiguousarray(points, np.float64)
        actions = np.ascontiguousarray(actions, np.int64)
        need = int(np.floor(self.threshold)) + 1  # the first count > threshold
        votes_add(points, actions, self.low, self.high, self.blocks, self.n_actions, need,
                  self.serial, self.count, self.sums, self.crossed, self._tmp)
        self.serial += actions.shape[0]

    def add_reference(self, points: np.ndarray, actions: np.ndarray) -> None:
        """numpy twin of :meth:`add` (bincounts)."""
        g = self.group_of(points, np.asarray(actions, np.int64))
        if g.size == 0:
            return
        n_groups = self.count.shape[0]
        before = self.count.copy()
        self.count += np.bincount(g, minlength=n_groups)
        for d in range(self.sums.shape[1]):
            self.sums[:, d] += np.bincount(g, weights=points[:, d], minlength=n_groups)
        need = int(np.floor(self.threshold)) + 1  # the first count > threshold
        for grp in np.flatnonzero((before < need) & (self.count >= need)):
            at = np.flatnonzero(g == grp)[need - before[grp] - 1]  # the vote that crossed
            self.crossed[grp] = self.serial + at
        self.serial += g.size

    def candidates(self):
        """Groups over the threshold, first crossing first.

        Returns (centroids (C, D), groups (C,) int64 flat group ids, action (C,) int64).
        fast: one compiled pass (vqe.adapt.compiled.block_votes.block_candidates), else
        :meth:`candidates_reference` (the same arrays).
        """
        if self.fast:
            return block_candidates(self.count, self.sums, self.crossed, float(self.threshold),
                                    self.n_actions)
        return self.candidates_reference()

    def candidates_reference(self):
        """numpy twin of :meth:`candidates`."""
        over = np.flatnonzero(self.count > self.threshold)
        over = over[np.argsort(self.crossed[over], kind="stable")]
        cent = self.sums[over] / self.count[over, None]
        return cent, over, over % self.n_actions

    def clear(self, groups: np.ndarray | None = None) -> None:
        """Forget the votes of some groups (all when None)."""
        sel = slice(None) if groups is None else groups
        self.count[sel] = 0
        self.sums[sel] = 0.0
        self.crossed[sel] = -1


class SparseBlockVotes:
    """:class:`BlockVotes` with the votes of the occupied groups only, for any dimension
    (the episodic tasks: 30^4 x 2 groups in CartPole, 30^6 x 3 in Acrobot).

    The groups voted for get a slot, in the order of their first vote; ``count``, ``sums``
    and ``crossed`` are per slot, ``group`` the flat group id (block, row-major, x actions +
    action) of each slot. ``add``, ``candidates`` and ``clear`` give what BlockVotes's give
    (the same counts, the same sums to the bit, the same candidates in the same order:
    tests/test_adapt_tasks.py), at a cost that grows with the votes, not the groups.
    ``blocks^D x n_actions`` must fit an int64 (vqe.validation checks it)."""

    fast = False  # no compiled pass: the controller takes the candidates path

    def __init__(self, low, high, blocks: int, n_actions: int, threshold: float):
        self.low, self.high = np.asarray(low, np.float64), np.asarray(high, np.float64)
        self.blocks, self.n_actions, self.threshold = int(blocks), int(n_actions), threshold
        self.dim = int(self.low.shape[0])
        self.serial = 0
        self.clear()

    def clear(self, groups: np.ndarray | None = None) -> None:
        """Forget the votes of some groups (flat group ids, as :meth:`candidates` gives them;
        all when None: every slot is dropped)."""
        if groups is None:
            self._slot: dict[int, int] = {}
            self.group = np.zeros(0, np.int64)
            self.count = np.zeros(0, np.int64)
            self.sums = np.zeros((0, self.dim))
            self.crossed = np.zeros(0, np.int64)
            return
        slots = [self._slot[int(g)] for g in np.asarray(groups).ravel() if int(g) in self._slot]
        self.count[slots] = 0
        self.sums[slots] = 0.0
        self.crossed[slots] = -1

    def group_of(self, points: np.ndarray, actions: np.ndarray) -> np.ndarray:
        return block_index(points, self.low, self.high, self.blocks) * self.n_actions + actions

    def add(self, points: np.ndarray, actions: np.ndarray) -> None:
        """One vote per point for its (block, action) group, in the given order (as
        ``BlockVotes.add_reference``: per batch, counts and sums by bincount over the slots)."""
        points = np.asarray(points, np.float64).reshape(-1, self.dim)
        g = self.group_of(points, np.asarray(actions, np.int64))
        if g.size == 0:
            return
        uniq, inv = np.unique(g, return_inverse=True)
        for u in uniq.tolist():
            self._slot.setdefault(u, len(self._slot))
        slot = np.asarray([self._slot[u] for u in uniq.tolist()], np.int64)[inv.ravel()]
        n, old = len(self._slot), self.count.shape[0]
        if n > old:  # new slots, zeroed, in the order of their first vote
            new_ids = np.empty(n - old, np.int64)
            for u, k in self._slot.items():
                if k >= old:
                    new_ids[k - old] = u
            self.group = np.concatenate([self.group, new_ids])
            self.count = np.concatenate([self.count, np.zeros(n - old, np.int64)])
            self.sums = np.concatenate([self.sums, np.zeros((n - old, self.dim))])
            self.crossed = np.concatenate([self.crossed, np.full(n - old, -1, np.int64)])
        before = self.count.copy()
        self.count += np.bincount(slot, minlength=n)
        for d in range(self.dim):
            self.sums[:, d] += np.bincount(slot, weights=points[:, d], minlength=n)
        need = int(np.floor(self.threshold)) + 1  # the first count > threshold
        for k in np.flatnonzero((before < need) & (self.count >= need)):
            at = np.flatnonzero(slot == k)[need - before[k] - 1]  # the vote that crossed
            self.crossed[k] = self.serial + at
        self.serial += g.size

    def candidates(self):
        """Groups over the threshold, first crossing first: (centroids (C, D), flat group ids
        (C,), action (C,)), as ``BlockVotes.candidates``."""
        over = np.flatnonzero(self.count > self.threshold)
        over = over[np.argsort(self.crossed[over], kind="stable")]
        cent = self.sums[over] / self.count[over, None]
        groups = self.group[over]
        return cent, groups, groups % self.n_actions


def min_pairwise_distance(sites: np.ndarray, fast: bool | None = None) -> float:
    """Smallest Euclidean distance between two distinct sites (inf for fewer than two).
    fast: a compiled scan (vqe.adapt.compiled.block_votes.min_pair_sq; default for D <= 7),
    else numpy."""
    sites = np.asarray(sites, np.float64)
    if sites.ndim == 2 and (sites.shape[1] <= MAX_DIM if fast is None else fast):
        return float(np.sqrt(min_pair_sq(np.ascontiguousarray(sites)))) if len(sites) > 1 \
            else np.inf
    if sites.shape[0] < 2:
        return np.inf
    d2 = ((sites[:, None, :] - sites[None, :, :]) ** 2).sum(-1)
    d2[np.diag_indices_from(d2)] = np.inf
    return float(np.sqrt(d2.min()))


def min_distance_select(candidates: np.ndarray, existing: np.ndarray, ratio: float,
                        limit: int, dmin: float | None = None,
                        fast: bool | None = None) -> np.ndarray:
    """Indices of the candidates accepted, in order (thesis 6.3.2 "ratio of a minimum distance").

    The radius is ``ratio`` x the minimum distance between the ``existing`` VQEs (0 when fewer
    than two exist); a candidate is accepted when it is at least that far from every existing
    VQE and every candidate accepted before it, until ``limit`` are accepted. ``dmin`` may be
    passed when the caller already knows ``min_pairwise_distance(existing)``.
    fast: a compiled scan (vqe.adapt.compiled.block_votes.select_far; for D <= 7 unless False), else
    :func:`min_distance_select_reference` -- the same indices.
    """
    candidates = np.asarray(candidates, np.float64)
    if candidates.shape[0] == 0 or limit <= 0:
        return np.zeros(0, np.int64)
    if dmin is None:
        dmin = min_pairwise_distance(existing)
    radius = 0.0 if not np.isfinite(dmin) else ratio * dmin
    dim = candidates.shape[1]
    if candidates.ndim == 2 and dim <= 7 and (fast is None or fast):
        existing = np.ascontiguousarray(existing, np.float64).reshape(-1, dim)
        return select_far(np.ascontiguousarray(candidates), existing, float(radius), int(limit))
    return min_distance_select_reference(candidates, existing, radius, limit)


def min_distance_select_reference(candidates: np.ndarray, existing: np.ndarray, radius: float,
                                  limit: int) -> np.ndarray:
    """numpy twin of the scan of :func:`min_distance_select`, given its radius."""
    kept: list[int] = []
    taken = [np.asarray(existing, np.float64).reshape(-1, candidates.shape[1])]
    for i, c in enumerate(candidates):
        if len(kept) >= limit:
            break
        near = np.concatenate(taken)
        if near.shape[0] and np.sqrt(((near - c) ** 2).sum(1)).min() < radius:
            continue
        kept.append(i)
        taken.append(c[None, :])
    return np.asarray(kept, np.int64)
