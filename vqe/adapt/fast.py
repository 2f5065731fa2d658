"""Compiled passes of the adaptive methods, one call per chunk or per grouping step.

Each kernel here has a plain-numpy twin that stays the reference (the tests hold the pairs to
the same bytes): :class:`StvPipe` is ``StvExtractor("path")`` + ``AdditionController.accept``
+ ``stv_points``; :func:`votes_add` is ``BlockVotes.add_reference``; :func:`refine` /
:func:`assign` are ``lbg._refine_reference`` / ``nearest`` + ``group_error`` (with Hamerly's
bounds, which skip only provably unchanged assignments);
:func:`nearest_sites` is the argmin of ``integrate.greedy_at_reference``;
:func:`block_grouping` is ``BlockVotes.candidates_reference`` + ``min_distance_select_reference``
+ ``BlockVotes.clear``.

:func:`drive` runs the chunk loop of an adaptive trial (turn kernel, then these passes)
without returning to Python between chunks that change nothing.

Every compiled function that calls another is in this file: numba's cache watches only the file
defining a function, and ``vqe.kernels`` keys the whole cache directory on its own sources, so
an edit here or there recompiles what depends on it.

Exactness: every distance is summed over dimensions in increasing order, one term at a time,
and every accumulation runs in input order, as numpy does for the twins' reductions over at
most 8 dimensions (numpy switches to pairwise summation beyond 8 terms, so the callers use the
twins when ``dim > MAX_DIM``). Numba compiles without fastmath, so each operation is the same
IEEE operation as its numpy counterpart.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from vqe.kernels.stores import KIND_SITES
from vqe.kernels.turns import WORLD_BUGPOS, kernel, run_site_turns

MAX_DIM = 7  # numpy sums < 8 terms sequentially (8 and more pairwise); beyond: the twins
EVENT_REWARD = 1
POINT_CODES = {"mid": 0, "start": 1, "end": 2}


# ---------------------------------------------------------------- STV extraction + acceptance
# StvPipe.state (int64): closed runs of the open path, a run is open (0/1), points queued,
# queued points already voted (the current batch so far), vote serial, threshold crossings in
# the current batch, groups listed in StvPipe.grp for the current batch (see _vote).
S_NPATH, S_OPEN, S_QUEUED, S_VOTED, S_SERIAL, S_CROSSED, S_TOUCHED = range(7)
# StvPipe's first buffer sizes (runs of the open path, queued points): a Model II trial's
# paths reach ~30k runs. Each doubling past them costs drive a return to Python (R_ROOM);
# from 64 / 1024 a trial took 11. Untouched room costs no memory (pages are mapped on use).
PIPE_ROOM = 1 << 14
# Model II's turn loop on a VQE set with 4 actions, which drive calls directly
_M2_SITES_4 = kernel(WORLD_BUGPOS, KIND_SITES, 2, 4)
# StvPipe.mode (int64): scope "final" (0/1), reference filter (0/1), point code, temp_n,
# vote (0/1), stv_batch, votes needed to pass the threshold, blocks per side, actions.
M_FINAL, M_FILTER, M_POINT, M_TEMP_N, M_VOTE, M_BATCH, M_NEED, M_BLOCKS, M_ACTIONS = range(9)


@njit(cache=True, inline="always")
def _floor_div(a, w, inv):
    """floor(a / w), the division skipped when a * inv (inv = 1 / w, within a few ulps of
    a / w) is not within 1e-7 of an integer, so both floor the same."""
    r = a * inv
    f = np.floor(r)
    if r - f > 1e-7 and f + 1.0 - r > 1e-7 and abs(r) < 1e6:
        return f
    return np.floor(a / w)


@njit(cache=True, inline="always")
def _floor_block(a, ext, blocks, scale):
    """floor(a / ext * blocks) (numpy's order of operations), the division skipped as in
    :func:`_floor_div` (scale = blocks / ext)."""
    r = a * scale
    f = np.floor(r)
    if r - f > 1e-7 and f + 1.0 - r > 1e-7 and abs(r) < 1e6:
        return f
    return np.floor(a / ext * blocks)


@njit(cache=True, inline="always")
def _sqrt_less(t2, v2):
    """sqrt(t2) < sqrt(v2) for t2, v2 >= 0, the square roots taken only when t2 and v2 are
    within 1e-12 of each other (sqrt is monotone and correctly rounded)."""
    if t2 < v2 * (1.0 - 1e-12):
        return True
    if t2 > v2 * (1.0 + 1e-12):
        return False
    return math.sqrt(t2) < math.sqrt(v2)


@njit(cache=True)
def _pipe(obs, nobs, act, event, row, p_start, p_end, p_act, p_row, state, mode, low, width,
          sites, out_pts, out_act, blow, bhigh, count, sums, crossed, tmp, out_grp, recip):
    """One chunk through the STV pipeline (see :class:`StvPipe`); the buffers have room.
    recip: 1 / width (D), then blocks / (bhigh - blow) (D). Returns 1 when voting stopped at
    the end of a batch in which a group passed the threshold (that batch's points are off
    the queue), else 0.

    Four passes, each a loop of its own (so that each keeps its few values in registers): the
    chunk's runs and rewards (:func:`_runs`), the STVs of the paths that ended in the chunk
    (:func:`_path_stvs`), the runs of the path still open (:func:`_carry`) and the votes
    (:func:`_vote`). Runs of the chunk are kept as their first turn's index (``rs``); the runs
    carried from earlier chunks (``p_*``: npath closed, then the open one) are copies."""
    t_all = act.shape[0]
    npath, has_open = state[S_NPATH], state[S_OPEN]
    ncar = npath + has_open  # carried runs of the open path
    rs = np.empty(t_all + 1, np.int64)
    rw = np.empty(t_all, np.int64)
    nr, nw = _runs(act, event, p_act[npath] if has_open == 1 else -1, has_open, rs, rw)
    if has_open == 1 and rs[0] > 0:  # the carried run's last turn here: before the chunk's
        for d in range(obs.shape[1]):  # first run (or the sentinel rs[nr] = t_all)
            p_end[npath, d] = nobs[rs[0] - 1, d]
    state[S_QUEUED] = _path_stvs(obs, nobs, act, row, rs, rw, nw, ncar, p_start, p_end, p_act,
                                 p_row, mode, low, width, sites, recip, out_pts, out_act,
                                 state[S_QUEUED])
    if (has_open == 1) if t_all == 0 else (event[t_all - 1] != EVENT_REWARD):
        # the open path's runs of this chunk join its carried ones (all of them when no path
        # ended here)
        first, base = (rw[nw - 1], 0) if nw > 0 else (0, ncar)
        _carry(obs, nobs, act, row, rs, first, nr, base, p_start, p_end, p_act, p_row)
        state[S_NPATH], state[S_OPEN] = base + nr - first - 1, 1
    else:
        state[S_NPATH], state[S_OPEN] = 0, 0
    if mode[M_VOTE] == 0:
        return 0
    return _vote(out_pts, out_act, out_grp, state, mode, blow, bhigh, count, sums, crossed,
                 tmp, recip)


@njit(cache=True)
def _runs(act, event, cur, has_open, rs, rw):
    """The runs and rewards of one chunk: rs[:nr] the first turn of each run that starts in
    it, rs[nr] = the chunk's length (so run q ends at turn rs[q + 1] - 1); rw[w] the runs
    started up to the w-th reward of the chunk (the path it ends: the runs before, with the
    carried ones for w = 0). cur: the carried open run's action (has_open 1), else -1; a run
    starts where the action changes, after a reward, or at the start when none is open.
    Returns (nr, nw)."""
    ended = has_open == 0
    nr = 0
    nw = 0
    for i in range(act.shape[0]):
        a = act[i]
        # scratch until nr moves past it (no branch: actions change at random); nr and nw
        # index as unsigned (no negative-index wraparound code)
        rs[np.uint64(nr)] = i
        nr += np.int64((a != cur) | ended)
        cur = a
        ended = event[i] == EVENT_REWARD
        if ended:
            rw[np.uint64(nw)] = nr
            nw += 1
    rs[nr] = act.shape[0]
    return nr, nw


@njit(cache=True)
def _path_stvs(obs, nobs, act, row, rs, rw, nw, ncar, p_start, p_end, p_act, p_row, mode, low,
               width, sites, recip, out_pts, out_act, nout):
    """Queue the accepted STVs of the nw paths that ended in the chunk (see :func:`_runs`):
    every run of each path (scope "path") or its last (scope "final"), in order, the first
    path's carried runs (ncar of them, ``p_*``) first. Returns the queue's new length."""
    dim = obs.shape[1]
    scope_final, use_filter, point = mode[M_FINAL], mode[M_FILTER], mode[M_POINT]
    filt = use_filter == 1 and sites.shape[0] > 0
    top = mode[M_TEMP_N] - 1.0
    n_sites = sites.shape[0]
    # in locals: read from their arrays, they would be reloaded after every store to the queue
    low0, w0, rc0 = low[0], width[0], recip[0]
    low1, w1, rc1 = (low[1], width[1], recip[1]) if dim > 1 else (0.0, 1.0, 1.0)
    sx, ex = np.empty(dim), np.empty(dim)
    first = 0
    for w in range(nw):
        nc = ncar if w == 0 else 0  # carried runs of this path
        n_k = nc + rw[w] - first
        for k in range(n_k - 1 if scope_final == 1 else 0, n_k):
            # the run's start, end, action and first row: a carried copy or the trace
            if dim == 2:  # the models' case, written out (0.0 + a + b == a + b)
                # (indices as unsigned, every one >= 0: no negative-index wraparound code)
                if k < nc:
                    uk = np.uint64(k)
                    x0, x1, e0, e1 = p_start[uk, 0], p_start[uk, 1], p_end[uk, 0], p_end[uk, 1]
                    a, r = p_act[uk], p_row[uk]
                else:
                    uq = np.uint64(first + k - nc)
                    i_s = np.uint64(rs[uq])
                    i_e = np.uint64(rs[uq + np.uint64(1)] - 1)
                    x0, x1, e0, e1 = obs[i_s, 0], obs[i_s, 1], nobs[i_e, 0], nobs[i_e, 1]
                    a, r = act[i_s], row[i_s]
                if filt:
                    c = min(max(_floor_div(x0 - low0, w0, rc0), 0.0), top)
                    d0 = x0 - (low0 + (c + 0.5) * w0)
                    c = min(max(_floor_div(x1 - low1, w1, rc1), 0.0), top)
                    d1 = x1 - (low1 + (c + 0.5) * w1)
                    t2 = d0 * d0 + d1 * d1
                    v2 = np.inf
                    if r >= 0:
                        ur = np.uint64(r)
                        d0 = x0 - sites[ur, 0]
                        d1 = x1 - sites[ur, 1]
                        s2 = d0 * d0 + d1 * d1
                        if s2 < v2:
                            v2 = s2
                    else:  # the run's first row was removed since: nearest VQE by a scan
                        for j in range(n_sites):
                            d0 = x0 - sites[j, 0]
                            d1 = x1 - sites[j, 1]
                            s2 = d0 * d0 + d1 * d1
                            if s2 < v2:
                                v2 = s2
                    if not _sqrt_less(t2, v2):
                        continue  # a "VQE to VQE" STV
                un = np.uint64(nout)
                if point == 0:
                    out_pts[un, 0] = 0.5 * (x0 + e0)
                    out_pts[un, 1] = 0.5 * (x1 + e1)
                elif point == 1:
                    out_pts[un, 0] = x0
                    out_pts[un, 1] = x1
                else:
                    out_pts[un, 0] = e0
                    out_pts[un, 1] = e1
                out_act[un] = a
                nout += 1
                continue
            # (copied, not aliased: assigning arrays to a variable costs reference counts)
            if k < nc:
                for d in range(dim):
                    sx[d] = p_start[k, d]
                    ex[d] = p_end[k, d]
                a, r = p_act[k], p_row[k]
            else:
                i_s = rs[first + k - nc]
                i_e = rs[first + k - nc + 1] - 1
                for d in range(dim):
                    sx[d] = obs[i_s, d]
                    ex[d] = nobs[i_e, d]
                a, r = act[i_s], row[i_s]
            if filt:
                t2 = 0.0
                for d in range(dim):
                    c = _floor_div(sx[d] - low[d], width[d], recip[d])
                    c = min(max(c, 0.0), top)
                    diff = sx[d] - (low[d] + (c + 0.5) * width[d])
                    t2 += diff * diff
                if r >= 0:
                    v2 = 0.0
                    for d in range(dim):
                        diff = sx[d] - sites[r, d]
                        v2 += diff * diff
                else:  # the run's first row was removed since: nearest VQE by a scan
                    v2 = np.inf
                    for j in range(n_sites):
                        s2 = 0.0
                        for d in range(dim):
                            diff = sx[d] - sites[j, d]
                            s2 += diff * diff
                        if s2 < v2:
                            v2 = s2
                if not _sqrt_less(t2, v2):
                    continue  # a "VQE to VQE" STV
            for d in range(dim):
                if point == 0:
                    out_pts[nout, d] = 0.5 * (sx[d] + ex[d])
                elif point == 1:
                    out_pts[nout, d] = sx[d]
                else:
                    out_pts[nout, d] = ex[d]
            out_act[nout] = a
            nout += 1
        first = rw[w]
    return nout


@njit(cache=True)
def _carry(obs, nobs, act, row, rs, first, nr, base, p_start, p_end, p_act, p_row):
    """Copy the chunk's runs first..nr-1 (see :func:`_runs`) to the carried runs from row
    ``base`` on: start, end, action, first row."""
    for q in range(first, nr):
        # (indices as unsigned, every one >= 0: no negative-index wraparound code)
        s0, e0 = np.uint64(rs[q]), np.uint64(rs[q + 1] - 1)
        m = np.uint64(base + q - first)
        if obs.shape[1] == 2:
            p_start[m, 0] = obs[s0, 0]
            p_start[m, 1] = obs[s0, 1]
            p_end[m, 0] = nobs[e0, 0]
            p_end[m, 1] = nobs[e0, 1]
        else:
            for d in range(obs.shape[1]):
                p_start[m, d] = obs[s0, d]
                p_end[m, d] = nobs[e0, d]
        p_act[m] = act[s0]
        p_row[m] = row[s0]


@njit(cache=True)
def _vote(out_pts, out_act, out_grp, state, mode, blow, bhigh, count, sums, crossed, tmp,
          recip):
    """Block votes of the queued points, in order (BlockVotes.add batch by batch): counts and
    crossings as they come; at a batch's end its coordinate sums, taken in vote order apart
    (like the twin's bincount), are added to the groups'. Returns 1 when it stopped at the end
    of a batch in which a group passed the threshold, else 0.

    out_grp[:state[S_TOUCHED]] lists the groups the current batch has voted for, each listed
    by a vote that found its batch sums at (0, 0) -- its first, or again after sums that
    cancelled to zero -- so that a batch's end adds the sums of its distinct groups (a Model
    II batch of 1000 votes has ~230) rather than once per vote (3 % of the pipe); a group
    listed twice adds 0.0 the second time (sums are never -0.0: they start at +0.0, and
    x + y is -0.0 only for two -0.0)."""
    dim = out_pts.shape[1]
    nout = state[S_QUEUED]
    batch, need, blocks, n_actions = mode[M_BATCH], mode[M_NEED], mode[M_BLOCKS], mode[M_ACTIONS]
    voted, serial, n_cross = state[S_VOTED], state[S_SERIAL], state[S_CROSSED]
    touched = state[S_TOUCHED]
    stop = 0
    lo0, ext0, sc0 = blow[0], bhigh[0] - blow[0], recip[dim]  # in locals, as in _path_stvs
    lo1, ext1, sc1 = (blow[1], bhigh[1] - blow[1], recip[dim + 1]) if dim > 1 else (0.0, 1.0,
                                                                                   0.0)
    # the current batch is out_pts[base:base + batch]; complete batches leave the queue by a
    # single shift at the end (not one shift of the whole queue per batch: a long path ends
    # in thousands of STVs at once)
    base = 0
    while base + voted < nout:
        v = base + voted
        if dim == 2:  # the models' case, written out
            # (indices as unsigned: no negative-index wraparound code on the way to the
            # group's sums and count, the loop's critical path; with _path_stvs's, ~15 % of
            # the pipe)
            uv = np.uint64(v)
            x0, x1 = out_pts[uv, 0], out_pts[uv, 1]
            c = int(_floor_block(x0 - lo0, ext0, blocks, sc0))
            flat = min(max(c, 0), blocks - 1)
            c = int(_floor_block(x1 - lo1, ext1, blocks, sc1))
            g = (flat * blocks + min(max(c, 0), blocks - 1)) * n_actions + out_act[uv]
            ug = np.uint64(g)
            t0, t1 = tmp[ug, 0], tmp[ug, 1]
            out_grp[np.uint64(touched)] = g  # kept when the group's sums are still (0, 0)
            touched += np.int64((t0 == 0.0) & (t1 == 0.0))
            tmp[ug, 0] = t0 + x0  # the batch's own sums, in vote order
            tmp[ug, 1] = t1 + x1
            cnt = count[ug] + 1
            count[ug] = cnt
            if cnt == need:
                crossed[ug] = serial
                n_cross += 1
            serial += 1
            voted += 1
            if voted < batch:
                continue
        else:
            flat = 0
            for d in range(dim):
                c = int(_floor_block(out_pts[v, d] - blow[d], bhigh[d] - blow[d], blocks,
                                     recip[dim + d]))
                c = min(max(c, 0), blocks - 1)
                flat = flat * blocks + c
            g = flat * n_actions + out_act[v]
            zero = True
            for d in range(dim):
                zero &= tmp[g, d] == 0.0
                tmp[g, d] += out_pts[v, d]
            out_grp[touched] = g
            touched += np.int64(zero)
            count[g] += 1
            if count[g] == need:
                crossed[g] = serial
                n_cross += 1
            serial += 1
            voted += 1
            if voted < batch:
                continue
        # the batch is complete: its sums join the groups', its points leave the queue
        for m in range(touched):
            ug = np.uint64(out_grp[m])
            for d in range(dim):
                sums[ug, d] += tmp[ug, d]
                tmp[ug, d] = 0.0
        touched = 0
        base += batch
        voted = 0
        if n_cross > 0:
            n_cross = 0
            stop = 1
            break
    if base > 0:
        for m in range(nout - base):
            for d in range(dim):
                out_pts[m, d] = out_pts[m + base, d]
            out_act[m] = out_act[m + base]
        nout -= base
    state[S_QUEUED], state[S_VOTED], state[S_SERIAL], state[S_CROSSED] = (nout, voted, serial,
                                                                          n_cross)
    state[S_TOUCHED] = touched
    return stop


class StvPipe:
    """Compiled STV extraction ("path" runs) with the addition method's acceptance, from a
    per-turn trace fed chunk by chunk, into a queue of accepted (point, action) pairs; and,
    when voting is on, Model II's block votes of the queued points, batch by batch.

    Carried state: the runs of the open path (the last one possibly still open) with their
    start, end, action and start row. ``feed`` takes one chunk and the acceptance in force
    (scope "final" or "path"; the reference filter on or off, against ``sites``) and appends
    each accepted STV's representative point (mid | start | end) and action to the queue, in
    the order the twin produces them. ``pop(b)`` takes the first b queued pairs.

    Voting (``votes`` a :class:`vqe.adapt.blocks.BlockVotes`, ``vote=True`` in ``feed``): the
    queued points are voted in order, as ``votes.add`` would vote each batch of ``batch``; a
    complete batch leaves the queue. A batch in which no group passed the threshold has no
    candidate (every group over it was cleared when the previous batch was evaluated), so its
    grouping would do nothing and is skipped; ``feed`` returns True at the end of a batch that
    has candidates, for the caller to evaluate them, and the caller calls ``feed`` again with
    an empty trace to go on voting the rest of the queue.
    """

    def __init__(self, dim: int, low, high, temp_n: int, point: str = "mid", votes=None,
                 batch: int = 1):
        self.dim = int(dim)
        self.low = np.ascontiguousarray(low, np.float64)
        self.width = (np.asarray(high, np.float64) - self.low) / int(temp_n)
        self.mode = np.zeros(9, np.int64)
        self.mode[M_POINT], self.mode[M_TEMP_N], self.mode[M_BATCH] = (POINT_CODES[point],
                                                                       int(temp_n), int(batch))
        self.state = np.zeros(7, np.int64)
        self.votes = votes
        recip = [1.0 / self.width]
        if votes is not None:
            self.mode[M_NEED] = int(np.floor(votes.threshold)) + 1
            self.mode[M_BLOCKS], self.mode[M_ACTIONS] = votes.blocks, votes.n_actions
            self._tmp = np.zeros((votes.count.shape[0], self.dim))
            self._varrays = (votes.low, votes.high, votes.count, votes.sums, votes.crossed)
            recip.append(votes.blocks / (votes.high - votes.low))
        else:
            self._tmp = np.zeros((0, self.dim))
            z = np.zeros(0, np.int64)
            self._varrays = (self.low, self.low, z, self._tmp, z)
            recip.append(np.zeros(self.dim))
        self._recip = np.concatenate(recip)
        self._path(PIPE_ROOM)
        self._queue(PIPE_ROOM)

    def _path(self, cap: int) -> None:
        """(Re)allocate the path buffers with room for cap runs, keeping the carried ones."""
        n = int(self.state[S_NPATH]) + 1
        old = getattr(self, "p_act", None)
        new = (np.empty((cap, self.dim)), np.empty((cap, self.dim)), np.empty(cap, np.int64),
               np.empty(cap, np.int64))
        if old is not None:
            for a, b in zip(new, (self.p_start, self.p_end, self.p_act, self.p_row),
                            strict=True):
                a[:n] = b[:n]
        self.p_start, self.p_end, self.p_act, self.p_row = new

    def _queue(self, cap: int) -> None:
        n = int(self.state[S_QUEUED])
        pts, act, grp = np.empty((cap, self.dim)), np.empty(cap, np.int64), np.empty(cap,
                                                                                   np.int64)
        if n:
            pts[:n], act[:n], grp[:n] = self.pts[:n], self.act[:n], self.grp[:n]
        self.pts, self.act, self.grp = pts, act, grp

    def __len__(self) -> int:
        return int(self.state[S_QUEUED])

    def feed(self, trace, sites: np.ndarray, scope_final: bool = False,
             use_filter: bool = False, vote: bool = False) -> bool:
        """Queue one chunk's accepted STVs (trace: the five C-contiguous trace arrays, or
        None), then vote if asked; True when a batch with candidates was just voted."""
        if trace is None:
            trace = self._empty_trace()
        obs, nobs, act, event, row = trace
        t = act.shape[0]
        if t == 0 and not vote:
            return False
        self.make_room(t)
        self.set_mode(scope_final, use_filter, vote)
        self.sync_in()
        blow, bhigh, count, sums, crossed = self._varrays
        stop = _pipe(obs, nobs, act, event, row, self.p_start, self.p_end, self.p_act,
                     self.p_row, self.state, self.mode, self.low, self.width, sites, self.pts,
                     self.act, blow, bhigh, count, sums, crossed, self._tmp, self.grp,
                     self._recip)
        self.sync_out()
        return bool(stop)

    def make_room(self, t: int) -> None:
        """Room in the buffers for a chunk of t turns."""
        need = int(self.state[S_NPATH]) + t + 1
        if need > self.p_act.shape[0]:
            self._path(max(need, 2 * self.p_act.shape[0]))
        need += int(self.state[S_QUEUED])
        if need > self.act.shape[0]:
            self._queue(max(need, 2 * self.act.shape[0]))

    def set_mode(self, scope_final: bool, use_filter: bool, vote: bool) -> None:
        m = self.mode
        m[M_FINAL], m[M_FILTER], m[M_VOTE] = int(scope_final), int(use_filter), int(vote)

    def sync_in(self) -> None:
        """The votes' serial into the pipe's state (before compiled voting)."""
        if self.votes is not None:
            self.state[S_SERIAL] = self.votes.serial

    def sync_out(self) -> None:
        if self.votes is not None:
            self.votes.serial = int(self.state[S_SERIAL])

    def arrays(self) -> tuple:
        """Every array of the pipe, in ``_pipe``'s argument order (trace, sites left out)."""
        return (self.p_start, self.p_end, self.p_act, self.p_row, self.state, self.mode,
                self.low, self.width, self.pts, self.act, *self._varrays, self._tmp, self.grp,
                self._recip)

    def _empty_trace(self):
        if not hasattr(self, "_empty"):
            z = np.zeros(0, np.int64)
            self._empty = (np.zeros((0, self.dim)), np.zeros((0, self.dim)), z,
                           np.zeros(0, np.int8), z)
        return self._empty

    def pop(self, b: int) -> tuple[np.ndarray, np.ndarray]:
        """The first b queued (points (b, D), actions (b,)), removed from the queue (none of
        them voted yet)."""
        if self.state[S_VOTED]:
            raise RuntimeError("StvPipe.pop: the queue's head is being voted")
        n = int(self.state[S_QUEUED])
        pts, act = self.pts[:b].copy(), self.act[:b].copy()
        self.pts[: n - b] = self.pts[b:n]
        self.act[: n - b] = self.act[b:n]
        self.state[S_QUEUED] = n - b
        return pts, act

    def remap_rows(self, old_to_new: np.ndarray) -> None:
        """Rename the carried runs' start rows after a site-set change (-1: removed)."""
        n = int(self.state[S_NPATH]) + int(self.state[S_OPEN])
        if n:
            r = self.p_row[:n]
            self.p_row[:n] = np.where(r >= 0, np.asarray(old_to_new)[np.maximum(r, 0)], -1)


# ---------------------------------------------------------------- block votes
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


# ---------------------------------------------------------------- LBG
# Assignments keep Hamerly's bounds per input: u >= distance to its QV, l <= distance to every
# other QV (both moved by the QVs' displacements). An input whose u is below its l, by a
# relative margin far above rounding, provably keeps its QV -- the one the twin's full argmin
# (ties -> lowest index) finds -- and is not rescanned; any other input gets the twin's scan.
# The labels, hence every centroid sum (taken over all inputs in input order), are the twin's.
_HI, _LO = 1.0 + 1e-9, 1.0 - 1e-9
# The passes avoid data-dependent branches (the tests' outcomes are close to random, and a
# mispredicted branch costs as much as scanning several QVs): the inputs the bounds do not
# decide are collected in an index list (branch-free) and scanned by blocks of _BLOCK, QV by QV,
# the block's inputs side by side in SIMD lanes. (Making u exact first, Hamerly's second chance,
# costs more than the scans it saves. The 2-D loops are written out: a loop over the dimensions
# inside a pass over the inputs about doubles the pass's cost.)
_BLOCK = 64


@njit(cache=True)
def _work(n, dim):
    """Scratch arrays of :func:`_labels` for n inputs of D dimensions: input indices (n,), a
    block of inputs by dimension (D, _BLOCK), their best and second best squared distance, a
    distance being summed (_BLOCK,) each, their best QV (_BLOCK,). (Separate arrays: rows of
    one would be possible aliases, which keeps the compiler from vectorising.)"""
    return (np.empty(n, np.int64), np.empty((dim, _BLOCK)), np.empty(_BLOCK), np.empty(_BLOCK),
            np.empty(_BLOCK), np.empty(_BLOCK, np.int64))


@njit(cache=True)
def assign(points, codebook, labels, u, l):
    """Nearest QV of each input (ties -> lowest index) into ``labels``, with the bounds u, l
    kept up to date; returns (per-QV squared error, counts) like ``group_error`` / bincount.
    Fresh bounds: labels 0, u = inf, l = 0 (every input scanned)."""
    return _assign(points, codebook, labels, u, l, _work(points.shape[0], points.shape[1]))


@njit(cache=True)
def _assign(points, codebook, labels, u, l, work):
    """:func:`assign` with its scratch arrays (:func:`_work`)."""
    _labels(points, codebook, labels, u, l, work)
    n, dim = points.shape
    k = codebook.shape[0]
    err = np.zeros(k)
    counts = np.zeros(k, np.int64)
    if dim == 2:
        for i in range(n):
            j = labels[i]
            d0 = points[i, 0] - codebook[j, 0]
            d1 = points[i, 1] - codebook[j, 1]
            err[j] += d0 * d0 + d1 * d1
            counts[j] += 1
        return err, counts
    for i in range(n):
        j = labels[i]
        s = 0.0
        for d in range(dim):
            diff = points[i, d] - codebook[j, d]
            s += diff * diff
        err[j] += s
        counts[j] += 1
    return err, counts


@njit(cache=True)
def _labels(points, codebook, labels, u, l, work):
    """The assignment step of :func:`assign`; returns whether a label changed. work: scratch
    (:func:`_work`).

    Besides l, Hamerly's second test: with h_j half the distance from QV j to its nearest
    other QV, an input whose u is below h of its QV (by the same margin) is nearer to it than
    to any other (triangle inequality), so it keeps it; l is then left as it is (a bound).
    The inputs neither test decides get the full scan (:func:`_scan`), which makes u and l
    exact."""
    n, dim = points.shape
    k = codebook.shape[0]
    idx = work[0]
    half = np.empty(k)
    for j in range(k):
        best = np.inf
        for m in range(k):
            if m != j:
                s = 0.0
                for d in range(dim):
                    diff = codebook[j, d] - codebook[m, d]
                    s += diff * diff
                best = min(best, s)
        half[j] = 0.5 * math.sqrt(best)
    m = 0
    for i in range(n):  # idx[:m]: the inputs whose bounds do not decide
        g = max(l[i], half[labels[i]]) * _LO
        idx[m] = i
        m += not u[i] * _HI < g
    return _scan(points, codebook, idx, m, labels, u, l, work)


@njit(cache=True)
def _scan(points, codebook, idx, m, labels, u, l, work):
    """The twin's full argmin for the inputs idx[:m] (squared distances summed in dimension
    order; ties -> lowest index): their labels, u (distance to the nearest QV) and l (to the
    second nearest). Returns whether a label changed.

    Best and second best are kept as ``second = min(second, max(best, s))``, ``best = min(best,
    s)``, the label taken when s < best: the twin's scan (``if s < second: if s < best: ...``)
    without branches."""
    dim = points.shape[1]
    k = codebook.shape[0]
    buf, best, second, dist, bi = work[1], work[2], work[3], work[4], work[5]
    changed = False
    for b0 in range(0, m, _BLOCK):
        nb = min(_BLOCK, m - b0)
        for d in range(dim):
            for t in range(nb):
                buf[d, t] = points[idx[b0 + t], d]
        for t in range(nb):
            best[t] = np.inf
            second[t] = np.inf
            bi[t] = 0
        if dim == 2:  # the models' case, written out (0.0 + a + b == a + b: same sums)
            x0, x1 = buf[0], buf[1]
            for j in range(k):
                c0, c1 = codebook[j, 0], codebook[j, 1]
                for t in range(nb):
                    d0 = x0[t] - c0
                    d1 = x1[t] - c1
                    s = d0 * d0 + d1 * d1
                    b = best[t]
                    second[t] = min(second[t], max(b, s))
                    bi[t] = j if s < b else bi[t]
                    best[t] = min(b, s)
        else:
            for j in range(k):
                for t in range(nb):
                    dist[t] = 0.0
                for d in range(dim):
                    c = codebook[j, d]
                    x = buf[d]
                    for t in range(nb):
                        diff = x[t] - c
                        dist[t] += diff * diff
                for t in range(nb):
                    s = dist[t]
                    b = best[t]
                    second[t] = min(second[t], max(b, s))
                    bi[t] = j if s < b else bi[t]
                    best[t] = min(b, s)
        for t in range(nb):
            i = idx[b0 + t]
            changed |= labels[i] != bi[t]
            labels[i] = bi[t]
            u[i] = math.sqrt(best[t])
            l[i] = math.sqrt(second[t])
    return changed


@njit(cache=True)
def refine(points, codebook, scale, threshold, max_iter, step, labels, u, l):
    """lbg._refine_reference compiled: assign / move until the relative movement is below
    threshold. labels, u, l: the inputs' assignment state (see :func:`assign`), kept."""
    return _refine(points, codebook, scale, threshold, max_iter, step, labels, u, l,
                   _work(points.shape[0], points.shape[1]))


@njit(cache=True)
def _refine(points, codebook, scale, threshold, max_iter, step, labels, u, l, work):
    """:func:`refine` with its scratch arrays (:func:`_work`). The groups' sums are taken
    again only after an assignment that changed a label (else they are the same sums, taken
    over the same inputs in the same order)."""
    n, dim = points.shape
    k = codebook.shape[0]
    cb = codebook.copy()
    sums = np.empty((k, dim))
    counts = np.empty(k, np.int64)
    shift = np.empty(k)
    lsh = np.empty(k)
    movement = np.inf
    it = 0
    fresh = False  # sums / counts are those of the current labels
    while it < max_iter:
        if _labels(points, cb, labels, u, l, work) or not fresh:
            sums[:] = 0.0
            counts[:] = 0
            if dim == 2:
                for i in range(n):
                    j = labels[i]
                    counts[j] += 1
                    sums[j, 0] += points[i, 0]
                    sums[j, 1] += points[i, 1]
            else:
                for i in range(n):
                    j = labels[i]
                    counts[j] += 1
                    for d in range(dim):
                        sums[j, d] += points[i, d]
            fresh = True
        top = 0.0
        for j in range(k):
            m2 = 0.0
            s2 = 0.0
            for d in range(dim):
                target = sums[j, d] / counts[j] if counts[j] > 0 else cb[j, d]
                moved = step * (target - cb[j, d])
                new = cb[j, d] + moved
                m2 += moved * moved
                s2 += (new - cb[j, d]) * (new - cb[j, d])
                cb[j, d] = new
            top = max(top, math.sqrt(m2))
            shift[j] = math.sqrt(s2) * _HI
        # the bounds follow the QVs' displacements (l by the largest other displacement)
        j1 = 0
        for j in range(1, k):
            if shift[j] > shift[j1]:
                j1 = j
        s1, s2 = shift[j1], 0.0
        for j in range(k):
            if j != j1:
                s2 = max(s2, shift[j])
        for j in range(k):
            lsh[j] = s2 if j == j1 else s1
        for i in range(n):
            j = labels[i]
            u[i] += shift[j]
            l[i] -= lsh[j]
        it += 1
        movement = top / scale
        if movement < threshold:
            break
    return cb, movement, it


@njit(cache=True)
def split_bounds(points, codebook, worst, shift, labels, u, l):
    """The bounds after a split: QV ``worst`` moved by at most ``shift``, a new QV appended
    (the last row of ``codebook``) whose exact distance caps every l."""
    n, dim = points.shape
    new = codebook.shape[0] - 1
    if dim == 2:
        q0, q1 = codebook[new, 0], codebook[new, 1]
        for i in range(n):
            w = labels[i] == worst
            u[i] = u[i] + shift if w else u[i]
            b = l[i] if w else l[i] - shift
            d0 = points[i, 0] - q0
            d1 = points[i, 1] - q1
            l[i] = min(b, math.sqrt(d0 * d0 + d1 * d1))
        return
    for i in range(n):
        w = labels[i] == worst
        u[i] = u[i] + shift if w else u[i]
        b = l[i] if w else l[i] - shift
        s = 0.0
        for d in range(dim):
            diff = points[i, d] - codebook[new, d]
            s += diff * diff
        l[i] = min(b, math.sqrt(s))


@njit(cache=True)
def grow(points, codebook, scale, threshold, max_iter, step, spread, k_max, labels, u, l,
         normals, norms, used):
    """The growth loop of ``lbg.lbg`` (its Python loop, the twin): while fewer than k_max QVs
    exist and the worst group (largest squared error, first on ties) has two inputs or more
    and an RMS radius above ``spread``, split its QV along the next random direction and
    refine. ``normals`` (m, D): the directions' draws, ``rng.standard_normal(D)`` each, in
    order; ``norms``: ``np.linalg.norm`` of each row (taken by the caller, so they are numpy's);
    ``used``: rows already taken. Returns (codebook, movement of the last refine or -1.0 if
    none ran, iterations, every refine converged, rows used, more): ``more`` is True when a
    split needs a row past the last, at the loop's top (nothing of that pass done): call again
    with more rows to go on."""
    n, dim = points.shape
    work = _work(n, dim)
    cb = codebook
    movement = -1.0
    iters = 0
    converged = True
    while cb.shape[0] < k_max:
        if used == normals.shape[0]:
            return cb, movement, iters, converged, used, True
        err, counts = _assign(points, cb, labels, u, l, work)
        k = cb.shape[0]
        worst = 0
        for j in range(1, k):
            if err[j] > err[worst]:
                worst = j
        radius = math.sqrt(err[worst] / max(counts[worst], 1))
        if counts[worst] < 2 or radius <= spread:
            break
        scale_d = 0.5 * radius
        den = max(norms[used], 1e-300)
        new = np.empty((k + 1, dim))
        new[:k] = cb
        s = 0.0
        for d in range(dim):
            delta = scale_d * normals[used, d] / den
            new[k, d] = cb[worst, d] + delta
            new[worst, d] = cb[worst, d] - delta
            diff = new[worst, d] - cb[worst, d]
            s += diff * diff
        used += 1
        split_bounds(points, new, worst, math.sqrt(s) * (1.0 + 1e-9), labels, u, l)
        cb, movement, it = _refine(points, new, scale, threshold, max_iter, step, labels, u, l,
                                   work)
        iters += it
        converged = converged and movement < threshold
    return cb, movement, iters, converged, used, False


# ---------------------------------------------------------------- nearest site (brute force)
@njit(cache=True)
def nearest_sites(points, sites):
    """(P,) index of the nearest site of each point (exact; ties -> lowest index).

    Sites are swept in order of their first coordinate outward from the point's, until the
    first coordinate's squared gap alone (the first term of every distance sum) exceeds the
    best distance so far: a site beyond cannot be nearer, nor tie."""
    n, dim = points.shape
    m = sites.shape[0]
    out = np.zeros(n, np.int64)
    if m == 0:
        return out
    order = np.argsort(sites[:, 0], kind="mergesort")
    xs = sites[order, 0]
    for i in range(n):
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
        out[i] = bi
    return out


@njit(cache=True)
def nearest_after_merge(points, near, old_to_new, sites, n_rest):
    """:func:`nearest_sites` of ``points`` in a site set made by merges (``apply_merges``): the
    rows kept from the previous set, in their order, then the merged ones from ``n_rest`` on.
    near: each point's nearest row in the previous set; old_to_new: its row now (-1: merged
    away). A point whose nearest row was kept has it as its nearest kept row (ties: still the
    lowest), so only the merged rows can be nearer (strictly: they come after); any other
    point is searched in full. Ties -> lowest index, as nearest_sites."""
    n, dim = points.shape
    m = sites.shape[0]
    out = np.empty(n, np.int64)
    for i in range(n):
        j = old_to_new[near[i]]
        lo = n_rest
        if j < 0:
            lo = 0
            best = np.inf
        else:
            best = 0.0
            for d in range(dim):
                diff = points[i, d] - sites[j, d]
                best += diff * diff
        for r in range(lo, m):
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
def min_pair_sq(sites):
    """Smallest squared distance between two distinct rows (inf for fewer than two); the
    squared distances as the twin's broadcast sum."""
    n, dim = sites.shape
    best = np.inf
    for i in range(n):
        for j in range(n):
            if j == i:
                continue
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


# ---------------------------------------------------------------- the chunk loop
# reasons drive() returns to Python
R_TURNS, R_GROUP, R_MERGE, R_ROOM = 0, 1, 2, 3


@njit(cache=True)
def drive(ctl, world, wp, geo, lp, policy, st, rng, pos, clock, counts, trace, pipe, greedy,
          since):
    """The chunk loop of an adaptive trial: chunks of ``store.adapt.chunk`` turns back to back,
    each the turn kernel (``vqe.kernels.turns.run_site_turns``, with a trace) followed by what the
    controllers do with a chunk that cannot change the site set -- the STV pipe (extraction,
    acceptance, Model II's block votes), the integration method's greedy tracker
    (``GreedyTracker.update``) and its round clock -- until the first chunk end at which a
    controller has something to decide:

    - ``R_GROUP``: a grouping is due (a batch with candidates was voted, or a batch is queued
      for the first stage / LBG);
    - ``R_MERGE``: a merge round is due (integration, addition stopped, round time reached);
    - ``R_ROOM``: the pipe's buffers need room before the next chunk (nothing ran);
    - ``R_TURNS``: the turns asked for are done.

    Chunk boundaries, the order of every step and the arrays are those of the Python loop
    (``AdaptiveRun.run_episode_reference`` with the controllers' ``observe``), the reference;
    the tests hold the two to the same trial results. It saves the per-chunk Python work (tens
    of microseconds, as much as the chunk's turns). world, wp, geo, lp, policy, rng, pos, clock:
    the TrialRunner's; st: its StoreArrays (a fixed VQE set); counts: int64[2] += (rewards,
    wall hits); trace: the five chunk-sized trace arrays; pipe: ``StvPipe.arrays()``; greedy,
    since: the GreedyTracker's arrays (one per row; unused without integration).

    ``ctl`` (int64): [0] chunk, [1] turns left (updated), [2] next merge round turn (updated),
    [3] merge_every, [4] integration 0/1, [5] addition stopped 0/1, [6] reason (out),
    [7] turns run (out).
    """
    obs, nobs, act, event, row = trace
    (p_start, p_end, p_act, p_row, state, mode, low, width, pts, qact, blow, bhigh, vcount,
     vsums, vcrossed, tmp, qgrp, recip) = pipe
    chunk, left = ctl[0], ctl[1]
    integration, add_done = ctl[4] == 1, ctl[5] == 1
    q = st.q
    n_actions = q.shape[1]
    ran = 0
    reason = R_TURNS
    while left > 0:
        k = min(chunk, left)
        if not add_done:
            need = state[S_NPATH] + k + 1
            if need > p_act.shape[0] or need + state[S_QUEUED] > qact.shape[0]:
                reason = R_ROOM
                break
        if world == WORLD_BUGPOS and n_actions == 4:
            # Model II's loop called directly: run_site_turns would pass the 35 arrays on
            # once more (a reference-count round trip each, per chunk)
            _M2_SITES_4(k, world, wp, geo, lp, policy, st.kind, st.count, st.q, st.visits,
                        st.lo, st.inv_w, st.n, st.keys, st.table, st.sites, st.origin,
                        st.stage, st.glo, st.gh, st.ginv, st.gdims, st.gstride, st.cstart,
                        st.cand, st.fill, st.params, rng, pos, clock, counts, obs[:k],
                        nobs[:k], act[:k], event[:k], row[:k])
        else:
            run_site_turns(k, world, wp, geo, lp, policy, st.kind, st.count, st.q, st.visits,
                           st.lo, st.inv_w, st.n, st.keys, st.table, st.sites, st.origin,
                           st.stage, st.glo, st.gh, st.ginv, st.gdims, st.gstride, st.cstart,
                           st.cand, st.fill, st.params, rng, pos, clock, counts, obs[:k],
                           nobs[:k], act[:k], event[:k], row[:k])
        left -= k
        ran += k
        turn = clock[0]
        n = st.count[0]
        if integration:  # GreedyTracker.update: argmax (ties -> lowest), dated to this end
            for i in range(n):
                g = 0
                for b in range(1, n_actions):
                    if q[i, b] > q[i, g]:
                        g = b
                if g != greedy[i]:
                    since[i] = turn
                greedy[i] = g
        if not add_done:
            stop = _pipe(obs[:k], nobs[:k], act[:k], event[:k], row[:k], p_start, p_end, p_act,
                         p_row, state, mode, low, width, st.sites[:n], pts, qact, blow, bhigh,
                         vcount, vsums, vcrossed, tmp, qgrp, recip)
            if stop == 1 or (mode[M_VOTE] == 0 and state[S_QUEUED] >= mode[M_BATCH]):
                reason = R_GROUP
                break
        if integration and turn >= ctl[2]:
            if add_done:
                reason = R_MERGE
                break
            ctl[2] = (turn // ctl[3] + 1) * ctl[3]
    ctl[1] = left
    ctl[6] = reason
    ctl[7] = ran


def empty_tracker() -> tuple[np.ndarray, np.ndarray]:
    """Stand-ins for the tracker arrays of :func:`drive` without integration."""
    z = np.zeros(0, np.int64)
    return z, z.copy()
