"""The STV pipe, compiled: the addition method's state transition vectors from a chunk's trace
to a queue of accepted (point, action) pairs, and Model II's block votes of that queue.

:class:`StvPipe` is the compiled twin of ``StvExtractor("path")`` (vqe.adapt.stv) +
``AdditionController.accept`` + ``stv_points`` (vqe.adapt.blocks), and, when voting is on, of
``BlockVotes.add`` batch by batch; the tests hold the pairs to the same bytes
(tests/test_adapt_fast.py). The chunk loop (vqe.adapt.compiled.chunk_loop.drive) calls
:func:`pipe_chunk` after every chunk of turns. Exactness: vqe.adapt.compiled.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from vqe.kernels.turns import EVENT_REWARD

POINT_CODES = {"mid": 0, "start": 1, "end": 2}

# StvPipe.state (int64): closed runs of the open path, a run is open (0/1), points queued,
# queued points already voted (the current batch so far), vote serial, threshold crossings in
# the current batch, groups listed in StvPipe.grp for the current batch (see _vote).
S_NPATH, S_OPEN, S_QUEUED, S_VOTED, S_SERIAL, S_CROSSED, S_TOUCHED = range(7)
# StvPipe's first buffer sizes (runs of the open path, queued points): a Model II trial's
# paths reach ~30k runs. Each doubling past them costs drive a return to Python (R_ROOM);
# from 64 / 1024 a trial took 11. Untouched room costs no memory (pages are mapped on use).
PIPE_ROOM = 1 << 14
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
def pipe_chunk(obs, nobs, act, event, row, p_start, p_end, p_act, p_row, state, mode, low,
               width, sites, out_pts, out_act, blow, bhigh, count, sums, crossed, tmp, out_grp,
               recip):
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
        stop = pipe_chunk(obs, nobs, act, event, row, self.p_start, self.p_end, self.p_act,
                          self.p_row, self.state, self.mode, self.low, self.width, sites,
                          self.pts, self.act, blow, bhigh, count, sums, crossed, self._tmp,
                          self.grp, self._recip)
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
        """Every array of the pipe, in ``pipe_chunk``'s argument order (trace, sites left out)."""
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
