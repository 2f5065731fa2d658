"""Addition (chapter 6) and integration (chapter 7) controllers, called between kernel chunks.

The runner runs the kernel in chunks with a per-turn trace and, after each chunk, calls
``observe(trace, sites, q, origin, stage, turn)``: the trace of the chunk, the site set that was
in force during it (views are fine: nothing is kept or written), and the turn counter at the
chunk's end. ``observe`` returns None (keep the store) or a :class:`SiteSet` to swap in before
the next chunk. All adaptation work happens at grouping / merge times; the per-chunk work is
the STV extraction (plus an argmax over the Q rows for integration): compiled by default
(``vqe.adapt.compiled.stv_pipe.StvPipe``; the runner's compiled loop then calls ``resume``
only when a grouping or a merge round is due), the numpy twins with ``fast=False``.

Addition (docs/model.md §6, thesis 6.2-6.4), stage by stage:

- stage 0: learning on the temporary ``temp_n`` x ``temp_n`` lattice; the STVs of scope
  ``first_scope`` (default: the runs that entered the reward area) count. When ``stv_batch``
  are in, one VQE per action goes to the centroid of that action's points and every temporary
  point is deleted (the N-wedge partition, thesis Fig. 6.5).
- next stages: STVs of scope ``next_scope`` (default: every run of a path that ended in the
  reward area) that "come from temporary points" count: their start is nearer to a
  point of the (deleted) temporary lattice than to every VQE (``next_filter="reference"``;
  docs/interpretations.md, adaptive methods). Model II groups them by block counting (votes
  accumulate until a group exceeds ``stv_batch / N``); Model I by LBG on each batch. New VQEs
  obey the minimum-distance rule; addition stops for good at ``target`` VQEs.

New rows get fresh Q values from ``fresh_q(k) -> (k, A)`` (docs/model.md §4: drawn when a state
is made).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from vqe.config import AdaptConfig
from vqe.result import ORIGIN_TEMPORARY

from .blocks import (
    BlockVotes,
    SparseBlockVotes,
    first_stage,
    min_distance_select,
    min_pairwise_distance,
    stv_points,
)
from .compiled import MAX_DIM
from .compiled.block_votes import block_grouping
from .compiled.chunk_loop import R_GROUP
from .compiled.merge_scans import nearest_after_merge, nearest_sites
from .compiled.stv_pipe import StvPipe
from .integrate import (
    GreedyTracker,
    apply_merges,
    changed_share,
    delaunay_edges,
    merge_pairs,
    over_integration,
    probe_points,
)
from .lbg import lbg
from .siteset import SiteSet, appended
from .stv import StvExtractor, Stvs

GROUPINGS = ("blocks", "lbg")
MERGE_FOLLOW_MAX = 16  # merges a round may have for the probe's rows to be followed


class ReferenceLabels:
    """Which STVs "come from temporary points" (thesis 6.3.2, ``next_filter="reference"``).

    The reference set is the temporary ``temp_n``-per-dimension lattice over [low, high]
    (deleted as states at the first stage, kept here as positions) plus the current VQEs; an
    STV counts when its start is strictly nearer to a temporary point than to every VQE.
    The nearest temporary point is the centre of the lattice cell holding the start (exact for
    a regular lattice). The nearest VQE is the run's first state (``start_row``: the kernel's
    exact nearest-site search), or a brute-force search when that row has since been removed.
    """

    def __init__(self, temp_n: int, low, high):
        self.n = int(temp_n)
        self.low, self.high = np.asarray(low, np.float64), np.asarray(high, np.float64)
        self.width = (self.high - self.low) / self.n

    def temp_distance(self, points: np.ndarray) -> np.ndarray:
        """(K,) distance to the nearest temporary-lattice point."""
        cell = np.clip(np.floor((points - self.low) / self.width), 0, self.n - 1)
        centre = self.low + (cell + 0.5) * self.width
        return np.sqrt(((points - centre) ** 2).sum(1))

    def from_temporary(self, start: np.ndarray, start_row: np.ndarray,
                       vqe_sites: np.ndarray) -> np.ndarray:
        """(K,) bool for STV starts (K, D) whose first state is ``start_row`` (K,) in a site set
        made only of VQEs, ``vqe_sites`` (S, D)."""
        if start.shape[0] == 0 or vqe_sites.shape[0] == 0:
            return np.ones(start.shape[0], bool)
        d_vqe = np.sqrt(((start - vqe_sites[np.maximum(start_row, 0)]) ** 2).sum(1))
        lost = np.flatnonzero(start_row < 0)
        if lost.size:
            d2 = ((start[lost, None, :] - vqe_sites[None, :, :]) ** 2).sum(-1)
            d_vqe[lost] = np.sqrt(d2.min(1))
        return self.temp_distance(start) < d_vqe


class AdditionController:
    """The addition method. grouping: "blocks" (Model II) | "lbg" (Model I); low, high: (D,)
    observation box; rng: numpy Generator for LBG's random placements and splits."""

    def __init__(self, adapt: AdaptConfig, n_actions: int, low, high, grouping: str,
                 fresh_q: Callable[[int], np.ndarray], rng: np.random.Generator,
                 fast: bool | None = None, episodic: bool = False):
        if grouping not in GROUPINGS:
            raise ValueError(f"grouping {grouping!r}: allowed {' | '.join(GROUPINGS)}")
        self.cfg, self.n_actions, self.grouping = adapt, int(n_actions), grouping
        self.low, self.high = np.asarray(low, np.float64), np.asarray(high, np.float64)
        self.fresh_q, self.rng = fresh_q, rng
        self.reference = ReferenceLabels(adapt.temp_n, self.low, self.high)
        dim = self.low.shape[0]
        # fast: the compiled STV pipeline (vqe.adapt.compiled.stv_pipe.StvPipe) instead of its
        # numpy twin, StvExtractor + accept + stv_points (same STVs, same order, same bytes)
        self.fast = dim <= MAX_DIM if fast is None else bool(fast)
        # episodic: an episodic task's STVs come whole, one episode at a time
        # (observe_episode, vqe.adapt.episodic): no pipe, no carried runs, sparse block votes
        self.episodic = bool(episodic)
        self.extractor = StvExtractor(dim, "path")  # final runs are flagged
        # block counting only: blocks^D x actions groups (LBG has no use for them, and in the
        # bait world's 6 dimensions they would be gigabytes; a task's are sparse)
        if grouping != "blocks":
            self.votes = None
        elif self.episodic:
            self.votes = SparseBlockVotes(self.low, self.high, adapt.blocks, n_actions,
                                          adapt.stv_batch / n_actions)
        else:
            self.votes = BlockVotes(self.low, self.high, adapt.blocks, n_actions,
                                    adapt.stv_batch / n_actions, fast=self.fast)
        self.pipe = None if self.episodic else StvPipe(
            dim, self.low, self.high, adapt.temp_n, adapt.stv_point, self.votes,
            adapt.stv_batch)
        self._points = np.zeros((0, dim))
        self._actions = np.zeros(0, np.int64)
        self.stage = 0
        self._dmin = (-1, np.inf)  # (stage, minimum distance between its VQEs)
        self.n_added = 0  # VQEs added in the whole trial
        self.done = False
        self.log: list[tuple[int, int, int, int]] = []  # (turn, stage, added, count) per grouping

    def accept(self, stvs: Stvs, vqe_sites: np.ndarray) -> np.ndarray:
        """(K,) bool: the STVs that count at the current stage."""
        scope = self.cfg.first_scope if self.stage == 0 else self.cfg.next_scope
        ok = stvs.final.copy() if scope == "final" else np.ones(len(stvs), bool)
        if self.stage == 0 or self.cfg.next_filter == "none":
            return ok
        return ok & self.reference.from_temporary(stvs.start, stvs.start_row, vqe_sites)

    def finished(self, n_sites: int) -> bool:
        """No later chunk can change the site set: the target is reached (``observe`` returns
        None from now on whatever it is given)."""
        return self.done

    def remap_rows(self, old_to_new: np.ndarray) -> None:
        """Rename the rows carried by the STV extraction after a site-set change (an
        episodic task's carries none)."""
        if self.episodic:
            return
        if self.fast:
            self.pipe.remap_rows(old_to_new)
        else:
            self.extractor.remap_rows(old_to_new)

    def _queued(self) -> int:
        return int(self._actions.shape[0])

    def _pop(self, b: int):
        pts, act = self._points[:b], self._actions[:b]
        self._points, self._actions = self._points[b:], self._actions[b:]
        return pts, act

    def _feed(self, trace, sites) -> bool:
        """Queue the accepted STVs of one chunk (numpy twin of the StvPipe); False when
        nothing more is to be done."""
        stvs = self.extractor.feed(*trace)
        if self.done or len(stvs) == 0:
            return False
        self._queue(stvs, sites)
        return True

    def _queue(self, stvs: Stvs, sites) -> None:
        """Queue the representative points and actions of the STVs that count."""
        stvs = stvs.take(self.accept(stvs, np.asarray(sites)))
        self._points = np.vstack([self._points, stv_points(stvs, self.cfg.stv_point)])
        self._actions = np.concatenate([self._actions, stvs.action])

    def observe(self, trace, sites, q, origin, stage, turn: int) -> SiteSet | None:
        """Take one chunk's trace; a new site set when a grouping added VQEs, else None."""
        if self.fast:
            return self._observe_fast(trace, sites, q, origin, stage, turn)
        if not self._feed(trace, sites) or self._queued() < self.cfg.stv_batch:
            return None
        return self._group_queued(sites, q, origin, stage, turn)

    def observe_episode(self, stvs: Stvs, sites, q, origin, stage,
                        turn: int) -> SiteSet | None:
        """An episodic task's entry (vqe.adapt.episodic): the STVs of one whole episode
        (``vqe.adapt.stv.episode_stvs``; none for an episode that does not vote), the site set
        in force during it, the trial's steps at its end. Those that count are queued (as
        :meth:`observe` queues a chunk's) and every complete batch is grouped; a new site set
        when a grouping added VQEs, else None."""
        if self.done or len(stvs) == 0:
            return None
        self._queue(stvs, sites)
        if self._queued() < self.cfg.stv_batch:
            return None
        return self._group_queued(sites, q, origin, stage, turn)

    def _group_queued(self, sites, q, origin, stage, turn: int) -> SiteSet | None:
        """Group every complete batch of the queue (the numpy path's groupings)."""
        new = None
        cur = (np.asarray(sites), np.asarray(q), np.asarray(origin), np.asarray(stage))
        while not self.done and self._queued() >= self.cfg.stv_batch:
            pts, act = self._pop(self.cfg.stv_batch)
            grown = self._group(pts, act, *cur)
            new, cur = self._grown(new, cur, grown, turn)
        if new is not None:
            self.remap_rows(new.old_to_new(len(sites)))
        return new

    def _grown(self, new, cur, grown, turn):
        """Fold one grouping's result into the chunk's: (new site set or None, current)."""
        if grown is None:
            return new, cur
        if new is not None:  # two groupings in one chunk: compose the row maps
            grown.keep = np.where(grown.keep >= 0, new.keep[np.maximum(grown.keep, 0)], -1)
        self.log.append((int(turn), self.stage, self._last_added, len(grown)))
        return grown, (grown.sites, grown.q, grown.origin, grown.stage)

    def _observe_fast(self, trace, sites, q, origin, stage, turn: int) -> SiteSet | None:
        """:meth:`observe` through the compiled StvPipe. Block counting past the first stage
        votes inside the pipe, and only batches with candidates come back here (a batch
        without one would change nothing); every other grouping pops its batch."""
        if self.done:  # the STVs would be dropped: skip their extraction
            return None
        dim = self.low.shape[0]
        obs, nobs, act, event, row = trace
        tr = (np.ascontiguousarray(obs, np.float64).reshape(-1, dim),
              np.ascontiguousarray(nobs, np.float64).reshape(-1, dim),
              np.ascontiguousarray(act, np.int64), np.ascontiguousarray(event, np.int8),
              np.ascontiguousarray(row, np.int64))
        sites = np.ascontiguousarray(sites, np.float64)
        stop = self.pipe.feed(tr, sites, *self.pipe_mode())
        return self._groupings(sites, q, origin, stage, turn, stop)

    def pipe_mode(self) -> tuple[bool, bool, bool]:
        """The StvPipe's (scope "final", reference filter, vote) at the current stage."""
        scope = self.cfg.first_scope if self.stage == 0 else self.cfg.next_scope
        use_filter = self.stage > 0 and self.cfg.next_filter != "none"
        return scope == "final", use_filter, self.grouping == "blocks" and self.stage > 0

    def resume(self, reason: int, sites, q, origin, stage, turn: int) -> SiteSet | None:
        """After ``vqe.adapt.compiled.chunk_loop.drive`` stopped at a chunk end for a grouping
        (R_GROUP): what :meth:`observe` does after the chunk's STVs are in the pipe."""
        return self._groupings(np.ascontiguousarray(sites, np.float64), q, origin, stage,
                               turn, self.pipe_mode()[2])

    def _groupings(self, sites, q, origin, stage, turn, stop) -> SiteSet | None:
        batch = self.cfg.stv_batch
        vote = self.pipe_mode()[2]
        new = None
        cur = (sites, np.asarray(q), np.asarray(origin), np.asarray(stage))
        renamed = False  # a first stage replaced the rows (later stages keep every row)
        while not self.done:
            renamed |= self.stage == 0
            if vote:
                if not stop:
                    break
                grown = self._group(None, None, *cur)
            elif len(self.pipe) >= batch:
                pts, act = self.pipe.pop(batch)
                grown = self._group(pts, act, *cur)
            else:
                break
            new, cur = self._grown(new, cur, grown, turn)
            vote = self.pipe_mode()[2]
            stop = vote and not self.done and self.pipe.feed(None, cur[0], *self.pipe_mode())
        if new is not None and renamed:
            # (a grouping past the first stage appends its VQEs after the rows it keeps, in
            # order: its old_to_new is the identity, and renaming would change nothing)
            self.remap_rows(new.old_to_new(len(sites)))
        return new

    def _group(self, pts, act, sites, q, origin, stage) -> SiteSet | None:
        """One grouping of a batch of stv_batch points; the grown site set or None.
        Block counting with ``pts`` None: the batch is already voted (StvPipe)."""
        if self.stage == 0:
            new_sites, _ = first_stage(pts, act, self.n_actions)
            new_sites = new_sites[: self.cfg.target]
            if self.votes is not None:
                self.votes.clear()
            return self._add(sites[:0], q[:0], origin[:0], stage[:0], np.zeros(0, np.int64),
                             new_sites)
        existing = sites[origin != ORIGIN_TEMPORARY]
        room = self.cfg.target - existing.shape[0]
        if self._dmin[0] != self.stage:  # the VQE set changes only with the stage
            self._dmin = (self.stage, min_pairwise_distance(existing))
        dmin = self._dmin[1]
        if self.grouping == "blocks":
            if pts is not None:
                self.votes.add(pts, act)
            v = self.votes
            if self.fast and v.fast and sites.shape[1] <= MAX_DIM:
                # candidates, min_distance_select and both clears in one compiled pass
                radius = 0.0 if not np.isfinite(dmin) else self.cfg.ratio * dmin
                new_sites = block_grouping(v.count, v.sums, v.crossed, float(v.threshold),
                                           v.n_actions, np.ascontiguousarray(existing),
                                           float(radius), int(room))
                if new_sites.shape[0] == 0:
                    return None
                return self._add(sites, q, origin, stage, np.arange(sites.shape[0]),
                                 new_sites)
            cand, groups, _ = v.candidates()
            chosen = min_distance_select(cand, existing, self.cfg.ratio, room, dmin,
                                         fast=self.fast)
            v.clear(groups)  # every evaluated group starts again
            if chosen.size:
                v.clear()  # a new stage collects its STVs afresh (thesis 6.3.2)
        else:
            res = lbg(pts, room, self.rng, self.cfg.lbg_threshold, self.cfg.lbg_max_iter,
                      self.cfg.lbg_step, self.cfg.lbg_spread, fast=self.fast)
            cand = res.codebook
            chosen = min_distance_select(cand, existing, self.cfg.ratio, room, dmin,
                                         fast=self.fast)
        if chosen.size == 0:
            return None
        rows = np.arange(sites.shape[0])
        return self._add(sites, q, origin, stage, rows, cand[chosen])

    def _add(self, sites, q, origin, stage, keep, new_sites) -> SiteSet:
        k = new_sites.shape[0]
        self._last_added = k
        self.stage += 1
        self.n_added += k
        out = appended(sites, q, origin, stage, keep, new_sites, self.fresh_q(k), self.stage,
                       fast=self.fast)
        if int(np.count_nonzero(out.origin != ORIGIN_TEMPORARY)) >= self.cfg.target:
            self.done = True
        return out


class IntegrationController:
    """The integration method: addition up to ``target`` (>= merge_min_added), then a merge
    round every ``merge_every`` turns down to ``merge_target`` (docs/model.md §6.8).

    ``rounds`` logs (turn, merges, over-integration share) per round that merged."""

    def __init__(self, addition: AdditionController, q0: np.ndarray, turn0: int = 0,
                 probe_n: int = 4096, probe_seed: int = 0):
        self.add, self.cfg = addition, addition.cfg
        self.tracker = GreedyTracker(q0, turn0, fast=addition.fast)
        self.probe = probe_points(addition.low, addition.high, probe_n, probe_seed)
        self.next_round = (turn0 // self.cfg.merge_every + 1) * self.cfg.merge_every
        self.rounds: list[tuple[int, int, float]] = []
        self._probe_near = None  # (sites, nearest row of each probe point) after a round
        self._last_edges = None  # (sites, their Delaunay edges) of the last round

    def _edges(self, sites: np.ndarray) -> np.ndarray | None:
        """The Delaunay edges of ``sites``, kept from the last round when the set is the same
        (a round without merges); None (merge_pairs computes them) for a round that will
        not merge."""
        if (not self.add.fast or self.add.n_added < self.cfg.merge_min_added
                or len(sites) <= self.cfg.merge_target):
            return None
        last = self._last_edges
        if last is None or not np.array_equal(last[0], sites):
            last = self._last_edges = (np.array(sites), delaunay_edges(sites))
        return last[1]

    def _over_integration(self, cur: SiteSet, new: SiteSet) -> float:
        """``over_integration(cur, new, self.probe)``, the probe's nearest rows kept from the
        last round (the set changes only by merges once addition has stopped) and followed
        through the merges (``vqe.adapt.compiled.merge_scans.nearest_after_merge``) when they
        are few."""
        if self.probe.shape[1] > MAX_DIM or not self.add.fast:
            return over_integration(cur, new, self.probe)
        last = self._probe_near
        if last is not None and np.array_equal(last[0], cur.sites):
            near0 = last[1]
        else:
            near0 = nearest_sites(self.probe, cur.sites)
        n_rest = int(np.sum(new.keep >= 0))
        if len(new) - n_rest <= MERGE_FOLLOW_MAX:
            near1 = nearest_after_merge(self.probe, near0, new.old_to_new(len(cur)), new.sites,
                                        n_rest)
        else:
            near1 = nearest_sites(self.probe, new.sites)
        self._probe_near = (new.sites, near1)
        return changed_share(cur.q, near0, new.q, near1)

    def finished(self, n_sites: int) -> bool:
        """No later chunk can change the site set: addition has stopped for good and the
        ``n_sites`` VQEs are at (or below) ``merge_target``, so no round can merge."""
        return self.add.done and n_sites <= self.cfg.merge_target

    def observe(self, trace, sites, q, origin, stage, turn: int) -> SiteSet | None:
        self.tracker.update(q, turn)
        new = self.add.observe(trace, sites, q, origin, stage, turn)
        return self._after(new, sites, q, origin, stage, turn)

    def observe_episode(self, stvs: Stvs, sites, q, origin, stage,
                        turn: int) -> SiteSet | None:
        """An episodic task's entry (``AdditionController.observe_episode``): the greedy
        tracker read at the episode's end, the addition's groupings, then a merge round when
        one is due (the first episode end at or after each multiple of ``merge_every``
        steps)."""
        self.tracker.update(q, turn)
        new = self.add.observe_episode(stvs, sites, q, origin, stage, turn)
        return self._after(new, sites, q, origin, stage, turn)

    def resume(self, reason: int, sites, q, origin, stage, turn: int) -> SiteSet | None:
        """After ``vqe.adapt.compiled.chunk_loop.drive`` stopped at a chunk end (the tracker
        updated, the chunk's STVs in the pipe): a grouping (R_GROUP) or a merge round (R_MERGE)
        is due."""
        new = None
        if reason == R_GROUP:
            new = self.add.resume(reason, sites, q, origin, stage, turn)
        return self._after(new, sites, q, origin, stage, turn)

    def _after(self, new, sites, q, origin, stage, turn: int) -> SiteSet | None:
        """observe after the addition's part: follow its site set, or a merge round."""
        if new is not None:
            self.tracker.rebuild(new, turn)
            return new
        if turn < self.next_round:
            return None
        self.next_round = (turn // self.cfg.merge_every + 1) * self.cfg.merge_every
        if not self.add.done:
            return None
        cur = SiteSet(sites, q, origin, stage, np.arange(len(sites)))
        pairs = merge_pairs(cur.sites, cur.q, cur.origin,
                            self.tracker.stable(turn, self.cfg.merge_stable_turns),
                            self.add.n_added, self.cfg.merge_min_added, self.cfg.merge_target,
                            edges=self._edges(cur.sites), fast=self.add.fast)
        if len(pairs) == 0:
            return None
        self.add.stage += 1
        new = apply_merges(cur, pairs, self.add.stage, fast=self.add.fast)
        self.rounds.append((int(turn), len(pairs), self._over_integration(cur, new)))
        self.add.remap_rows(new.old_to_new(len(cur)))
        self.tracker.rebuild(new, turn)
        return new
